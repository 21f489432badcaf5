"""Presets: the shipped ones load, a copy loads, bad keys and values are named."""

from __future__ import annotations

from pathlib import Path

import pytest

from causalnav.errors import ConfigError
from causalnav.reproduce import PRESET_NAMES, load_preset
from causalnav.reproduce.pipeline import Plan, check_out


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_shipped_presets_load_and_round_trip(name: str, tmp_path: Path) -> None:
    preset = load_preset(name)
    # every shipped preset flies the free protocol; recover and the table4s have no paper-protocol data
    free_only = name in ("recover", "table4", "table4-static")
    assert preset.name == name and preset.protocols == (("free",) if free_only else ("paper", "free"))
    copy = tmp_path / "mine.toml"
    copy.write_text(preset.to_toml())
    assert load_preset(copy) == preset


def test_paper_preset_has_the_papers_sizes() -> None:
    p = load_preset("paper")
    assert p.data.image_size == 256 and len(p.train.seeds) == 5 and p.evaluate.trials == 50
    assert {"cnn", "lstm", "odernn", "ctgru", "ncp"} <= set(p.train.models)


def test_bad_presets_name_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown preset 'huge'.*smoke, quick, table4, table4-static, table4-bc, paper"):
        load_preset("huge")
    text = load_preset("smoke").to_toml()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[train]", "[train]\nlearning_rate = 0.1"))
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['learning_rate'\] in \[train\]; allowed:.*epochs"):
        load_preset(bad)
    bad.write_text("flavour = 'mint'\n" + text)
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['flavour'\]; allowed at the top"):
        load_preset(bad)
    bad.write_text(text.replace('models = ["ncp", "cnn"]', 'models = ["ncp", "gpt"]'))
    with pytest.raises(ConfigError, match="unknown model 'gpt'"):
        load_preset(bad)
    bad.write_text(text.replace("image_size = 32", "image_size = 16"))
    with pytest.raises(ConfigError, match="at least 30 px"):
        load_preset(bad)


def test_out_of_another_preset_is_refused(tmp_path: Path) -> None:
    smoke = load_preset("smoke")
    check_out(tmp_path / "r", smoke)
    check_out(tmp_path / "r", smoke)  # the same preset continues
    with pytest.raises(ConfigError, match=r"another preset.*--preset .*preset.toml"):
        check_out(tmp_path / "r", load_preset("quick"))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not empty"):
        check_out(tmp_path / "other", smoke)


def test_a_preset_whose_description_was_reworded_continues_its_folder(tmp_path: Path) -> None:
    """The description is prose (sizes and times, edited as they are measured): a folder started
    under the old wording continues, and its preset.toml then holds today's; any other change is
    another preset."""
    from dataclasses import replace

    smoke = load_preset("smoke")
    check_out(tmp_path / "r", replace(smoke, description="about 3 h (estimated)"))
    check_out(tmp_path / "r", smoke)
    assert (tmp_path / "r" / "preset.toml").read_text() == smoke.to_toml()
    with pytest.raises(ConfigError, match="another preset"):
        check_out(tmp_path / "r", replace(smoke, seed=smoke.seed + 1))


def test_plan_pairs_runs_with_the_cells_of_their_task(tmp_path: Path) -> None:
    plan = Plan.of(load_preset("smoke"), tmp_path)
    assert len(plan.datasets) == 2 and len(plan.runs) == 4  # 2 yaw rules x 2 models x 1 seed
    configs = plan.evaluations()
    protocols = {c.protocol for c in configs}
    assert protocols == {"paper", "free"}
    for c in configs:
        runs = [p for p in c.pilots if "/" in p]
        yaw = "target" if c.protocol == "paper" else "velocity"
        assert runs and all(f"yaw-{yaw}" in p for p in runs)
        assert {"expert", "straight", "forward"} <= set(c.pilots)
    assert any(c.intervention == "move-target" for c in configs)


