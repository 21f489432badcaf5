"""Closed-loop evaluation on the real simulator: pilots, seeds, records, resume, tables."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from causalnav.errors import ConfigError, DataError
from causalnav.evaluation import EvalConfig, evaluate, make_pilot, read_records, trial_seeds
from causalnav.evaluation.cells import PAPER_CELLS, PAPER_SUCCESS
from causalnav.evaluation.config import EVAL_SEED_OFFSET, EVAL_WORLD_OFFSET
from causalnav.evaluation.table import build_closed_loop_table
from causalnav.pilots import PROTOCOL_FREE, ProtocolMismatchWarning, TaskMismatchWarning


def cell(out: Path, pilot: str, protocol: str = "paper", name: str = "static-clear") -> Path:
    """Where a pilot's records of a cell are (the expert and straight fly protocol-free)."""
    return out / pilot / ("any" if pilot in PROTOCOL_FREE else protocol) / "forest" / name


def test_trial_seeds_are_disjoint_from_collection_seeds() -> None:
    from causalnav.data.manifest import episode_seed
    from causalnav.sim.env import derive_world_seed

    for trial in range(50):
        ep, world = trial_seeds(0, trial, 0)
        assert ep >= EVAL_SEED_OFFSET > episode_seed(0, trial, 0)
        assert world >= EVAL_WORLD_OFFSET > derive_world_seed(episode_seed(0, trial, 0))
    assert trial_seeds(0, 3, 0) == trial_seeds(0, 3, 0) != trial_seeds(1, 3, 0)


