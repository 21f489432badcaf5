"""Run folders: find a run's checkpoints, read their metadata, load the policy ready to fly.

A run folder (written by ``causalnav train``) holds ``best.ckpt`` (lowest validation loss) and
``last.ckpt`` (end of the latest epoch). Each is a plain ``torch.save`` dict with the weights
under ``"state_dict"`` and our metadata under ``"causalnav"``: the training config, the model
name and config, the image size, the dataset it was trained on (task, world, flight speed, yaw
rule, control rate), the code version and the history. Loading needs torch alone (no Lightning):
a run is flown, explained and evaluated without the trainer.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from causalnav.errors import ConfigError, DataError
from causalnav.models.config import ModelConfig
from causalnav.models.policy import Policy

#: Key of our metadata in a checkpoint dict.
CKPT_KEY = "causalnav"

BEST = "best.ckpt"
LAST = "last.ckpt"
CHECKPOINTS = {"best": BEST, "last": LAST}
#: Prefix of the policy's weights in the Lightning module's state dict.
POLICY_PREFIX = "policy."


def resolve_checkpoint(run_or_ckpt: str | os.PathLike[str], which: str = "best") -> Path:
    """The checkpoint file for a run folder (``which`` = ``"best"`` or ``"last"``) or a file path."""
    path = Path(run_or_ckpt)
    if path.is_file():
        return path
    if which not in CHECKPOINTS:
        raise ConfigError(f"which={which!r}; use one of {sorted(CHECKPOINTS)}")
    if not path.is_dir():
        raise DataError(f"{path} is neither a run folder nor a checkpoint file; give the folder "
                        "causalnav train wrote (runs/<task>-<world>/<model>/seed<k>)")
    ckpt = path / CHECKPOINTS[which]
    if not ckpt.is_file():
        raise DataError(f"run folder {path} has no {ckpt.name} (no epoch finished yet?); "
                        "train it with causalnav train")
    return ckpt


def read_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The whole checkpoint dict (on the CPU); ``DataError`` when it is not a causalnav one."""
    path = Path(path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a damaged or foreign file
        raise DataError(f"{path} cannot be read as a checkpoint ({type(err).__name__}: {err}); "
                        "it is damaged or was not written by causalnav train") from err
    if not isinstance(ckpt, dict) or CKPT_KEY not in ckpt or "state_dict" not in ckpt:
        raise DataError(f"{path} is not a causalnav training checkpoint (no {CKPT_KEY!r} entry)")
    return ckpt


def checkpoint_meta(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``"causalnav"`` metadata of a checkpoint (config, model, dataset, history, ...)."""
    return dict(read_checkpoint(path)[CKPT_KEY])


def policy_from_checkpoint(ckpt: dict[str, Any]) -> Policy:
    """Rebuild the policy of a checkpoint dict and load its weights (train mode, CPU)."""
    meta = ckpt[CKPT_KEY]
    policy = Policy(ModelConfig.from_dict(dict(meta["model_config"])))
    state = {k[len(POLICY_PREFIX):]: v for k, v in ckpt["state_dict"].items()
             if k.startswith(POLICY_PREFIX)}
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise DataError(f"the checkpoint's weights do not fit a {meta.get('model')!r} model "
                        f"({err}); the checkpoint is damaged or from another code version") from err
    return policy


@dataclass(frozen=True)
class FlightSpec:
    """What flying a policy needs to know about the data it imitated.

    Attributes:
        speed: the expert's cruise speed, m/s (the policy outputs a direction; this is its length).
        yaw: the expert's yaw rule while recording (``"target"``: faces the marker, the paper's;
            ``"velocity"``: follows its own motion), and yaw_rate its turn rate there, rad/s.
        control_rate_hz: the control and recording rate (one frame per step).
        task: the task it was trained on; world: its world kind; image_size: its frames' side, px.
    """

    speed: float
    yaw: str
    yaw_rate: float
    control_rate_hz: float
    task: str
    world: str
    image_size: int


@dataclass(frozen=True)
class LoadedRun:
    """A policy loaded from a checkpoint, with the checkpoint's metadata and path."""

    policy: Policy
    meta: dict[str, Any]
    path: Path

    @property
    def flight(self) -> FlightSpec:
        """How to fly it (from the dataset info stored at training time)."""
        return flight_spec(self.meta, self.path)

    @property
    def name(self) -> str:
        """``<model>/seed<k>`` for tables."""
        return f"{self.meta.get('model')}/seed{self.meta.get('train_config', {}).get('seed', 0)}"


def flight_spec(meta: dict[str, Any], path: Path | str = "checkpoint") -> FlightSpec:
    """The :class:`FlightSpec` of a checkpoint's metadata; ``DataError`` for a run trained before
    the flight settings were stored (retrain it)."""
    ds = meta.get("dataset", {})
    missing = [k for k in ("speed", "yaw", "yaw_rate", "control_rate_hz") if k not in ds]
    if missing:
        raise DataError(f"{path} does not record the flight settings {missing} of its dataset (it "
                        "was trained by an older causalnav); train it again to fly it")
    return FlightSpec(speed=float(ds["speed"]), yaw=str(ds["yaw"]),
                      yaw_rate=float(ds["yaw_rate"]), control_rate_hz=float(ds["control_rate_hz"]), task=str(ds["task"]),
                      world=str(ds["world"]), image_size=int(meta["image_size"]))


def load_run(run_or_ckpt: str | os.PathLike[str], *, which: str = "best",
             device: str | torch.device = "cpu", model: str | None = None,
             image_size: int | None = None) -> LoadedRun:
    """Load a run's policy (eval mode, on ``device``) and metadata.

    ``model`` / ``image_size``, when given, must match the checkpoint (``ConfigError`` otherwise),
    so a caller that expects, say, a 128-pixel NCP cannot silently get something else.
    """
    path = resolve_checkpoint(run_or_ckpt, which)
    ckpt = read_checkpoint(path)
    meta = dict(ckpt[CKPT_KEY])
    if model is not None and meta.get("model") != model:
        raise ConfigError(f"{path} holds a {meta.get('model')!r} model, not {model!r}; load the "
                          f"run of {model!r} or drop the model check")
    if image_size is not None and meta.get("image_size") != image_size:
        raise ConfigError(f"{path} was trained on {meta.get('image_size')}-pixel images, not "
                          f"{image_size}; render at {meta.get('image_size')} px or load another run")
    policy = policy_from_checkpoint(ckpt).to(device).eval()
    return LoadedRun(policy=policy, meta=meta, path=path)


def load_policy(run_or_ckpt: str | os.PathLike[str], *, which: str = "best",
                device: str | torch.device = "cpu", model: str | None = None,
                image_size: int | None = None) -> Policy:
    """One call from a run folder (or checkpoint file) to a policy in eval mode, ready to fly.

    ``policy.step(image (1, 3, H, W) in [0, 1], state, dt) -> (direction (1, 3), state)``;
    ``policy.config.image_size`` says which ``H = W`` it wants. See :func:`load_run`.
    """
    return load_run(run_or_ckpt, which=which, device=device, model=model,
                    image_size=image_size).policy