def test_a_folder_written_before_the_new_keys_continues(tmp_path: Path) -> None:
    """A preset.toml without the keys added since (noise, label, [dagger]) is the same preset."""
    smoke = load_preset("smoke")
    (tmp_path / "r").mkdir()
    old = "\n".join(line for line in smoke.to_toml().splitlines()
                    if not line.startswith(("noise", "start_yaw_offset", "target_size", "label", "settings", "rounds", "episodes = 10",
                                            "task_seeds", "task_episodes",
                                            "beta", "hold", "[dagger]")) and "epochs = 2" not in line)
    (tmp_path / "r" / "preset.toml").write_text(old + "\n")
    assert "[dagger]" not in old and "label" not in old and "settings" not in old and "task_seeds" not in old
    check_out(tmp_path / "r", smoke)


def test_the_dagger_stage_flies_every_free_protocol_run_on_the_cells_of_its_task(tmp_path: Path) -> None:
    from dataclasses import replace

    from causalnav.reproduce.pipeline import dagger_configs
    from causalnav.reproduce.preset import DaggerStage

    smoke = load_preset("smoke")
    assert dagger_configs(Plan.of(smoke, tmp_path)) == []  # rounds = 0: no DAgger
    preset = replace(smoke, dagger=DaggerStage(rounds=2, episodes=3))
    configs = dagger_configs(Plan.of(preset, tmp_path))
    assert len(configs) == len(preset.train.models) * len(preset.train.seeds)
    for c in configs:
        assert c.protocol == "free" and "yaw-velocity" in c.run and c.rounds == 2 and c.episodes == 3
        assert c.eval_trials == preset.evaluate.trials and c.eval_seed == preset.seed
        assert all(cell.startswith("static") for cell in c.eval_cells)
    with pytest.raises(ConfigError, match=r"\[dagger\] beta = 2"):
        DaggerStage(beta=2)


def test_the_table4_bc_preset_flies_every_cell_of_table4_for_every_family_under_both_protocols(tmp_path: Path) -> None:
    import warnings

    from causalnav.evaluation.cells import PAPER_CELLS

    preset = load_preset("table4-bc")
    assert preset.train.label == "displacement" and preset.data.noise == 0  # plain behaviour cloning
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        configs = Plan.of(preset, tmp_path).evaluations()
    flown = {(c.protocol, cell) for c in configs for cell in c.cells}
    assert flown == {(p, cell) for p in ("paper", "free") for cell in PAPER_CELLS}
    families = ("cnn", "lstm", "odernn", "ctgru", "ncp")
    for config in configs:
        runs = [p for p in config.pilots if "/runs/" in p]
        assert sorted(Path(r).parent.name for r in runs) == sorted(families) and config.trials >= 15
        assert {"expert", "straight", "forward"} <= set(config.pilots)
        task = config.cells[0].split("-")[0]  # occlusion cells are flown by the static runs
        assert all(f"/{'static' if task == 'occlusion' else task}-forest/" in r for r in runs)


def test_model_settings_reach_every_run_and_are_checked(tmp_path: Path) -> None:
    text = load_preset("smoke").to_toml().replace("settings = {}", 'settings = {readout = "keypoints"}')
    mine = tmp_path / "mine.toml"
    mine.write_text(text)
    preset = load_preset(mine)
    assert preset.train.settings == {"readout": "keypoints"}
    mine.write_text(preset.to_toml())
    assert load_preset(mine) == preset
    mine.write_text(text.replace('readout = "keypoints"', 'readout = "pixels"'))
    with pytest.raises(ConfigError, match=r"\[train\] settings .*model 'ncp'.*readout"):
        load_preset(mine)
    mine.write_text(text.replace('settings = {readout = "keypoints"}', "settings = 3"))
    with pytest.raises(ConfigError, match=r"must be a table of model settings"):
        load_preset(mine)


