"""Fixtures of the evaluation tests: a small trained run (real training on a synthetic dataset)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An ``ncp`` run on 32 px frames (one short epoch): a real run folder to fly."""
    from causalnav.data.synthetic import write_synthetic_dataset
    from causalnav.training import TrainConfig, train

    root = tmp_path_factory.mktemp("tiny")
    data = write_synthetic_dataset(root / "static-synthetic", episodes=3, length=80, image_size=32)
    return train(TrainConfig(model="ncp", data=str(data), seed=0, epochs=1, window=16, stride=8,
                             batch_size=4, limit_train_batches=2, out=str(root / "runs"),
                             progress_bar=False))
