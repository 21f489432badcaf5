"""Data-parallel training: 2 CPU processes (DDP over gloo) against the 1-process run.

"Like the 1-process run" means here: every global batch holds the same windows (the sampler
gives each process half of each batch of the seeded permutation), so both runs see exactly the
same number of training windows and validate the same windows once each; the untrained model's
validation loss (no dropout, same initial weights) agrees to float precision; after one epoch
the validation loss agrees within 0.02 (the processes draw their own dropout masks, so the
weights are not bit-equal: measured ~3e-4 apart on this data). Lightning starts the second
process by re-running the command, so the DDP run is a `causalnav train` subprocess.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

from causalnav.training import TrainConfig, train
from causalnav.training.datamodule import EpochShuffleSampler, ShardSampler
from causalnav.training.loop.run_files import RunFilesWriter

SETTINGS = dict(model="cnn", seed=0, window=16, stride=4, batch_size=4, limit_train_batches=3,
                device="cpu", threads=1)


def _rows(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def _ddp(data: Path, out: Path, epochs: int) -> None:
    cmd = [sys.executable, "-m", "causalnav", "train", "--data", str(data), "--out", str(out),
           "--model", "cnn", "--seed", "0", "--window", "16", "--stride", "4",
           "--batch-size", "4", "--limit-batches", "3", "--device", "cpu", "--threads", "1",
           "--devices", "2", "--strategy", "ddp", "--epochs", str(epochs), "--no-progress",
           "--in-memory"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]


@pytest.mark.slow
def test_two_cpu_processes_train_like_one(make_dataset: Callable[..., Path],
                                          tmp_path: Path) -> None:
    data = make_dataset(tmp_path / "blob", episodes=6, val_fraction=0.2, test_fraction=0.2)
    threads = torch.get_num_threads()
    try:
        one = train(TrainConfig(data=str(data), epochs=1, out=str(tmp_path / "one"),
                                progress_bar=False, in_memory=True, **SETTINGS))  # type: ignore[arg-type]
    finally:
        torch.set_num_threads(threads)  # threads=1 must not leak into the tests after this one
    _ddp(data, tmp_path / "two", epochs=1)
    two = tmp_path / "two" / one.relative_to(tmp_path / "one")
    a, b = _rows(one), _rows(two)
    assert [r["epoch"] for r in a] == [r["epoch"] for r in b] == ["-1", "0"]
    for ra, rb in zip(a, b, strict=True):
        assert (ra["train_windows"], ra["val_windows"]) == (rb["train_windows"], rb["val_windows"])
    assert int(b[1]["train_windows"]) == 3 * 4  # 3 global batches of 4 windows, 2 per process
    assert float(b[0]["val_loss"]) == pytest.approx(float(a[0]["val_loss"]), abs=1e-6)
    assert float(b[1]["val_loss"]) == pytest.approx(float(a[1]["val_loss"]), abs=0.02)
    sa = json.loads((one / "summary.json").read_text())
    sb = json.loads((two / "summary.json").read_text())
    assert (sa["world_size"], sb["world_size"], sb["backend"]) == (1, 2, "gloo")
    for key in ("constant_val_loss", "constant_test_loss", "straight_val_loss"):
        assert sb[key] == pytest.approx(sa[key], abs=1e-6), key
    assert sb["test_windows"] == sa["test_windows"] > 0
    assert sb["test_loss"] == pytest.approx(sa["test_loss"], abs=0.02)
    # only rank 0 wrote the run folder: one CSV log, no leftover temporary files
    assert sorted(p.name for p in (two / "logs").iterdir()) == ["version_0"]
    assert not list(two.glob("*.tmp*"))

    # the same DDP command with more epochs resumes from last.ckpt
    _ddp(data, tmp_path / "two", epochs=2)
    resumed = _rows(two)
    assert [r["epoch"] for r in resumed] == ["-1", "0", "1"]
    assert resumed[:2] == b  # the epochs already trained are kept as they were
    assert json.loads((two / "summary.json").read_text())["finished"]


def test_ddp_sampler_splits_each_global_batch_and_eval_shards_cover_once() -> None:
    n, batch = 13, 4
    whole = EpochShuffleSampler(n, seed=3, epoch=2, batch_size=batch).permutation()
    parts = [list(EpochShuffleSampler(n, 3, 2, batch_size=batch, rank=r, world_size=2))
             for r in (0, 1)]
    assert len(parts[0]) == len(parts[1]) == 7  # 3 full batches of 2, and 1 of the last 1 + pad
    rebuilt = [w for k in range(4) for r in (0, 1) for w in parts[r][2 * k:2 * k + 2]]
    assert rebuilt[:n] == whole and rebuilt[n:] == whole[:1]  # one window repeated as padding
    shards = [list(ShardSampler(n, r, 2)) for r in (0, 1)]
    assert sorted(shards[0] + shards[1]) == list(range(n))


def test_only_rank_zero_writes_the_run_files(tmp_path: Path) -> None:
    writer = RunFilesWriter(tmp_path, epochs=1)
    rank1 = SimpleNamespace(is_global_zero=False, state=SimpleNamespace(fn=None))
    writer.on_train_epoch_end(rank1, object())  # type: ignore[arg-type]
    writer.on_validation_end(rank1, object())  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []
