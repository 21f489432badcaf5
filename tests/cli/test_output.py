"""What the command line writes where a person is not looking at a terminal: the tables through a
pipe or into a file (Markdown, every column name whole), and the results page of the docs site
(``causalnav report RESULTS --markdown``). Real flights, a real run, the real commands."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from causalnav.cli.main import app

PRESETS = Path(__file__).resolve().parents[2] / "src" / "causalnav" / "reproduce" / "presets"
#: the paper's Table 4 cells: Rich cut these to "sta…", "cha…", "occ…" without a terminal
TABLE4_COLUMNS = ("static-clear", "static-light-rain", "static-heavy-rain", "occlusion-clear",
                  "chase-heavy-rain", "hiking-clear")


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A results folder as ``causalnav reproduce`` lays it out: the smoke preset's file and an
    evaluation folder of two baselines flown 2 trials on static-clear (32 px, protocol paper)."""
    from causalnav.evaluation import EvalConfig, evaluate

    root = tmp_path_factory.mktemp("results")
    shutil.copy(PRESETS / "smoke.toml", root / "preset.toml")
    evaluate(EvalConfig(pilots=("straight", "forward"), cells=("static-clear",), trials=2, seed=0,
                        out=root / "evals", progress=False))
    return root


def test_a_piped_closed_loop_table_keeps_every_column_name(results: Path, tmp_path: Path) -> None:
    runner = CliRunner()  # its stdout is not a terminal, as a pipe or a file
    out = runner.invoke(app, ["table", "closed-loop", str(results / "evals"), "--layout", "paper",
                              "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output
    assert "…" not in out.output
    header = next(line for line in out.output.splitlines() if line.startswith("| Pilot |"))
    for column in TABLE4_COLUMNS:
        assert f"| {column} |" in header + " |"
    assert "### closed-loop success, protocol paper, forest" in out.output
    straight = next(line for line in out.output.splitlines() if line.startswith("| Straight at target (blind) |"))
    assert straight.count("|") == header.count("|")  # one cell per column, nothing wrapped
    assert "n=2" in straight
    assert (tmp_path / "closed_loop_paper.md").is_file()


def test_a_piped_validation_table_keeps_every_column_name(tmp_path: Path) -> None:
    from causalnav.data.synthetic import write_synthetic_dataset
    from causalnav.training import TrainConfig, train

    data = write_synthetic_dataset(tmp_path / "static-synthetic", episodes=3, length=80, image_size=32)
    train(TrainConfig(model="cnn", data=str(data), seed=0, epochs=1, window=16, stride=8, batch_size=4,
                      limit_train_batches=2, out=str(tmp_path / "runs"), progress_bar=False))
    out = CliRunner().invoke(app, ["table", "validation", str(tmp_path / "runs")])
    assert out.exit_code == 0, out.output
    assert "…" not in out.output
    for column in ("| Model |", "| untrained val |", "| beats constant? |", "| Δ test |"):
        assert column in out.output
    assert "| CNN |" in out.output


def test_the_results_page_says_what_made_it_and_holds_the_tables(results: Path, tmp_path: Path) -> None:
    import causalnav

    page = tmp_path / "docs" / "results" / "smoke.md"
    out = CliRunner().invoke(app, ["report", str(results), "--markdown", str(page)])
    assert out.exit_code == 0, out.output
    text = page.read_text()
    assert text.startswith("# Results: preset `smoke`\n")
    assert f"results folder `{results}`" in text and f"this page by `{causalnav.code_version()}`" in text
    assert f"`causalnav report {results} --markdown {page}`" in text
    assert "## Closed-loop success per cell flown" in text
    assert "## Closed loop in the layout of the paper's Table 4" in text
    assert "| Straight at target (blind) | 100% [34, 100] n=2" in text  # straight reaches the target
    assert "Offline" not in text and "DAgger" not in text  # nothing here to show
    assert not (results / "report").exists()  # the page only: the report is not rebuilt


def test_a_results_page_needs_a_results_folder_and_a_markdown_name(results: Path, tmp_path: Path) -> None:
    out = CliRunner().invoke(app, ["report", str(tmp_path), "--markdown", str(tmp_path / "page.md")])
    assert out.exit_code != 0 and "holds no preset.toml" in str(out.exception)
    out = CliRunner().invoke(app, ["report", str(results), "--markdown", str(tmp_path / "page.html")])
    assert out.exit_code != 0 and "give a Markdown file name" in str(out.exception)
