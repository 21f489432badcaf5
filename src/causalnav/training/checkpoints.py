"""Checkpoints of a run folder: find them, read their metadata, check a resume, load a policy.

A run folder holds ``best.ckpt`` (lowest validation loss) and ``last.ckpt`` (end of the latest
epoch), both Lightning checkpoints whose ``"causalnav"`` entry carries the training config, the
model name and config, the image size, the dataset info, the code version and the history.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from causalnav.errors import ConfigError, DataError
from causalnav.models import Policy, model_from_config
from causalnav.training.module import CKPT_KEY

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


def check_resume(meta: dict[str, Any], expected: dict[str, Any], ckpt: Path) -> None:
    """``ConfigError`` when ``ckpt``'s run differs from the one about to be trained.

    ``expected`` holds ``model``, ``image_size``, ``model_config``, ``dataset_id`` and
    ``resume_key`` (see :meth:`TrainConfig.resume_key`) of the new run.
    """
    stored_key = {k: v for k, v in meta["train_config"].items() if k in expected["resume_key"]}
    checks = [
        ("model", meta.get("model"), expected["model"]),
        ("image size", meta.get("image_size"), expected["image_size"]),
        ("model config", meta.get("model_config"), expected["model_config"]),
        ("dataset", meta.get("dataset", {}).get("dataset_id"), expected["dataset_id"]),
    ]
    checks += [(f"setting {k}", stored_key.get(k), v) for k, v in expected["resume_key"].items()]
    diffs = [f"{what}: checkpoint has {have!r}, asked for {want!r}"
             for what, have, want in checks if have != want]
    if diffs:
        raise ConfigError(
            f"cannot resume from {ckpt}: it belongs to another run ({'; '.join(diffs)}); use "
            "another --out folder, or delete that run folder to start over"
        )


def policy_from_checkpoint(ckpt: dict[str, Any]) -> Policy:
    """Rebuild the policy of a checkpoint dict and load its weights (train mode, CPU)."""
    meta = ckpt[CKPT_KEY]
    policy = model_from_config(dict(meta["model_config"]))
    state = {k[len(POLICY_PREFIX):]: v for k, v in ckpt["state_dict"].items()
             if k.startswith(POLICY_PREFIX)}
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise DataError(f"the checkpoint's weights do not fit a {meta.get('model')!r} model "
                        f"({err}); the checkpoint is damaged or from another code version") from err
    return policy


@dataclass(frozen=True)
class LoadedRun:
    """A policy loaded from a checkpoint, with the checkpoint's metadata and path."""

    policy: Policy
    meta: dict[str, Any]
    path: Path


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
