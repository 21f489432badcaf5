"""The whole offline pipeline on a tiny real dataset: the expert flies in the simulator,
episodes go to disk, models train on them, and the validation table reads the runs back.

This is the issue's check that training on *real* collected data lowers the validation loss
below the untrained model's (the training tests use small learnable datasets instead).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from causalnav.data.collect import CollectConfig, collect
from causalnav.data.reader import open_dataset
from causalnav.training import TrainConfig, build_validation_table, load_policy, train

pytestmark = pytest.mark.slow  # collects 4 episodes at 64 px and trains two models

IMAGE_SIZE = 64


@pytest.fixture(scope="module")
def real_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("pipeline") / "static-forest"
    collect(CollectConfig(task="static", world="forest", episodes=4, seed=0,
                          image_size=IMAGE_SIZE, out=out, workers=1, progress=False,
                          val_fraction=0.25))
    return out


def test_collected_dataset_is_complete_and_split(real_dataset: Path) -> None:
    ds = open_dataset(real_dataset)
    assert len(ds.entries) == 4 and not ds.skipped
    # collect holds out a test split by default (test_fraction 0.2: 1 of 4 episodes)
    assert sorted(e.split for e in ds.entries) == ["test", "train", "train", "val"]
    assert all(e.length >= 65 for e in ds.entries)


@pytest.mark.parametrize("model", ["lstm", "ncp"])
def test_training_on_real_data_beats_the_untrained_model(
    real_dataset: Path, model: str, tmp_path: Path
) -> None:
    run_dir = train(TrainConfig(model=model, data=str(real_dataset), seed=0, epochs=3,
                                stride=16, limit_train_batches=6, out=str(tmp_path / "runs"),
                                progress_bar=False, in_memory=True))
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["best_val_loss"] < summary["untrained_val_loss"] - 0.05, summary
    policy = load_policy(run_dir)
    assert policy.config.name == model and policy.config.image_size == IMAGE_SIZE

    table = build_validation_table(tmp_path / "runs")
    md_path, csv_path = table.write(tmp_path / "tables")
    assert "static" in md_path.read_text().lower()
    rows = list(csv.DictReader(csv_path.open()))
    ours = [r for r in rows if r["model"] == model]
    assert len(ours) == 1 and ours[0]["world"] == "forest", rows
    assert float(ours[0]["mean"]) == pytest.approx(summary["best_val_loss"], abs=1e-6)
