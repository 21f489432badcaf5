"""Out of distribution: the range test (``static-far``, ``--target-distance``), cells flown in
another world (``@neighborhood``), the OOD table's rows and drops, and its verdict, on real
flights of tiny networks trained on real forest data and of the baselines."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.evaluation import EvalConfig, evaluate
from causalnav.evaluation.ood import OOD_CELLS, cells_by_world, split_world
from causalnav.evaluation.ood_table import (
    Condition,
    OodEntry,
    OodTable,
    build_ood_table,
    reference_condition,
)
from causalnav.report.findings import CANNOT_TELL, CONTRADICTS, SUPPORTS, Estimate, rate_difference
from causalnav.report.ood import ood_finding
from causalnav.tasks.far import (
    FAR_DISTANCE,
    check_target_distance,
    distance_options,
    parse_distance,
)


def start_distances(task: str, options: dict | None, seeds: range) -> list[float]:
    """Horizontal distance (m) of the placed target from the drone at the start, per seed."""
    from causalnav.sim.registry import make_env
    from causalnav.tasks.protocol import make_task

    env = make_env("forest", task=make_task(task, options), image_size=32)
    try:
        out = []
        for seed in seeds:
            env.reset(seed=seed, options={"world_seed": 5})  # one world: built once
            inner = env.unwrapped
            target = inner.task.target
            if target is not None:
                out.append(float(np.hypot(*(np.asarray(target)[:2] - np.asarray(inner.position)[:2]))))
        return out
    finally:
        env.close()


def test_the_range_option_and_static_far_place_the_target_in_range() -> None:
    half_voxel = math.sqrt(2) * 0.5  # targets are snapped to voxel centres
    far = start_distances("static-far", None, range(6))
    near = start_distances("static", None, range(6))
    moved = start_distances("static", distance_options((30.0, 35.0)), range(6))
    assert len(far) >= 3 and len(near) >= 3 and len(moved) >= 3  # placement mostly succeeds
    assert all(FAR_DISTANCE[0] - half_voxel <= d <= FAR_DISTANCE[1] + half_voxel for d in far)
    assert all(d <= 24 + half_voxel for d in near)
    assert all(30 - half_voxel <= d <= 35 + half_voxel for d in moved)


def test_a_range_outside_what_the_world_allows_names_the_allowed_range() -> None:
    with pytest.raises(ConfigError, match=r"30-60 m is outside what the world allows.*HIGH <= 45.*lidar"):
        EvalConfig(pilots=("straight",), target_distance=(30.0, 60.0))
    with pytest.raises(ConfigError, match=r"1.5 < LOW <= HIGH <= 45"):
        check_target_distance((1.0, 10.0))
    with pytest.raises(ConfigError, match=r"outside what the world allows"):
        check_target_distance((30.0, 25.0))
    with pytest.raises(ConfigError, match=r"write LOW,HIGH in metres, e\.g\. 25,40"):
        parse_distance("40")
    assert parse_distance("25, 40") == (25.0, 40.0)
    with pytest.raises(ConfigError, match=r"moves a static target; cell\(s\) chase-clear"):
        EvalConfig(pilots=("straight",), cells=("static-clear", "chase-clear"), target_distance=(25, 40))
    with pytest.raises(ConfigError, match=r"unknown world 'mars'; known: .*neighborhood"):
        split_world("static-clear@mars")
    from causalnav.reproduce.preset import EvaluateStage

    with pytest.raises(ConfigError, match="unknown world 'mars'"):
        EvaluateStage(ood=("static-dusk", "static-clear@mars"))


def test_cells_name_their_world_and_the_ood_set_expands() -> None:
    assert cells_by_world(["ood"], "forest") == {
        "forest": ("static-clear", "static-dusk", "static-snow", "static-noise", "static-motion-blur",
                   "static-far-clear"),
        "neighborhood": ("static-clear",)}
    assert cells_by_world(["static-fog", "static-clear@forest"], "neighborhood") == {
        "neighborhood": ("static-fog",), "forest": ("static-clear",)}
    assert len(OOD_CELLS) == 6


def test_the_preset_flies_the_ood_cells_with_the_forest_runs(tmp_path: Path) -> None:
    from dataclasses import replace

    from causalnav.reproduce import load_preset
    from causalnav.reproduce.pipeline import Plan
    from causalnav.reproduce.preset import EvaluateStage

    smoke = load_preset("smoke")
    preset = replace(smoke, evaluate=EvaluateStage(**{**smoke.evaluate.__dict__, "ood": ("ood",)}))
    configs = Plan.of(preset, tmp_path).evaluations()
    flown = {(c.protocol, c.world, c.cells[0]) for c in configs}
    for protocol in ("paper", "free"):
        assert {(protocol, "neighborhood", "static-clear"), (protocol, "forest", "static-far-clear"),
                (protocol, "forest", "static-dusk")} <= flown
    for c in configs:
        runs = [p for p in c.pilots if "/runs/" in p]
        assert runs and all("/static-forest/" in r for r in runs)
    assert len(flown) == len(configs) - sum(c.intervention is not None for c in configs)


@pytest.fixture(scope="module")
def ood_evals(collected_static_forest: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two tiny networks (ncp, cnn) trained on real forest data, flown with ``forward`` through
    every OOD cell (``evaluate --cells ood``, 3 s flights), and ``straight`` (20 s flights, which
    reach targets) in the cells where its flight differs (forest, neighborhood, 25-40 m)."""
    from typer.testing import CliRunner

    from causalnav.cli.main import app
    from causalnav.training import TrainConfig, train

    root = tmp_path_factory.mktemp("ood")
    runs = [train(TrainConfig(model=m, data=str(collected_static_forest), seed=0, epochs=1, window=16,
                              stride=8, batch_size=4, limit_train_batches=2, out=str(root / "runs"),
                              progress_bar=False)) for m in ("ncp", "cnn")]
    out = root / "evals"
    args = ["evaluate", "--cells", "ood", "--trials", "2", "--time-limit", "3", "--out", str(out), "--no-progress"]
    result = CliRunner().invoke(app, [*args, *(x for r in runs for x in ("-p", str(r))), "-p", "forward"])
    assert result.exit_code == 0, result.output
    evaluate(EvalConfig(pilots=("straight",), cells=("static-clear", "static-far-clear"), trials=3,
                        time_limit_s=20.0, out=out, progress=False))
    evaluate(EvalConfig(pilots=("straight",), cells=("static-clear",), world="neighborhood", trials=3,
                        time_limit_s=20.0, out=out, progress=False))
    return out


