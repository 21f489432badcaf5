"""`causalnav train` and `causalnav table validation` on real run folders."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from causalnav.cli.main import app
from causalnav.errors import ConfigError, DataError
from causalnav.training import TrainConfig, build_validation_table, train
from causalnav.training.validation_table import PAPER_VALIDATION


def write_summary(root: Path, task: str, world: str, model: str, seed: int, loss: float) -> None:
    run = root / f"{task}-{world}" / model / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({
        "task": task, "world": world, "model": model, "seed": seed, "best_val_loss": loss,
        "finished": True, "dataset_id": f"sha256:{task}{world}",
    }))


def test_table_layout_statistics_and_paper_numbers(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    for seed, loss in enumerate([-0.80, -0.84, -0.82]):
        write_summary(runs, "static", "forest", "ncp", seed, loss)
    write_summary(runs, "static", "neighborhood", "lstm", 0, -0.70)
    write_summary(runs, "chase", "forest", "cfc", 0, -0.90)
    table = build_validation_table(runs)
    assert table.tasks() == ["static", "chase"]
    header, rows = table.grid("static")
    assert header == ["Model", "RedWood Forest (ours)", "RedWood Forest (paper)",
                      "Neighborhood (ours)", "Neighborhood (paper)"]
    assert [r[0] for r in rows] == ["LSTM", "ODE-RNN", "CT-GRU", "NCP"]
    ncp = rows[3]
    assert ncp[1] == "-0.820 ± 0.020 (n=3)" and ncp[2] == "-0.859 ± 0.035"
    assert rows[0][3] == "-0.700 (n=1)" and rows[0][1] == "-"
    _, chase_rows = table.grid("chase")
    assert [r[0] for r in chase_rows] == ["LSTM", "ODE-RNN", "CT-GRU", "NCP", "CfC"]
    assert chase_rows[4][2] == "-"  # the paper has no CfC

    md, csv_path = table.write(tmp_path / "out")
    text = md.read_text()
    assert "## Table 1 - short-term navigation (static target)" in text
    assert "## Table 2 - chasing objects" in text
    assert "| NCP | -0.820 ± 0.020 (n=3) | -0.859 ± 0.035 | - | -0.855 ± 0.008 |" in text
    with csv_path.open() as f:
        rows_csv = list(csv.DictReader(f))
    assert len(rows_csv) == 3
    cell = next(r for r in rows_csv if r["model"] == "ncp")
    assert (cell["n_seeds"], cell["seeds"]) == ("3", "0 1 2")
    assert float(cell["mean"]) == pytest.approx(-0.82) and float(cell["std"]) == pytest.approx(0.02)
    assert float(cell["paper_mean"]) == PAPER_VALIDATION["static"]["forest"]["ncp"][0]


def test_table_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        build_validation_table(tmp_path / "none")
    with pytest.raises(DataError, match="no finished training run"):
        build_validation_table(tmp_path)
    bad = tmp_path / "x" / "summary.json"
    bad.parent.mkdir()
    bad.write_text("{}")
    with pytest.raises(DataError, match="lacks"):
        build_validation_table(tmp_path)


def test_cli_trains_two_models_and_seeds_and_tabulates(blob_dataset: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "runs"
    result = runner.invoke(app, [
        "train", "--model", "cnn", "--model", "lstm", "--data", str(blob_dataset), "--seed", "0", "--seed", "1",
        "--out", str(out), "--epochs", "1", "--window", "16", "--stride", "8",
        "--batch-size", "4", "--limit-batches", "2", "--no-progress", "--in-memory",
    ])
    assert result.exit_code == 0, result.output
    assert "best val loss" in result.output
    for model in ("cnn", "lstm"):
        for seed in (0, 1):
            assert (out / "static-forest" / model / f"seed{seed}" / "best.ckpt").is_file()
    result = runner.invoke(app, ["table", "validation", str(out)])
    assert result.exit_code == 0, result.output
    assert "CNN" in result.output and "LSTM" in result.output and "(n=2)" in result.output
    assert (out / "validation.md").is_file() and (out / "validation.csv").is_file()
    with (out / "validation.csv").open() as f:
        rows = {r["model"]: r for r in csv.DictReader(f)}
    assert sorted(rows) == ["cnn", "lstm"]
    for row in rows.values():
        assert (row["n_seeds"], row["task"], row["world"]) == ("2", "static", "forest")


def test_cli_errors_are_user_errors(blob_dataset: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    result = runner.invoke(app, ["train", "--model", "nope", "--data", str(blob_dataset),
                                 "--out", str(tmp_path)])
    assert isinstance(result.exception, ConfigError) and "known models" in str(result.exception)
    result = runner.invoke(app, ["train", "--data", str(blob_dataset), "--set", "units"])
    assert isinstance(result.exception, ConfigError) and "KEY=VALUE" in str(result.exception)


def test_training_config_overrides_reach_the_model(small_config: Callable[..., TrainConfig]) -> None:
    from causalnav.training import load_run

    run = load_run(train(small_config(epochs=1, model_overrides={"units": 8})))
    assert run.meta["model_config"]["cell"]["units"] == 8
    assert run.policy.state_size > 0
