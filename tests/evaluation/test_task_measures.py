"""The finer measures beside success (hiking: blazes reached; chase: the share of the path
followed) and what occlusion tested, on real short flights of the expert and ``forward``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from causalnav.evaluation import EvalConfig, evaluate
from causalnav.evaluation.folders import RECORDS_FILE, read_records
from causalnav.evaluation.table import Measure, build_closed_loop_table

CELLS = ("hiking-clear", "chase-clear", "occlusion-clear")


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The expert and forward, 3 trials in each cell, 20 s flights."""
    out = tmp_path_factory.mktemp("measures")
    evaluate(EvalConfig(pilots=("expert", "forward"), cells=CELLS, trials=3, time_limit_s=20.0, out=out,
                        workers=2, progress=False))
    return out


def _records(root: Path, cell: str, pilot: str) -> list[dict]:
    (folder,) = [p.parent for p in root.rglob(RECORDS_FILE) if f"/{cell}/" in str(p) and f"/{pilot}" in str(p)]
    return list(read_records(folder).values())


@pytest.mark.slow  # real flights: about 3 min for the module
def test_records_carry_the_tasks_measures(flown: Path) -> None:
    for pilot in ("expert", "forward"):
        for r in _records(flown, "hiking-clear", pilot):
            assert r["n_blazes"] == 3 and 0 <= r["markers_reached"] <= 3
            assert (r["markers_reached"] == 3) == r["success"]
        for r in _records(flown, "chase-clear", pilot):
            assert 0.0 <= r["path_fraction"] <= 1.0
            assert r["path_fraction"] == 1.0 or not r["success"]
        for r in _records(flown, "occlusion-clear", pilot):
            assert r["occlusion"] in ("start-hidden", "hidden-window")
            assert r["target_hidden"] or (r["occlusion"] == "hidden-window" and r["sim_time"] < 1.5)
    expert = np.mean([r["path_fraction"] for r in _records(flown, "chase-clear", "expert")])
    forward = np.mean([r["path_fraction"] for r in _records(flown, "chase-clear", "forward")])
    assert expert > 0.5 and expert > forward  # the expert follows the path; forward leaves it
    reached = [r["markers_reached"] for r in _records(flown, "hiking-clear", "expert")]
    assert max(reached) >= 1


@pytest.mark.slow  # real flights: about 3 min for the module
def test_the_table_gives_the_measures_with_bootstrap_intervals_and_what_occlusion_tested(flown: Path) -> None:
    table = build_closed_loop_table(flown)
    entry = table.entries[("paper", "forest", "chase-clear", "expert")]
    m = entry.measure("path_fraction")
    values = [r["path_fraction"] for r in _records(flown, "chase-clear", "expert")]
    assert m is not None and m.n == 3 and m.mean == pytest.approx(np.mean(values))
    assert m.low <= m.mean <= m.high and min(values) <= m.low and m.high <= max(values)
    _header, body = table.measure_grid()
    cells = {(row[2], row[3]) for row in body}
    assert {("hiking-clear", "Expert (ceiling)"), ("chase-clear", "Forward (ignores image)")} <= cells
    assert all("[" in row[-1] and "n=3" in row[-1] for row in body)
    counts = table.entries[("paper", "forest", "occlusion-clear", "expert")].occlusion_counts()
    records = _records(flown, "occlusion-clear", "expert")
    assert sum(n for _, n in counts.values()) == len(records)
    assert sum(won for won, _ in counts.values()) == sum(r["success"] for r in records)
    started = sum(r["occlusion"] == "start-hidden" for r in records)
    assert counts.get("started hidden", (0, 0))[1] == started
    md = table.markdown()
    assert "## Finer measures: hiking and chase" in md and "## Occlusion: what was tested" in md
    assert any(t.title == "occlusion: what was tested" for t in table.rich_tables())


@pytest.mark.slow  # real flights: about 3 min for the module
def test_evaluation_folders_written_before_the_measures_still_read(flown: Path, tmp_path: Path) -> None:
    import shutil

    old = tmp_path / "old"
    shutil.copytree(flown, old)
    for path in old.rglob(RECORDS_FILE):
        lines = [json.loads(line) for line in path.read_text().splitlines()]
        path.write_text("".join(json.dumps({k: v for k, v in r.items() if k not in (
            "markers_reached", "n_blazes", "path_fraction", "occlusion", "target_hidden")}) + "\n" for r in lines))
    table = build_closed_loop_table(old)
    assert table.entries[("paper", "forest", "chase-clear", "expert")].measure("path_fraction") is None
    assert table.measure_grid()[1] == [] and table.occlusion_grid()[1] == []
    assert "Finer measures" not in table.markdown()


def test_the_bootstrap_interval_is_seeded_and_covers_the_mean() -> None:
    values = [0.0, 1.0, 2.0, 3.0, 0.0, 1.0, 3.0, 3.0, 2.0, 1.0]
    a, b = Measure.of(values), Measure.of(values)
    assert a == b and a.low < a.mean < a.high and a.mean == pytest.approx(1.6)
    assert 0.8 < a.low < 1.6 < a.high < 2.4
    assert Measure.of([2.0, 2.0, 2.0]) == Measure(2.0, 2.0, 2.0, 3)  # no spread, no interval
    assert Measure.of([0.25]).text(percent=True) == "25% [25, 25] n=1"
