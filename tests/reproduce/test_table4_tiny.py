"""The table4 preset's recipe end to end at tiny sizes: static, chase and hiking collected with
noise and the 1 m cube, trained on target labels with the keypoint readout (static at two seeds,
the others at one), the ten Table 4 cells and the out-of-distribution set flown under free, and the finer measures
and the OOD table in the report."""

from __future__ import annotations

import json

import pytest

from causalnav.reproduce import Result, load_preset, reproduce

pytestmark = pytest.mark.slow  # every stage of a three-task preset: several minutes

TINY = {"episodes = 300": "episodes = 4", "task_episodes = { chase = 100, hiking = 60 }": "task_episodes = { static = 5 }",
        "image_size = 64": "image_size = 32", 'models = ["ncp", "lstm", "odernn", "ctgru", "cnn"]': 'models = ["ncp", "cnn"]',
        "epochs = 4": "epochs = 1", "window = 64": "window = 16", "stride = 16": "stride = 8", "trials = 30": "trials = 1",
        "frames = 6": "frames = 1", "attention_frames = 100": "attention_frames = 4", 'weathers = ["clear", "fog"]': 'weathers = ["clear"]'}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Result:
    from importlib import resources

    text = resources.files("causalnav.reproduce").joinpath("presets/table4.toml").read_text()
    for old, new in TINY.items():
        assert old in text, old
        text = text.replace(old, new)
    root = tmp_path_factory.mktemp("table4")
    (root / "tiny.toml").write_text(text.replace('name = "table4"', 'name = "table4-tiny"'))
    return reproduce(load_preset(root / "tiny.toml"), root / "results", progress=False)


def test_every_task_is_collected_and_trained_on_the_recipe(tiny: Result) -> None:
    from causalnav.data.reader import open_dataset

    out = tiny.out
    sizes = {t: len(open_dataset(out / "data" / f"{t}-forest-yaw-velocity").entries) for t in ("static", "chase", "hiking")}
    assert sizes == {"static": 5, "chase": 4, "hiking": 4}
    seeds = {(p.parents[2].name, p.parents[1].name, p.parent.name)
             for p in (out / "runs" / "yaw-velocity").rglob("summary.json")}
    assert seeds == {(f"{t}-forest", m, s) for m in ("ncp", "cnn")
                     for t, ss in (("static", ("seed0", "seed1")), ("chase", ("seed0",)), ("hiking", ("seed0",)))
                     for s in ss}
    config = json.loads(next((out / "runs").rglob("chase-forest/ncp/seed0/config.json")).read_text())
    assert config["train"]["label"] == "target" and config["model"]["readout"] == "keypoints"


def test_the_ten_cells_are_flown_under_free_with_the_measures_in_the_report(tiny: Result) -> None:
    from causalnav.evaluation.cells import PAPER_CELLS
    from causalnav.evaluation.ood import OOD_SETS
    from causalnav.evaluation.table import build_closed_loop_table

    table = build_closed_loop_table(tiny.out / "evals")
    ood = {c for c in OOD_SETS["ood"] if "@" not in c}  # the out-of-distribution set, by the static runs
    assert {c for p, w, c, _ in table.entries if (p, w) == ("free", "forest")} == set(PAPER_CELLS) | ood
    assert {c for p, w, c, _ in table.entries if (p, w) == ("free", "neighborhood")} == {"static-clear"}
    for cell in ("occlusion-clear", "chase-fog", "hiking-clear"):
        assert {"ncp", "cnn", "expert", "forward"} <= {r for p, _, c, r in table.entries if (p, c) == ("free", cell)}
    assert table.entries[("free", "forest", "occlusion-clear", "ncp")].n == 2  # the two static seeds
    grid = {(row[2], row[3]) for row in table.measure_grid()[1]}
    assert ("hiking-clear", "NCP") in grid and ("chase-clear", "CNN") in grid
    assert table.occlusion_grid()[1]
    report = (tiny.out / "report" / "report.md").read_text()
    assert "Finer measures: hiking and chase" in report and "Occlusion: what was tested" in report
    assert "## Out of distribution" in report and "generalise out of distribution" in report
