"""The validation table against the best constant direction, with held-out test numbers: a
model that reads its images beats the constant on learnable data, one that does not is called
out, and the table says which is which."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import torch
from typer.testing import CliRunner

from causalnav.cli.main import app
from causalnav.data.windows import WindowDataset
from causalnav.models.inputs import frames_to_input
from causalnav.training import TrainConfig, build_validation_table, cosine_terms, load_policy, train
from causalnav.training.baselines import fit_constant
from causalnav.training.validation_table import CONSTANT_TITLE, STRAIGHT_TITLE, verdict

WINDOW = 16


@pytest.fixture(scope="module")
def runs(make_dataset: Callable[..., Path], tmp_path_factory: pytest.TempPathFactory
         ) -> tuple[Path, Path]:
    """Blob data with a test split (4 train, 1 val, 1 test episodes); a CNN trained on it (two
    seeds) and an LSTM stopped after one batch."""
    root = tmp_path_factory.mktemp("honest")
    data = make_dataset(root / "blob", episodes=6, val_fraction=0.2, test_fraction=0.2)
    base: dict[str, Any] = dict(data=str(data), window=WINDOW, stride=4, batch_size=4, lr=2e-3,
                                out=str(root / "runs"), progress_bar=False, in_memory=True)
    for seed in (0, 1):
        train(TrainConfig(model="cnn", seed=seed, epochs=4, limit_train_batches=10, **base))
    train(TrainConfig(model="lstm", seed=0, epochs=1, limit_train_batches=1, **base))
    return data, root / "runs"


def _loss(directions: Callable[[torch.Tensor], torch.Tensor], windows: WindowDataset) -> float:
    total = count = 0.0
    with torch.no_grad():
        for i in range(len(windows)):
            images, labels = windows[i]
            t, c = cosine_terms(directions(images[None]), labels[None])
            total, count = total + float(t), count + float(c)
    return total / count


def test_summary_holds_test_and_constant_numbers_measured_on_the_same_windows(
        runs: tuple[Path, Path]) -> None:
    data, out = runs
    run_dir = out / "static-forest" / "cnn" / "seed0"
    s = json.loads((run_dir / "summary.json").read_text())
    stride = s["val_stride"]
    val = WindowDataset(data, "val", window=WINDOW, stride=stride, transform=frames_to_input)
    test = WindowDataset(data, "test", window=WINDOW, stride=stride, transform=frames_to_input)
    assert set(val.episodes).isdisjoint(test.episodes)
    assert (s["val_windows"], s["val_episodes"]) == (len(val), 1)
    assert (s["test_windows"], s["test_episodes"], s["test_split"]) == (len(test), 1, True)
    assert (s["train_episodes"], s["train_windows_total"]) == (4, 4 * len(range(0, 80 - WINDOW, 4)))
    # the best checkpoint scores the recorded test loss, computed here independently
    policy = load_policy(run_dir)
    assert _loss(lambda x: policy(x)[0], test) == pytest.approx(s["test_loss"], abs=1e-5)
    # the constant is fitted on the training windows and scored on the same windows
    fit = fit_constant(WindowDataset(data, "train", window=WINDOW, stride=4))
    assert s["constant_direction"] == pytest.approx(fit["direction"])
    c = torch.tensor(fit["direction"], dtype=torch.float32)
    for split, windows in (("val", val), ("test", test)):
        const = _loss(lambda x, c=c: c.expand(1, WINDOW, 3), windows)
        assert s[f"constant_{split}_loss"] == pytest.approx(const, abs=1e-6)
        ahead = torch.tensor([1.0, 0.0, 0.0])
        assert s[f"straight_{split}_loss"] == pytest.approx(
            _loss(lambda x, a=ahead: a.expand(1, WINDOW, 3), windows), abs=1e-6)


def test_a_model_that_reads_its_images_beats_the_constant_and_the_table_says_so(
        runs: tuple[Path, Path]) -> None:
    _, out = runs
    for seed in (0, 1):
        s = json.loads((out / "static-forest" / "cnn" / f"seed{seed}" / "summary.json").read_text())
        assert s["best_val_loss"] < s["constant_val_loss"] - 0.03, s
        assert s["test_loss"] < s["constant_test_loss"] - 0.03, s
    lstm = json.loads((out / "static-forest" / "lstm" / "seed0" / "summary.json").read_text())
    assert lstm["test_loss"] > lstm["constant_test_loss"]  # one batch is not enough

    table = build_validation_table(out)
    header, rows = table.detail("static", "forest")
    by_model = {r[0]: dict(zip(header, r, strict=True)) for r in rows}
    assert list(by_model)[:2] == ["CNN", "LSTM"]
    assert [t.split(" (reference")[0] for t in list(by_model)[2:]] == [CONSTANT_TITLE,
                                                                        STRAIGHT_TITLE]
    assert by_model["CNN"]["beats constant?"] == "yes [test]"
    assert by_model["CNN"]["seeds"] == "2"
    assert by_model["LSTM"]["beats constant?"] == "can't tell (1 seed) [test]"
    assert by_model["LSTM"]["paper val"] == "-0.823 ± 0.006"
    assert all(by_model[t]["test"] != "-" for t in list(by_model)[2:])
    assert sum("(reference)" in t for t in by_model) == 1
    sizes = table.sizes("static", "forest")
    assert "val: 8 windows (stride 8) from 1 episode; test: 8 windows from 1 held-out episode" \
        in sizes
    # the paper's layout gets the constants as rows too
    _, grid = table.grid("static")
    assert [r[0] for r in grid[-2:]] == [CONSTANT_TITLE, STRAIGHT_TITLE]
    assert grid[-2][1] != "-" and grid[-1][1] != "-"

    result = CliRunner().invoke(app, ["table", "validation", str(out), "--out", str(out / "t")])
    assert result.exit_code == 0, result.output
    assert "beats constant?" in result.output and "Best constant" in result.output
    assert "yes [test]" in result.output
    text = (out / "t" / "validation.md").read_text()
    assert "| CNN | 2 |" in text and "yes [test]" in text and "can't tell (1 seed)" in text
    with (out / "t" / "validation.csv").open() as f:
        rows_csv = {r["model"]: r for r in csv.DictReader(f)}
    assert rows_csv["cnn"]["beats_constant"] == "yes" and rows_csv["cnn"]["verdict_split"] == "test"
    assert float(rows_csv["cnn"]["delta_test_mean"]) < 0 < float(rows_csv["lstm"]["delta_test_mean"])
    assert rows_csv["cnn"]["constant_test"] == rows_csv["lstm"]["constant_test"] != ""
    assert rows_csv["cnn"]["reference"] in ("constant", "straight")


def test_verdict_follows_the_numbers_and_their_seed_spread() -> None:
    assert verdict([-0.05, -0.04, -0.06]) == "yes"
    assert verdict([0.01, 0.02]) == "no (worse)"
    assert verdict([-0.03, 0.02]) == "no (tie)"  # better on average, within the spread
    assert verdict([0.0]) == "can't tell (1 seed)"
    assert verdict([-0.01]) == verdict([0.05]) == "can't tell (1 seed)"  # no spread to judge by
    assert verdict([]) == "-"


def _summary(root: Path, model: str, seed: int, **numbers: Any) -> None:
    run = root / "static-forest" / model / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps({
        "task": "static", "world": "forest", "model": model, "seed": seed, "finished": True,
        "dataset_id": "sha256:x", **numbers}))


def test_table_from_summaries_with_and_without_test_splits(tmp_path: Path) -> None:
    # a model that ties the constant on test (mean below it, but within the seed spread)
    for seed, (val, test) in enumerate([(-0.91, -0.905), (-0.89, -0.895)]):
        _summary(tmp_path, "ncp", seed, best_val_loss=val, test_loss=test,
                 untrained_val_loss=-0.5, constant_val_loss=-0.90, constant_test_loss=-0.90,
                 straight_val_loss=-0.895, straight_test_loss=-0.899, val_windows=21,
                 val_episodes=2, val_stride=8, test_windows=29, test_episodes=2)
    # a run from before test splits and constants: only its validation number
    _summary(tmp_path, "lstm", 0, best_val_loss=-0.88)
    table = build_validation_table(tmp_path)
    header, rows = table.detail("static", "forest")
    lstm, ncp = (dict(zip(header, r, strict=True)) for r in rows[:2])  # in model order
    assert ncp["beats constant?"] == "no (tie) [test]"
    assert ncp["val"] == "-0.900 ± 0.014" and ncp["test"] == "-0.900 ± 0.007"
    assert ncp["Δ val"] == "+0.000 ± 0.014" and ncp["untrained val"] == "-0.500 ± 0.000"
    assert lstm["test"] == "no test split" and lstm["beats constant?"] == "-"
    assert [r[0] for r in rows[2:]] == [CONSTANT_TITLE + " (reference)", STRAIGHT_TITLE]
    assert rows[2][2:4] == ["-0.900", "-0.900"]
    sizes = table.sizes("static", "forest")
    assert "val: 21 windows (stride 8) from 2 episodes; test: 29 windows" in sizes
    assert "some runs have no test number" in sizes
    assert "no test split" in table.markdown()
    old = tmp_path / "old"
    _summary(old, "lstm", 0, best_val_loss=-0.88)
    assert "written before this table" in build_validation_table(old).sizes("static", "forest")


def test_the_reference_is_the_constant_that_does_better_on_validation(tmp_path: Path) -> None:
    """Straight ahead needs no data: when it beats the fitted constant on validation, models are
    judged against it (the test split never chooses)."""
    _summary(tmp_path, "ncp", 0, best_val_loss=-0.93, test_loss=-0.91, constant_val_loss=-0.92,
             constant_test_loss=-0.95, straight_val_loss=-0.94, straight_test_loss=-0.90)
    table = build_validation_table(tmp_path)
    cell = table.results[("static", "forest", "ncp")]
    assert cell.references() == ["straight"]
    assert cell.deltas("val") == pytest.approx([0.01]) and cell.deltas("test") == pytest.approx([-0.01])
    assert cell.beats_constant == "can't tell (1 seed)"  # one seed; its Δ on test is the number
    _, rows = table.detail("static", "forest")
    assert [r[0] for r in rows[1:]] == [CONSTANT_TITLE, STRAIGHT_TITLE + " (reference)"]