@pytest.mark.slow
def test_the_ood_table_files_every_condition_with_its_drop(ood_evals: Path) -> None:
    from causalnav.evaluation import read_records

    table = build_ood_table(ood_evals)
    assert table.protocols() == ["paper"]
    labels = [c.label(table.reference) for c in table.conditions("paper")]
    assert labels == ["in distribution", "neighborhood", "dusk", "motion-blur", "noise", "snow", "25-40 m"]
    assert table.rows("paper") == ["straight", "forward", "cnn", "ncp"]
    assert table.families("paper") == ["cnn", "ncp"]
    far = Condition("forest", "Clear-v0", FAR_DISTANCE)
    for row in ("ncp", "cnn", "forward", "straight"):
        ref, here = table.entry("paper", table.reference, row), table.entry("paper", far, row)
        assert ref is not None and here is not None
        drop = table.drop("paper", far, row)
        assert drop is not None and drop.value == pytest.approx(ref.rate - here.rate)
        a = Estimate("a", ref.rate, *ref.interval, ref.n)
        b = Estimate("b", here.rate, *here.interval, here.n)
        assert (drop.low, drop.high) == pytest.approx(rate_difference(a, b))
        assert drop.low <= drop.value <= drop.high
    # the entries count what the folders hold: straight's 25-40 m records
    folder = ood_evals / "straight" / "any" / "forest" / "static-far-clear"
    records = read_records(folder)
    straight = table.entry("paper", far, "straight")
    assert straight is not None and straight.n == 3 == len(records)
    assert straight.successes == sum(bool(r["success"]) for r in records.values())
    assert straight.attempts == sum(r["attempts"] for r in records.values())
    # forward never reads the image: its clear flight stands for every weather
    fwd = [table.entry("paper", Condition("forest", w, (8.0, 24.0)), "forward")
           for w in ("Clear-v0", "Dusk-v0", "Snow-v0")]
    assert fwd[0] is not None and all(e == fwd[0] for e in fwd)
    md = table.write(ood_evals / "tables")[0].read_text()
    assert "| Pilot | in distribution | neighborhood | dusk |" in md and "drop" in md
    assert "Starts the task could not place" in md


@pytest.mark.slow
def test_the_verdict_on_the_flown_table_and_the_cli(ood_evals: Path) -> None:
    from typer.testing import CliRunner

    from causalnav.cli.main import app

    finding = ood_finding(build_ood_table(ood_evals))
    assert len(finding.votes) == 6  # six OOD conditions x one other family (the CNN)
    assert finding.verdict in (SUPPORTS, CONTRADICTS, CANNOT_TELL)
    assert any(e.startswith("paper/25-40 m: ") and "CNN drop" in e for e in finding.evidence)
    result = CliRunner().invoke(app, ["table", "ood", str(ood_evals), "--out", str(ood_evals / "t")],
                                env={"COLUMNS": "300"})
    assert result.exit_code == 0, result.output
    assert "25-40 m" in result.output and "NCPs generalise out of distribution" in result.output
    assert (ood_evals / "t" / "ood.csv").is_file()
    rows = (ood_evals / "t" / "ood.csv").read_text().splitlines()
    assert rows[0].startswith("protocol,condition,world,weather,distance_low")


