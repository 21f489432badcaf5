"""``causalnav table rows``: ablation rows (evaluation folders flown on the same starts) compared
row against row, with why each row's flights failed; on real flights."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from causalnav.errors import ConfigError
from causalnav.evaluation import EvalConfig, evaluate
from causalnav.evaluation.rows import build_rows, parse_rows


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """straight and forward, 2 trials of 3 s flights (straight times out, forward crashes or times out)."""
    out = tmp_path_factory.mktemp("rows") / "a"
    evaluate(EvalConfig(pilots=("straight", "forward"), protocol="free", trials=2, time_limit_s=3.0, out=out,
                        progress=False))
    return out


def _rows(flown: Path, tmp_path: Path) -> dict[str, Path]:
    """Three rows: the flights, a copy, and a copy where forward's first trial is made a success."""
    b, c = tmp_path / "b", tmp_path / "c"
    shutil.copytree(flown, b)
    shutil.copytree(flown, c)
    jsonl = c / "forward" / "free" / "forest" / "static-clear" / "episodes.jsonl"
    records = [json.loads(line) for line in jsonl.read_text().splitlines()]
    records[0].update(success=True, reason="ok")
    jsonl.write_text("".join(json.dumps(r) + "\n" for r in records))
    return parse_rows([f"first={flown}", f"same={b}", f"better={c}"])


def test_rows_pair_each_row_with_the_one_before_and_the_first(flown: Path, tmp_path: Path) -> None:
    rows = build_rows(_rows(flown, tmp_path), ["forward"])
    assert rows.pairs() == [("same", "first"), ("better", "same"), ("better", "first")]
    found = {(p.a, p.b): p for p in rows.comparisons()}
    assert set(found) == {("forward same", "forward first"), ("forward better", "forward same"),
                          ("forward better", "forward first")}
    assert found[("forward same", "forward first")].difference == 0
    better = found[("forward better", "forward first")]
    assert better.paired and better.n == 2 and better.difference == pytest.approx(0.5)
    # the failures: forward in every row, the baselines' other pilots in the first row only
    failures = rows.failures()
    assert {(row, pilot) for row, pilot, *_ in failures} == {("first", "forward"), ("first", "straight"),
                                                             ("same", "forward"), ("better", "forward")}
    reasons = {row: r for row, pilot, _, _, r in failures if pilot == "forward"}
    assert reasons["better"].get("ok") == 1 and "ok" not in reasons["first"]
    assert sum(reasons["first"].values()) == 2
    text = rows.markdown()
    assert "- forward better - first: pooled +50 points" in text and "| better | forward | static-clear | 2 |" in text


def test_the_command_prints_and_writes_the_rows(flown: Path, tmp_path: Path) -> None:
    from causalnav.cli.main import app

    rows = _rows(flown, tmp_path)
    args = ["table", "rows", *(f"{k}={v}" for k, v in rows.items()), "--model", "forward", "--out", str(tmp_path / "rows.md")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "## Failures per row" in result.output and (tmp_path / "rows.md").read_text() in result.output
    unknown = CliRunner().invoke(app, ["table", "rows", *(f"{k}={v}" for k, v in rows.items()), "--model", "ncp"])
    assert unknown.exit_code != 0 and "no row flew ncp" in str(unknown.exception)


def test_bad_rows_are_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="NAME=EVALS"):
        parse_rows(["target", f"b={tmp_path}"])
    with pytest.raises(ConfigError, match="given twice"):
        parse_rows([f"a={tmp_path}", f"a={tmp_path}"])
    with pytest.raises(ConfigError, match="no evaluation folder at"):
        parse_rows([f"a={tmp_path}", f"b={tmp_path / 'missing'}"])
    with pytest.raises(ConfigError, match="at least two rows"):
        parse_rows([f"a={tmp_path}"])