@pytest.fixture(scope="module")
def baselines(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The expert and the blind baselines on 7 static starts, under both protocols (2 workers)."""
    out = tmp_path_factory.mktemp("evals")
    evaluate(EvalConfig(pilots=("expert", "straight", "forward"), trials=7, out=out, workers=2,
                        progress=False))
    evaluate(EvalConfig(pilots=("forward",), protocol="free", trials=7, out=out, workers=2,
                        progress=False))
    return out


@pytest.mark.slow
def test_records_do_not_depend_on_workers(baselines: Path, tmp_path: Path) -> None:
    one = evaluate(EvalConfig(pilots=("straight", "forward"), trials=3, out=tmp_path, workers=1,
                              progress=False))
    for pilot in ("straight", "forward"):
        with_two = read_records(cell(baselines, pilot))
        assert read_records(cell(one, pilot)) == {k: with_two[k] for k in range(3)}
    # the same worlds and starts for every pilot
    seeds = {p: [(r["episode_seed"], r["world_seed"]) for _, r in sorted(read_records(cell(baselines, p)).items())]
             for p in ("expert", "straight", "forward")}
    assert seeds["expert"] == seeds["straight"] == seeds["forward"]


@pytest.mark.slow
def test_records_on_local_ray_equal_local_workers(baselines: Path, tmp_path: Path) -> None:
    ray = evaluate(EvalConfig(pilots=("straight",), trials=2, out=tmp_path, ray_address="local",
                              workers=2, progress=False))
    local = read_records(cell(baselines, "straight"))
    assert read_records(cell(ray, "straight")) == {k: local[k] for k in range(2)}


@pytest.mark.slow
def test_expert_succeeds_and_forward_fails_under_free(baselines: Path) -> None:
    expert = read_records(cell(baselines, "expert"))
    forward = read_records(cell(baselines, "forward", "free"))
    assert sum(r["success"] for r in expert.values()) >= 6  # >= 85% of a small static run
    assert sum(not r["success"] for r in forward.values()) >= 4  # fails most starts
    for r in expert.values():
        assert r["min_clearance"] > 0 and r["path_length"] > 0


@pytest.mark.slow
def test_resume_reuse_and_refusal(tmp_path: Path) -> None:
    config = EvalConfig(pilots=("straight",), trials=3, out=tmp_path / "a", progress=False)
    folder = cell(evaluate(config), "straight")
    full = (folder / "episodes.csv").read_bytes()
    # interrupted after the first trial (and a torn last line)
    lines = (folder / "episodes.jsonl").read_text().splitlines()
    (folder / "episodes.jsonl").write_text(lines[0] + "\n" + lines[1][:20])
    (folder / "episodes.csv").unlink()
    evaluate(config)
    assert (folder / "episodes.csv").read_bytes() == full
    stamp = (folder / "episodes.jsonl").stat().st_mtime_ns
    evaluate(config)  # finished: reused, nothing flown
    assert (folder / "episodes.jsonl").stat().st_mtime_ns == stamp
    with pytest.raises(ConfigError, match=r"other settings.*trials"):
        evaluate(EvalConfig(pilots=("straight",), trials=5, out=tmp_path / "a", progress=False))
    with pytest.raises(ConfigError, match=r"other settings.*seed"):
        evaluate(EvalConfig(pilots=("straight",), trials=3, seed=1, out=tmp_path / "a", progress=False))


@pytest.mark.slow
def test_table_reads_back_what_evaluate_wrote(baselines: Path, tmp_path: Path) -> None:
    table = build_closed_loop_table(baselines)
    for pilot, protocol in (("expert", "paper"), ("straight", "paper"), ("forward", "paper"),
                            ("forward", "free")):
        records = read_records(cell(baselines, pilot, protocol))
        entry = table.entries[(protocol, "forest", "static-clear", pilot)]
        assert entry.n == 7 and entry.successes == sum(r["success"] for r in records.values())
    md, paper, csv_path, png = table.write(tmp_path / "tables")
    assert paper.read_text().count("| Pilot | static-clear |") == 2  # one table per protocol
    text = md.read_text()
    assert "Protocol `free`" in text and "Protocol `paper`" in text and "Straight at target" in text
    assert len(csv_path.read_text().splitlines()) == 1 + 4 and png.stat().st_size > 10_000
    with pytest.raises(DataError, match="no evaluated cell"):
        build_closed_loop_table(tmp_path / "tables")


def test_policy_flies_one_frame_per_step_like_its_sequence_output(tiny_run: Path, tmp_path: Path) -> None:
    """The step-by-step flight output equals the sequence output on the same frames."""
    import gymnasium as gym

    from causalnav.tasks import rollout

    with pytest.warns(TaskMismatchWarning):  # trained on "synthetic" static data, flown in the forest
        pilot = make_pilot(str(tiny_run), "paper")
        frames, directions = [], []

        class Spy:
            def on_step(self, env: object, obs: dict, info: dict, action: np.ndarray) -> None:
                frames.append(obs["image"].copy())

        step = pilot.policy.step

        def spy_step(image: torch.Tensor, state: object) -> object:
            out = step(image, state)
            directions.append(out[0][0].clone())
            return out

        pilot.policy.step = spy_step  # type: ignore[method-assign]
        env = gym.make("causalnav/Forest-v0", image_size=32, task="static", max_episode_steps=60)
        try:
            outcome = rollout(env, pilot, seed=EVAL_SEED_OFFSET + 5, observers=[Spy()])
        finally:
            env.close()
    assert outcome.steps == len(frames) == len(directions) > 10
    images = torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2).float().div(255.0)[None]
    with torch.no_grad():
        sequence, _ = pilot.policy(images)
    torch.testing.assert_close(torch.stack(directions), sequence[0], atol=1e-5, rtol=1e-4)


def test_a_run_evaluates_with_video_and_flights(tiny_run: Path, tmp_path: Path) -> None:
    from causalnav.data.reader import open_dataset

    with pytest.warns(TaskMismatchWarning):
        evaluate(EvalConfig(pilots=(str(tiny_run),), trials=2, video=1, time_limit_s=3.0,
                            out=tmp_path, progress=False))
    folder = next(tmp_path.glob("ncp-seed0-static-synthetic/paper/forest/static-clear"))
    records = read_records(folder)
    assert len(records) == 2 and all(r["model"] == "ncp" for r in records.values())
    assert (folder / "videos" / "trial000.mp4").stat().st_size > 1000
    assert not (folder / "videos" / "trial001.mp4").exists()
    flights = open_dataset(folder / "flights")
    assert [e.slot for e in flights.entries] == [0]
    assert flights.entry(0).length == records[0]["steps"]
    settings = json.loads((folder / "settings.json").read_text())
    assert settings["checkpoint"].startswith("sha256:") and settings["model"] == "ncp"


def test_bad_input(tiny_run: Path, tmp_path: Path) -> None:
    with pytest.raises(DataError, match="neither one of expert, straight, forward"):
        evaluate(EvalConfig(pilots=(str(tmp_path / "nowhere"),), out=tmp_path, progress=False))
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="holds no run"):
        evaluate(EvalConfig(pilots=(str(tmp_path / "empty"),), out=tmp_path, progress=False))
    with pytest.raises(ConfigError, match="unknown protocol 'oracle'"):
        EvalConfig(pilots=("expert",), protocol="oracle")
    with pytest.raises(ConfigError, match="unknown cell 'static-moon'"):
        EvalConfig(pilots=("expert",), cells=("static-moon",))
    with pytest.raises(ConfigError, match="unknown task 'flying'"):
        EvalConfig(pilots=("expert",), cells=("flying-fog",))
    with pytest.raises(ConfigError, match="at least 1 trial"):
        EvalConfig(pilots=("expert",), trials=0)
    with pytest.raises(ConfigError, match="32x32 images, not 64x64"):
        evaluate(EvalConfig(pilots=(str(tiny_run),), image_size=64, out=tmp_path, progress=False))
    with pytest.warns(ProtocolMismatchWarning, match="--yaw target"):
        make_pilot(str(tiny_run), "free")


def test_cli_evaluate_and_table(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from causalnav.cli.main import app

    runner = CliRunner()
    result = runner.invoke(app, ["evaluate", "--pilot", "straight", "--trials", "2", "--out",
                                 str(tmp_path), "--no-progress"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["table", "closed-loop", str(tmp_path)])
    assert result.exit_code == 0 and (tmp_path / "closed_loop.md").is_file()
    # the paper's layout reads back the same records: ten cell columns, its families as rows
    records = read_records(cell(tmp_path, "straight"))
    expected = build_closed_loop_table(tmp_path).entries[("paper", "forest", "static-clear", "straight")]
    assert expected.n == 2 and expected.successes == sum(r["success"] for r in records.values())
    result = runner.invoke(app, ["table", "closed-loop", str(tmp_path), "--layout", "paper"], env={"COLUMNS": "400"})
    assert result.exit_code == 0, result.output
    assert "static-clear" in result.output and "hiking-clear" in result.output and "ODE-RNN" in result.output
    lines = (tmp_path / "closed_loop_paper.md").read_text().splitlines()
    header = next(line for line in lines if line.startswith("| Pilot"))
    assert header.strip("| ").split(" | ") == ["Pilot", *PAPER_CELLS] and len(PAPER_CELLS) == 10
    straight = next(line for line in lines if line.startswith("| Straight")).strip("| ").split(" | ")
    assert straight[1] == expected.text() and straight[2:] == ["-"] * 9
    ncp = next(line for line in lines if line.startswith("| NCP")).strip("| ").split(" | ")
    assert ncp[1:] == [f"- ({PAPER_SUCCESS['ncp'][c]}%)" for c in PAPER_CELLS]
    assert runner.invoke(app, ["table", "closed-loop", str(tmp_path), "--layout", "wide"]).exit_code != 0
    bad = runner.invoke(app, ["evaluate", "--pilot", "pilotless", "--out", str(tmp_path)])
    assert bad.exit_code != 0
    shutil.rmtree(tmp_path)


@pytest.mark.slow
def test_pilots_that_do_not_look_fly_once_for_every_weather_and_protocol(tmp_path: Path) -> None:
    """The weather only post-processes the frames, so the blind baselines' flights in fog are
    their clear flights; the expert and straight ignore the protocol. Each is flown once and
    shown in every cell it stands for."""
    for protocol in ("paper", "free"):
        evaluate(EvalConfig(pilots=("expert", "forward"), cells=("static-clear", "static-fog"),
                            protocol=protocol, trials=1, out=tmp_path, progress=False))
    folders = sorted(p.parent.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("settings.json"))
    assert folders == ["expert/any/forest/static-clear", "forward/free/forest/static-clear",
                       "forward/paper/forest/static-clear"]
    table = build_closed_loop_table(tmp_path)
    for protocol in ("paper", "free"):
        clear = table.entries[(protocol, "forest", "static-clear", "expert")]
        fog = table.entries[(protocol, "forest", "static-fog", "expert")]
        assert fog.records == clear.records and fog.shared == "weather" and fog.text().endswith("†")
    assert table.entries[("free", "forest", "static-fog", "forward")].shared == "weather"


@pytest.mark.slow
def test_several_configs_at_once_give_the_records_of_one_at_a_time(baselines: Path, tmp_path: Path) -> None:
    """``evaluate_all``: both protocols' trials as one set on 2 workers, the protocol-free
    baseline's folder flown once for both and standing for both; the records are those of the
    configs evaluated one after the other (the ``baselines`` fixture)."""
    from causalnav.evaluation import evaluate_all

    configs = [EvalConfig(pilots=("straight", "forward"), protocol=p, trials=3, out=tmp_path, workers=2,
                          progress=False) for p in ("paper", "free")]
    flown: list[dict] = []
    evaluate_all(configs, on_record=flown.append)
    assert len(flown) == 9  # straight once (protocol-free), forward under each protocol
    for pilot, protocol in (("straight", "paper"), ("forward", "paper"), ("forward", "free")):
        before = read_records(cell(baselines, pilot, protocol))
        assert read_records(cell(tmp_path, pilot, protocol)) == {k: before[k] for k in range(3)}
    settings = json.loads((cell(tmp_path, "straight") / "settings.json").read_text())
    assert settings["protocols_for"] == ["free", "paper"]
