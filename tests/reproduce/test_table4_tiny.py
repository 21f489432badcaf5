"""The table4 preset's recipe end to end at tiny sizes: static, chase and hiking collected with
noise and the 1 m cube, trained on target labels with the keypoint readout (static at two seeds,
the others at one), the ten Table 4 cells and the out-of-distribution set flown under free, and the finer measures
and the OOD table in the report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # every stage of a three-task preset (tests/conftest.py::table4_tiny): minutes


def test_every_task_is_collected_and_trained_on_the_recipe(table4_tiny: Path) -> None:
    from causalnav.data.reader import open_dataset

    out = table4_tiny
    sizes = {t: len(open_dataset(out / "data" / f"{t}-forest-yaw-velocity").entries) for t in ("static", "chase", "hiking")}
    assert sizes == {"static": 5, "chase": 4, "hiking": 4}
    seeds = {(p.parents[2].name, p.parents[1].name, p.parent.name)
             for p in (out / "runs" / "yaw-velocity").rglob("summary.json")}
    assert seeds == {(f"{t}-forest", m, s) for m in ("ncp", "cnn")
                     for t, ss in (("static", ("seed0", "seed1")), ("chase", ("seed0",)), ("hiking", ("seed0",)))
                     for s in ss}
    config = json.loads(next((out / "runs").rglob("chase-forest/ncp/seed0/config.json")).read_text())
    assert config["train"]["label"] == "target" and config["model"]["readout"] == "keypoints"


def test_the_ten_cells_are_flown_under_free_with_the_measures_in_the_report(table4_tiny: Path) -> None:
    from causalnav.evaluation.cells import PAPER_CELLS
    from causalnav.evaluation.ood import OOD_SETS
    from causalnav.evaluation.table import build_closed_loop_table

    table = build_closed_loop_table(table4_tiny / "evals")
    ood = {c for c in OOD_SETS["ood"] if "@" not in c}  # the out-of-distribution set, by the static runs
    assert {c for p, w, c, _ in table.entries if (p, w) == ("free", "forest")} == set(PAPER_CELLS) | ood
    assert {c for p, w, c, _ in table.entries if (p, w) == ("free", "neighborhood")} == {"static-clear"}
    for cell in ("occlusion-clear", "chase-fog", "hiking-clear"):
        assert {"ncp", "cnn", "expert", "forward"} <= {r for p, _, c, r in table.entries if (p, c) == ("free", cell)}
    assert table.entries[("free", "forest", "occlusion-clear", "ncp")].n == 2  # the two static seeds
    grid = {(row[2], row[3]) for row in table.measure_grid()[1]}
    assert ("hiking-clear", "NCP") in grid and ("chase-clear", "CNN") in grid
    assert table.occlusion_grid()[1]
    report = (table4_tiny / "report" / "report.md").read_text()
    assert "Finer measures: hiking and chase" in report and "Occlusion: what was tested" in report
    assert "## Out of distribution" in report and "generalise out of distribution" in report