@pytest.mark.slow
def test_the_range_option_is_saved_and_files_under_its_range(tmp_path: Path) -> None:
    config = EvalConfig(pilots=("straight",), cells=("static-clear",), target_distance=(25, 40), trials=2,
                        time_limit_s=2.0, out=tmp_path / "far", progress=False)
    evaluate(config)
    settings = json.loads((tmp_path / "far/straight/any/forest/static-clear/settings.json").read_text())
    assert settings["task_options"] == {"distance": [25.0, 40.0], "near_fallback": 25.0}
    evaluate(config)  # a rerun reuses the folder (the stored range compares equal)
    with pytest.raises(ConfigError, match="other settings"):
        evaluate(EvalConfig(pilots=("straight",), cells=("static-clear",), target_distance=(30, 40), trials=2,
                            time_limit_s=2.0, out=tmp_path / "far", progress=False))
    table = build_ood_table(tmp_path / "far")
    assert [c.label(table.reference) for c in table.conditions("paper")] == ["in distribution", "25-40 m"]
    assert table.entry("paper", Condition("forest", "Clear-v0", (25.0, 40.0)), "straight").n == 2


def entry(k: int, n: int = 30) -> OodEntry:
    return OodEntry(k, n, ("x",), attempts=n)


def test_the_verdict_compares_the_drops_of_the_families() -> None:
    ref, dusk = reference_condition(), Condition("forest", "Dusk-v0", (8.0, 24.0))
    far = Condition("forest", "Clear-v0", FAR_DISTANCE)

    def table(ncp: tuple[int, int, int], lstm: tuple[int, int, int]) -> OodTable:
        t = OodTable(ref)
        for row, (a, b, c) in (("ncp", ncp), ("lstm", lstm)):
            t.entries[("free", ref, row)] = entry(a)
            t.entries[("free", dusk, row)] = entry(b)
            t.entries[("free", far, row)] = entry(c)
        t.entries[("free", ref, "forward")] = entry(5)
        return t

    # NCP keeps 27 of 28 in both conditions; the LSTM falls from 28 to 3
    kept = ood_finding(table((28, 27, 27), (28, 3, 3)))
    assert kept.verdict == SUPPORTS and kept.votes == [SUPPORTS, SUPPORTS]
    assert kept.reason() == "supported in 2 of 2 condition x family pairs"
    assert ood_finding(table((28, 3, 3), (28, 27, 27))).verdict == CONTRADICTS
    close = ood_finding(table((28, 20, 27), (28, 18, 3)))
    assert close.votes == [CANNOT_TELL, SUPPORTS] and close.verdict == CANNOT_TELL
    drop = table((28, 27, 27), (28, 3, 3)).drop("free", dusk, "lstm")
    assert drop is not None and drop.value == pytest.approx(25 / 30) and drop.text() == f"+83 [{round(100 * drop.low):+d}, {round(100 * drop.high):+d}]"
    assert table((28, 27, 27), (28, 3, 3)).drop("free", dusk, "forward") is None  # not flown at dusk
    lone = OodTable(ref)
    lone.entries[("free", ref, "lstm")] = entry(10)
    lone.entries[("free", dusk, "lstm")] = entry(3)
    assert ood_finding(lone).votes == []


@pytest.mark.slow
def test_the_report_has_the_ood_section_and_verdict(ood_evals: Path, tmp_path: Path) -> None:
    import shutil

    from causalnav.report import sections
    from causalnav.report.document import Report
    from causalnav.report.ood import OOD_CLAIM, ood_findings, ood_section

    results = tmp_path / "results"
    shutil.copytree(ood_evals, results / "evals")
    report = Report(results / "report")
    ood_section(report, results)
    text = report.markdown()
    assert "## Out of distribution (the follow-up paper's experiment)" in text
    assert "| Pilot | in distribution | neighborhood | dusk |" in text and "25-40 m" in text
    found = ood_findings(results)
    assert [f.claim for f in found] == [OOD_CLAIM] and f"**{OOD_CLAIM}: {found[0].verdict}**" in text
    assert OOD_CLAIM in [f.claim for f in sections.findings(results, None)]
    empty = tmp_path / "empty"
    (empty / "evals").mkdir(parents=True)
    assert ood_findings(empty) == []  # nothing flown: no claim, no section
