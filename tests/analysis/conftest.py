"""Fixtures of the analysis commands' tests: a tiny real dataset, two runs trained on it, and a
closed-loop flight of one of them recorded by ``evaluate --video``."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def real_dataset(collected_static_forest: Path) -> Path:
    """2 expert episodes (static task, forest, 32 px): one train, one val, no test split (the
    session's :func:`collected_static_forest`, shared with the collection tests)."""
    return collected_static_forest


def _train(model: str, data: Path, out: Path) -> Path:
    from causalnav.training import TrainConfig, train

    return train(TrainConfig(model=model, data=str(data), epochs=1, window=16, stride=8,
                             batch_size=4, limit_train_batches=2, progress_bar=False,
                             out=str(out)))


@pytest.fixture(scope="session")
def ncp_run(real_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An ``ncp`` run (one short epoch) on :func:`real_dataset`."""
    return _train("ncp", real_dataset, tmp_path_factory.mktemp("analysis-runs"))


@pytest.fixture(scope="session")
def lstm_run(real_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An ``lstm`` run (one short epoch) on :func:`real_dataset`."""
    return _train("lstm", real_dataset, tmp_path_factory.mktemp("analysis-runs"))


@pytest.fixture(scope="session")
def flights(ncp_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``flights/`` folder of one 3-second closed-loop trial of :func:`ncp_run`."""
    from causalnav.evaluation import EvalConfig, evaluate

    out = evaluate(EvalConfig(pilots=(str(ncp_run),), trials=1, video=1, time_limit_s=3.0,
                              out=tmp_path_factory.mktemp("analysis-evals"), progress=False))
    (folder,) = sorted(Path(out).rglob("flights"))
    return folder
