"""The reproduce train stage with ``[train] workers = 2``: the runs are trained in two spawned
processes, one torch thread each, and each ends with exactly the weights of the same run trained
here on one thread; every run's epochs are counted; a bad ``workers`` is refused."""

from __future__ import annotations

import csv
import dataclasses
import shutil
from pathlib import Path

import pytest
import torch

from causalnav.errors import ConfigError
from causalnav.reproduce import load_preset
from causalnav.reproduce.pipeline import LiveView, Plan, stage_train
from causalnav.training import TrainConfig, train
from causalnav.training.checkpoints import read_checkpoint


def _losses(run: Path) -> list[tuple[str, ...]]:
    with (run / "metrics.csv").open() as f:
        return [(row["epoch"], row["train_loss"], row["val_loss"]) for row in csv.DictReader(f)]


def _plan(tmp_path: Path, data: Path, workers: int) -> Plan:
    p = load_preset("smoke")
    p = dataclasses.replace(p, data=dataclasses.replace(p.data, yaw=("velocity",)),
                            train=dataclasses.replace(p.train, models=("ncp", "cnn"), window=16, stride=8,
                                                      workers=workers))
    plan = Plan.of(p, tmp_path / "out")
    (ds,) = plan.datasets
    shutil.copytree(data, ds.path)
    return plan


def test_runs_trained_two_at_a_time_equal_runs_trained_here(collected_static_forest: Path, tmp_path: Path) -> None:
    plan = _plan(tmp_path, collected_static_forest, workers=2)
    counted: list[int] = []

    class View(LiveView):
        def stage(self, name: str, total: int, unit: str):  # type: ignore[no-untyped-def]
            assert (name, total) == ("train", 2 * plan.preset.train.epochs)
            return counted.append

    stage_train(plan, View(False), devices=1, strategy=None)
    assert sum(counted) == 2 * plan.preset.train.epochs
    t = plan.preset.train
    for run in plan.runs:
        here = tmp_path / "here"
        train(TrainConfig(model=run.model, data=str(run.dataset.path), seed=run.seed, epochs=t.epochs,
                          window=t.window, stride=t.stride, batch_size=t.batch_size, out=str(here),
                          progress_bar=False, label=t.label, model_overrides=t.settings, threads=1))
        (mine,) = (here / run.path.relative_to(run.root)).parent.glob("seed*")
        a, b = read_checkpoint(run.path / "last.ckpt"), read_checkpoint(mine / "last.ckpt")
        assert a["global_step"] == b["global_step"] > 0 and a["state_dict"].keys() == b["state_dict"].keys()
        assert all(torch.equal(v, b["state_dict"][k]) for k, v in a["state_dict"].items()), run.model
        assert _losses(run.path) == _losses(mine)


def test_a_bad_worker_count_is_refused() -> None:
    p = load_preset("smoke")
    with pytest.raises(ConfigError, match=r"\[train\] workers"):
        dataclasses.replace(p.train, workers=0)
    with pytest.raises(ConfigError, match=r"\[evaluate\] ood_seeds"):
        dataclasses.replace(p.evaluate, ood_seeds=[-1])