@pytest.mark.slow
def test_the_train_stage_builds_every_run_with_the_presets_model_settings_and_augmentations(tmp_path: Path) -> None:
    import json

    from causalnav.data.synthetic import write_synthetic_dataset
    from causalnav.reproduce.pipeline import LiveView, stage_train

    text = (load_preset("smoke").to_toml().replace("settings = {}", 'settings = {readout = "keypoints"}')
            .replace("augment = []", 'augment = ["photometric"]'))
    (tmp_path / "p.toml").write_text(text.replace('yaw = ["target", "velocity"]', 'yaw = ["velocity"]')
                                     .replace('models = ["ncp", "cnn"]', 'models = ["cnn"]'))
    plan = Plan.of(load_preset(tmp_path / "p.toml"), tmp_path / "out")
    (dataset,) = plan.datasets
    write_synthetic_dataset(dataset.path, episodes=4, length=40, image_size=32)
    stage_train(plan, LiveView(False), devices=1, strategy=None)
    (run,) = plan.runs
    (config,) = run.root.glob("*/cnn/seed0/config.json")  # the synthetic frames' world names the folder
    stored = json.loads(config.read_text())
    assert stored["model"]["readout"] == "keypoints" and stored["train"]["augment"] == ["photometric"]


def test_the_recover_preset_is_the_recipe_that_flies() -> None:
    p = load_preset("recover")
    assert (p.data.episodes, p.data.image_size, p.data.target_size, p.data.noise) == (300, 64, 1.0, 0.5)
    assert p.train.label == "target" and p.train.settings == {"readout": "keypoints"}
    assert set(p.evaluate.cells) == {"static-clear", "static-detour-clear"} and p.evaluate.trials == 50


def test_the_table4_preset_is_the_recipe_on_every_task_under_free(tmp_path: Path) -> None:
    """The recipe on static, chase and hiking, five families (static at two seeds), the ten
    cells under free at n >= 30 beside the baselines, occlusion flown by the static runs."""
    import warnings

    from causalnav.evaluation.cells import PAPER_CELLS
    from causalnav.evaluation.ood import OOD_SETS

    p = load_preset("table4")
    assert p.protocols == ("free",) and set(p.data.tasks) == {"static", "chase", "hiking"}
    assert (p.data.noise, p.data.start_yaw_offset, p.data.target_size, p.data.image_size) == (0.5, 15.0, 1.0, 64)
    assert p.train.label == "target" and p.train.settings == {"readout": "keypoints"}
    assert p.train.seeds_for("static") == (0, 1) and p.train.seeds_for("chase") == p.train.seeds_for("hiking") == (0,)
    assert p.data.episodes_for("static") == 300 and p.data.episodes_for("hiking") < p.data.episodes_for("chase")
    plan = Plan.of(p, tmp_path)
    families = {"cnn", "lstm", "odernn", "ctgru", "ncp"}
    assert len(plan.runs) == 5 * 2 + 5 + 5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        configs = plan.evaluations()
    assert {c.protocol for c in configs} == {"free"}
    forest = [c for c in configs if c.world == "forest"]
    assert {cell for c in forest for cell in c.cells} == set(PAPER_CELLS) | set(OOD_SETS["ood"]) - {
        cell for cell in OOD_SETS["ood"] if "@" in cell}
    assert {(c.world, cell) for c in configs if c.world != "forest" for cell in c.cells} == {
        ("neighborhood", "static-clear")}  # the new scenery: the forest's static runs flown there
    for config in configs:
        if config.world != "forest" or not set(config.cells) <= set(PAPER_CELLS):
            runs = [r for r in config.pilots if "/runs/" in r]  # one run per family: ood_seeds = [0]
            assert len(runs) == 5 and all("/static-forest/" in r and r.endswith("/seed0") for r in runs)
            assert config.trials >= 30
            continue
        runs = [r for r in config.pilots if "/runs/" in r]
        task = config.cells[0].split("-")[0]
        trained_on = "static" if task == "occlusion" else task
        assert all(f"/{trained_on}-forest/" in r for r in runs) and config.trials >= 30
        assert {Path(r).parent.name for r in runs} == families
        assert len(runs) == (10 if trained_on == "static" else 5)
        assert {"expert", "straight", "forward"} <= set(config.pilots)
        assert config.task_options(task) == {"target_size": 1.0}  # the 1 m cube on every task


