"""The human-readable files of a run folder: ``config.json``, ``metrics.csv``, ``summary.json``.

They are rewritten from the module's history after every epoch, so they always agree with
``last.ckpt`` (which carries the same history) and a resumed run rewrites them identically.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
from lightning.pytorch.trainer.states import TrainerFn

from causalnav.files import write_atomic
from causalnav.training.module import UNTRAINED_EPOCH, PolicyModule

CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.csv"
SUMMARY_FILE = "summary.json"
METRICS_COLUMNS = ("epoch", "train_loss", "val_loss", "train_windows", "val_windows",
                   "train_seconds", "windows_per_s")


def _json_number(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_config(run_dir: Path, data: dict[str, Any]) -> None:
    """``config.json``: the training config, model config, dataset info and code version."""
    write_atomic(run_dir / CONFIG_FILE, json.dumps(data, indent=1, sort_keys=True) + "\n")


def write_metrics(run_dir: Path, history: list[dict[str, Any]]) -> None:
    """``metrics.csv``: one row per epoch (epoch -1 = the untrained model)."""
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=METRICS_COLUMNS, extrasaction="ignore")
    writer.writeheader()
    for entry in history:
        writer.writerow({k: ("" if _json_number(v) is None else v) for k, v in entry.items()})
    write_atomic(run_dir / METRICS_FILE, text.getvalue())


def summarize(module: PolicyModule, epochs: int) -> dict[str, Any]:
    """The run's summary from the module's history, metadata and test result.

    Beside the best validation loss (and its epoch) it holds what the validation table needs to
    judge it: the number of windows and episodes it was measured on, the loss of the best
    constant direction fitted on the training windows and of "straight ahead" on the same
    windows, and, once training has ended, the best checkpoint's loss on the held-out test split
    (``test_loss`` ``None`` and ``test_split`` false when the dataset has none).
    """
    meta, history = module.meta, module.history
    untrained = next((h for h in history if h["epoch"] == UNTRAINED_EPOCH), None)
    trained = [h for h in history if h["epoch"] != UNTRAINED_EPOCH]
    best = min(trained, key=lambda h: h["val_loss"]) if trained else None
    speeds = [h["windows_per_s"] for h in trained if math.isfinite(h["windows_per_s"])]
    dataset = meta["dataset"]
    splits = meta.get("splits") or {}
    constant = meta.get("constant") or {}
    test = module.test_result or {}
    test_split = splits.get("test")
    summary = {
        "task": dataset["task"], "world": dataset["world"], "model": meta["model"],
        "seed": module.config.seed, "image_size": meta["image_size"],
        "best_val_loss": best["val_loss"] if best else None,
        "best_epoch": best["epoch"] if best else None,
        "untrained_val_loss": untrained["val_loss"] if untrained else None,
        "val_windows": best["val_windows"] if best else None,
        "val_episodes": (splits.get("val") or {}).get("episodes"),
        "val_stride": module.config.val_stride, "window": module.config.window,
        "train_windows_total": (splits.get("train") or {}).get("windows"),
        "train_episodes": (splits.get("train") or {}).get("episodes"),
        "constant_direction": constant.get("direction"),
        "constant_val_loss": best.get("constant_val_loss") if best else None,
        "straight_val_loss": best.get("straight_val_loss") if best else None,
        "test_split": test_split is not None,
        "test_loss": test.get("test_loss"),
        "test_windows": test.get("test_windows"),
        "test_episodes": test_split["episodes"] if test_split else None,
        "constant_test_loss": test.get("constant_test_loss"),
        "straight_test_loss": test.get("straight_test_loss"),
        "world_size": meta.get("world_size", 1), "backend": meta.get("backend"),
        "last_epoch": trained[-1]["epoch"] if trained else None,
        "epochs": epochs,
        "finished": bool(trained) and trained[-1]["epoch"] + 1 >= epochs,
        "windows_per_s": sum(speeds) / len(speeds) if speeds else None,
        "parameters": meta.get("parameters"),
        "dataset_id": dataset["dataset_id"], "dataset_path": dataset["path"],
        "code_version": meta["code_version"],
    }
    return {k: _json_number(v) for k, v in summary.items()}


def is_writer(trainer: pl.Trainer) -> bool:
    """Whether this process writes the run's files: the only one, or rank 0 of a DDP run."""
    return bool(trainer.is_global_zero)


def write_summary(run_dir: Path, module: PolicyModule, epochs: int) -> dict[str, Any]:
    """Write ``summary.json``; return it."""
    summary = summarize(module, epochs)
    write_atomic(run_dir / SUMMARY_FILE, json.dumps(summary, indent=1, sort_keys=True) + "\n")
    return summary


class RunFilesWriter(pl.Callback):
    """Rewrites ``metrics.csv`` and ``summary.json`` after the untrained check and each epoch
    (in rank 0 only under DDP)."""

    def __init__(self, run_dir: Path, epochs: int) -> None:
        self.run_dir, self.epochs = run_dir, epochs

    def _write(self, trainer: pl.Trainer, module: pl.LightningModule) -> None:
        if is_writer(trainer) and isinstance(module, PolicyModule):
            write_metrics(self.run_dir, module.history)
            write_summary(self.run_dir, module, self.epochs)

    def on_validation_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.state.fn != TrainerFn.FITTING:
            self._write(trainer, pl_module)

    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._write(trainer, pl_module)
