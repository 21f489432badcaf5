"""``ModelConfig``: everything needed to rebuild a policy (name, image size, cell settings).

Run folders and checkpoints written before the rename store the cell settings under ``"head"``
(:data:`LEGACY_CELL_KEY`); :meth:`ModelConfig.from_dict` and :func:`upgrade_model_dict` read them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from causalnav.errors import ConfigError, check_fields
from causalnav.models.conv_head import READOUTS, check_readout, conv_output_shape
from causalnav.models.registry import get_model_spec

__all__ = ["ModelConfig", "upgrade_model_dict"]

#: Where ``to_dict`` writes the cell's settings; dicts written before the rename use ``"head"``.
CELL_KEY, LEGACY_CELL_KEY = "cell", "head"


def upgrade_model_dict(data: dict[str, Any]) -> dict[str, Any]:
    """A copy of a stored ``ModelConfig.to_dict()`` in today's form: the cell settings that
    configs written before the rename hold under ``"head"`` moved to ``"cell"``, and the paper's
    ``readout`` where a config written before that choice existed has none."""
    data = dict(data)
    if LEGACY_CELL_KEY in data and CELL_KEY not in data:
        data[CELL_KEY] = data.pop(LEGACY_CELL_KEY)
    data.setdefault("readout", READOUTS[0])  # configs written before the readout was a choice
    return data


@dataclass(frozen=True)
class ModelConfig:
    """Frozen description of a policy, JSON-able through :meth:`to_dict` / :meth:`from_dict`.

    Attributes:
        name: registered model name (see ``causalnav.models.MODEL_NAMES``).
        image_size: square input images, pixels (64, 128, 256, ... anything >= 32).
        feature_dim: width of the linear projection after the conv head (paper's code: 64).
        feature_dropout: dropout before that projection (paper's code: 0.5).
        cell: the registered cell's own frozen config (for example ``LSTMConfig(units=32)``);
            ``None`` means its defaults.
        readout: the image encoder, of :data:`~causalnav.models.conv_head.READOUTS`:
            ``"flatten"`` (the paper's conv head, its last map flattened) or ``"keypoints"``
            (one full-resolution conv and a spatial softmax: where each channel responds).
    """

    name: str
    image_size: int = 128
    feature_dim: int = 64
    feature_dropout: float = 0.5
    cell: Any = field(default=None)
    readout: str = READOUTS[0]

    def __post_init__(self) -> None:
        spec = get_model_spec(self.name)
        if self.cell is None:
            object.__setattr__(self, "cell", spec.config_cls())
        if not isinstance(self.cell, spec.config_cls):
            raise ConfigError(
                f"model {self.name!r} needs cell settings of type {spec.config_cls.__name__}, "
                f"got {type(self.cell).__name__}"
            )
        if isinstance(self.image_size, bool) or not isinstance(self.image_size, int):
            raise ConfigError(f"image_size must be an int number of pixels, got {self.image_size!r}")
        conv_output_shape(self.image_size)  # raises ConfigError when too small
        if not isinstance(self.feature_dim, int) or self.feature_dim < 1:
            raise ConfigError(f"feature_dim must be a positive int, got {self.feature_dim!r}")
        check_readout(self.readout)
        if not 0.0 <= float(self.feature_dropout) < 1.0:
            raise ConfigError(f"feature_dropout must be in [0, 1), got {self.feature_dropout!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; ``ModelConfig.from_dict(c.to_dict()) == c``."""
        return {
            "name": self.name,
            "image_size": self.image_size,
            "feature_dim": self.feature_dim,
            "feature_dropout": self.feature_dropout,
            "readout": self.readout,
            CELL_KEY: dataclasses.asdict(self.cell),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelConfig:
        """Inverse of :meth:`to_dict` (also of a dict written before the rename, with ``"head"``);
        unknown keys raise ConfigError."""
        data = upgrade_model_dict(data)
        if "name" not in data:
            raise ConfigError("model config needs a 'name' (one of the registered models)")
        spec = get_model_spec(data["name"])
        cell = data.pop(CELL_KEY, None) or {}
        check_fields(cls, data)
        return cls(**data, cell=make_cell_config(spec.config_cls, cell, data["name"]))

    @classmethod
    def create(cls, name: str, image_size: int = 128, **overrides: Any) -> ModelConfig:
        """Build from a name and flat overrides: top-level fields or the cell's fields."""
        spec = get_model_spec(name)
        top = {f.name for f in dataclasses.fields(cls)} - {"name", "image_size", "cell"}
        top_kw = {k: v for k, v in overrides.items() if k in top}
        cell_kw = {k: v for k, v in overrides.items() if k not in top}
        cell = make_cell_config(spec.config_cls, cell_kw, name, extra_allowed=top)
        return cls(name=name, image_size=image_size, cell=cell, **top_kw)


def make_cell_config(
    config_cls: type, values: dict[str, Any], name: str, extra_allowed: set[str] | None = None
) -> Any:
    """Instantiate a cell config, turning lists into tuples and unknown keys into ConfigError."""
    fields = {f.name for f in dataclasses.fields(config_cls)}
    unknown = set(values) - fields
    if unknown:
        allowed = sorted(fields | (extra_allowed or set()))
        raise ConfigError(f"unknown setting(s) {sorted(unknown)} for model {name!r}; allowed: {allowed}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    return config_cls(**values)