def test_per_task_seeds_and_episodes_are_checked_and_round_trip(tmp_path: Path) -> None:
    text = load_preset("smoke").to_toml()
    mine = tmp_path / "mine.toml"
    assert "task_seeds = {}" in text and "task_episodes = {}" in text
    mine.write_text(text.replace("task_seeds = {}", "task_seeds = { static = [3, 4] }")
                    .replace("task_episodes = {}", "task_episodes = { static = 5 }"))
    preset = load_preset(mine)
    assert preset.train.seeds_for("static") == (3, 4) and preset.train.seeds_for("chase") == preset.train.seeds
    assert preset.data.episodes_for("static") == 5 and preset.data.episodes_for("chase") == preset.data.episodes
    assert {r.seed for r in Plan.of(preset, tmp_path / "o").runs} == {3, 4}
    mine.write_text(preset.to_toml())
    assert load_preset(mine) == preset
    for bad, match in (("task_seeds = { static = [] }", r"task_seeds.static = \[\] must be a non-empty list"),
                       ("task_seeds = { swim = [0] }", r"task_seeds: unknown task 'swim'; known:.*static"),
                       ("task_seeds = { chase = [0] }", r"task_seeds names 'chase', which \[data\] tasks does not collect"),
                       ("task_seeds = 3", r"task_seeds = 3 must be a table of task")):
        mine.write_text(text.replace("task_seeds = {}", bad))
        with pytest.raises(ConfigError, match=match):
            load_preset(mine)
    mine.write_text(text.replace("task_episodes = {}", "task_episodes = { static = 0 }"))
    with pytest.raises(ConfigError, match=r"\[data\] task_episodes.static = 0 must be an integer >= 1"):
        load_preset(mine)
    mine.write_text(text.replace("task_episodes = {}", "task_episodes = { hiking = 4 }"))
    with pytest.raises(ConfigError, match=r"task_episodes names 'hiking', which \[data\] tasks does not collect"):
        load_preset(mine)


def test_the_help_lists_every_shipped_preset_with_its_own_description() -> None:
    from typer.testing import CliRunner

    from causalnav.cli.main import app
    from causalnav.reproduce.preset import PRESET_NAMES, preset_descriptions

    descriptions = preset_descriptions()
    assert set(descriptions) == set(PRESET_NAMES) and all(descriptions.values())
    assert descriptions["table4"] == load_preset("table4").description
    result = CliRunner().invoke(app, ["reproduce", "--help"], env={"COLUMNS": "400"})
    assert result.exit_code == 0
    assert all(f"{name}:" in " ".join(result.output.split()) for name in PRESET_NAMES)


def test_table4_static_is_table4_without_chase_hiking_and_the_second_seed(tmp_path: Path) -> None:
    """Its static seed-0 runs and their flights are exactly table4's: the same datasets, run
    settings and evaluation configs (seeds, n, baselines) for those runs."""
    import warnings

    full, half = Plan.of(load_preset("table4"), tmp_path), Plan.of(load_preset("table4-static"), tmp_path)
    assert [d for d in full.datasets if d.task == "static"] == half.datasets
    assert [r for r in full.runs if r.dataset.task == "static" and r.seed == 0] == half.runs
    assert load_preset("table4").data == load_preset("table4-static").data.__class__(
        **{**load_preset("table4-static").data.__dict__, "tasks": ("static", "chase", "hiking"),
           "task_episodes": {"chase": 100, "hiking": 60}})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ours = half.evaluations()
        theirs = {(c.cells, c.world): c for c in full.evaluations()}
    assert ours and all(c.cells[0].split("-")[0] in ("static", "occlusion") for c in ours)
    for config in ours:
        other = theirs[(config.cells, config.world)]
        seed0 = tuple(p for p in other.pilots if not p.endswith("/seed1"))
        assert (config.pilots, config.trials, config.seed) == (seed0, other.trials, other.seed)
