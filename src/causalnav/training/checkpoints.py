"""Resuming a run: is the checkpoint in the run folder the same run as the one about to train?

Reading checkpoints and loading a policy live in :mod:`causalnav.models.run` (torch only).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from causalnav.errors import ConfigError
from causalnav.models.config import upgrade_model_dict
from causalnav.models.run import BEST, CKPT_KEY, LAST, checkpoint_meta, read_checkpoint

__all__ = ["BEST", "CKPT_KEY", "LAST", "check_resume", "checkpoint_meta", "read_checkpoint"]


def check_resume(meta: dict[str, Any], expected: dict[str, Any], ckpt: Path) -> None:
    """``ConfigError`` when ``ckpt``'s run differs from the one about to be trained.

    ``expected`` holds ``model``, ``image_size``, ``model_config``, ``dataset_id`` and
    ``resume_key`` (see :meth:`TrainConfig.resume_key`) of the new run.
    """
    stored_key = {k: v for k, v in meta["train_config"].items() if k in expected["resume_key"]}
    if "val_stride" in stored_key and stored_key["val_stride"] is None:
        # runs made before the default became overlapping windows validated at stride = window
        stored_key["val_stride"] = meta["train_config"].get("window")
    if "label" in expected["resume_key"] and "label" not in meta["train_config"]:
        stored_key["label"] = "displacement"  # runs made before expert labels existed
    if "augment" in expected["resume_key"] and "augment" not in meta["train_config"]:
        stored_key["augment"] = ()  # runs made before augmentations existed
    if isinstance(stored_key.get("augment"), list):
        stored_key["augment"] = tuple(stored_key["augment"])  # JSON keeps tuples as lists
    checks = [
        ("model", meta.get("model"), expected["model"]),
        ("image size", meta.get("image_size"), expected["image_size"]),
        # a run written before the rename stores the cell settings under "head"
        ("model config", upgrade_model_dict(meta.get("model_config") or {}),
         upgrade_model_dict(expected["model_config"])),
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
