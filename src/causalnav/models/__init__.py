"""causalnav.models: the conv head, the single-step cells, one sequence runner, the registry,
and loading a trained run folder (torch only).

``build_model(name, image_size=128, **overrides) -> Policy``; ``MODEL_NAMES`` lists the names;
``load_run(run_dir) -> LoadedRun`` (policy in eval mode, metadata, ``.flight`` settings).
"""

from causalnav.models import cells as _cells  # noqa: F401  (registers the cells)
from causalnav.models.config import ModelConfig
from causalnav.models.conv_head import ConvHead, conv_output_shape
from causalnav.models.policy import Policy, build_model
from causalnav.models.registry import get_model_spec, model_names, register_model
from causalnav.models.run import FlightSpec, LoadedRun, load_policy, load_run
from causalnav.models.runner import Cell, SequenceRunner

MODEL_NAMES: tuple[str, ...] = model_names()

__all__ = [
    "MODEL_NAMES",
    "Cell",
    "ConvHead",
    "FlightSpec",
    "LoadedRun",
    "ModelConfig",
    "Policy",
    "SequenceRunner",
    "build_model",
    "conv_output_shape",
    "get_model_spec",
    "load_policy",
    "load_run",
    "model_from_config",
    "model_names",
    "register_model",
]


def model_from_config(config: "ModelConfig | dict") -> Policy:
    """Rebuild a policy (fresh weights) from a ModelConfig or its ``to_dict()``."""
    if isinstance(config, dict):
        config = ModelConfig.from_dict(config)
    return Policy(config)
