"""DAgger: rounds of learner flights under the expert's shadow, retraining, evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from causalnav.dagger import DaggerConfig, dagger, dagger_rows, dagger_seed, make_plan
from causalnav.dagger.loop import FlightJob, fly_round, fly_round_slot, train_round
from causalnav.data.reader import open_dataset
from causalnav.data.record import expert_steps, record_expert_flight
from causalnav.data.synthetic import write_synthetic_dataset
from causalnav.errors import ConfigError, DataError
from causalnav.expert import ExpertConfig
from causalnav.sim import make_env
from causalnav.training import TrainConfig, train

ENV = "causalnav/Forest-v1"
# the learner was trained on synthetic frames with the target yaw rule: flown in the forest
# under the free protocol it warns so, which is beside the point here
pytestmark = [pytest.mark.filterwarnings("ignore::causalnav.pilots.policy.TaskMismatchWarning"),
              pytest.mark.filterwarnings("ignore::causalnav.pilots.policy.ProtocolMismatchWarning")]


@pytest.fixture(scope="module")
def learner(tmp_path_factory) -> Path:
    """A barely trained 32 px CNN (on synthetic frames: what it flies like does not matter)."""
    root = tmp_path_factory.mktemp("learner")
    write_synthetic_dataset(root / "data", episodes=4, length=40, image_size=32)
    return train(TrainConfig(model="cnn", data=str(root / "data"), epochs=1, window=16, stride=8,
                             out=str(root / "runs"), progress_bar=False, limit_train_batches=2,
                             val_fraction=0.25, test_fraction=0.25, label="expert"))


def _config(run: Path, out: Path, **changes) -> DaggerConfig:
    settings = dict(run=str(run), out=out, rounds=1, episodes=2, world="forest", epochs=1,
                    eval_trials=1, time_limit_s=4.0, progress=False)
    settings.update(changes)
    return DaggerConfig(**settings)


def _checksums(root: Path) -> dict[int, str]:
    return {e.slot: e.checksum for e in open_dataset(root).entries}


@pytest.mark.slow
def test_a_round_with_the_expert_always_in_control_records_what_collect_records(learner, tmp_path):
    expert = ExpertConfig(yaw="velocity")
    env = make_env(ENV, task="static", image_size=32, max_steps=expert_steps(expert))
    try:
        for slot in range(6):
            seed = dagger_seed(0, 1, slot, 0)
            collected = record_expert_flight(env, ENV, seed, expert=expert, image_size=32)
            if collected.episode is not None and collected.steps < 200:
                break
        else:
            pytest.fail("no short successful expert flight in 6 slots")
    finally:
        env.close()
    job = FlightJob(root=str(tmp_path), round=1, slot=slot, seed=0, run=str(learner), protocol="free",
                    env_id=ENV, task="static", image_size=32, expert=expert.to_dict(), beta=1.0,
                    hold_s=1.0, max_steps=200, max_attempts=1, split="train")
    (tmp_path / "episodes").mkdir()
    result = fly_round_slot(job)
    assert result.entry is not None and result.counts["learner"] == 0
    import zarr

    group = zarr.open_group(str(tmp_path / "episodes" / result.entry.name), mode="r")
    for name in ("image", "position", "command", "label", "labelled", "flown_by"):
        np.testing.assert_array_equal(np.asarray(group[name][...]), collected.episode[name], err_msg=name)


@pytest.mark.slow
def test_one_worker_two_workers_and_ray_fly_the_same_records(learner, tmp_path):
    sums = []
    for name, changes in (("one", {}), ("two", {"workers": 2}), ("ray", {"ray_address": "local"})):
        plan = make_plan(_config(learner, tmp_path / name, episodes=3, **changes))
        fly_round(plan, 1, str(learner))
        sums.append(_checksums(plan.round_dir(1) / "data"))
    assert sums[0] == sums[1] == sums[2] and len(sums[0]) == 3


def _weights(run: Path) -> dict[str, torch.Tensor]:
    return torch.load(run / "best.ckpt", map_location="cpu", weights_only=False)["state_dict"]


@pytest.mark.slow
def test_an_interrupted_dagger_run_resumes_to_the_same_datasets_and_weights(learner, tmp_path, monkeypatch):
    whole = dagger(_config(learner, tmp_path / "whole"))

    import causalnav.dagger.loop as loop

    calls = []

    def interrupted(*args, **kwargs):
        calls.append(1)
        raise KeyboardInterrupt

    monkeypatch.setattr(loop, "train_round", interrupted)
    with pytest.raises(KeyboardInterrupt):
        dagger(_config(learner, tmp_path / "resumed"))
    assert calls and (tmp_path / "resumed" / "round-1" / "data" / "manifest.json").is_file()
    monkeypatch.setattr(loop, "train_round", train_round)
    resumed = dagger(_config(learner, tmp_path / "resumed"))

    assert _checksums(whole / "round-1" / "data") == _checksums(resumed / "round-1" / "data")
    run = "round-1/runs/static-synthetic/cnn/seed0"
    a, b = _weights(whole / run), _weights(resumed / run)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    rows = dagger_rows(resumed)
    assert {r.name for r in rows} == {"start (round 0)", "DAgger round 1", "expert", "straight", "forward"}
    assert all(r.n == 1 for r in rows)
    assert (resumed / "dagger.png").is_file() and "DAgger round 1" in (resumed / "dagger.md").read_text()
    summary = json.loads((resumed / "round-1" / "summary.json").read_text())
    assert summary["episodes"] == 2 and summary["labelled"] <= summary["records"]
    # the retrained run learned from the expert data and the round, with the expert's labels
    config = json.loads((resumed / run / "config.json").read_text())["train"]
    assert config["label"] == "expert" and len(config["extra_data"]) == 1

    # the report reads it back: a section per DAgger folder, and the images finding judged on it
    import shutil

    from causalnav.report.build import build_report
    from causalnav.report.findings import USE_CLAIM
    from causalnav.report.sections import closed_loop_table, findings

    results = tmp_path / "results"
    shutil.copytree(resumed, results / "dagger" / "static-forest" / "cnn")
    use = next(f for f in findings(results, closed_loop_table(results)) if f.claim == USE_CLAIM)
    assert any(e.startswith("learning to recover, static-clear: static-forest/cnn DAgger round 1")
               for e in use.evidence)
    import causalnav.dagger

    reads = []
    real_rows = causalnav.dagger.dagger_rows
    monkeypatch.setattr(causalnav.dagger, "dagger_rows", lambda out: reads.append(out) or real_rows(out))
    text = (build_report(results).parent / "report.md").read_text()
    assert "## Learning to recover (DAgger)" in text and "### static-forest/cnn" in text
    assert len(reads) == 1  # the DAgger folder is read once per report


def test_bad_dagger_settings_say_what_to_do(learner, tmp_path):
    with pytest.raises(DataError, match=r"--run .*missing does not exist: give a run folder"):
        make_plan(_config(tmp_path / "missing", tmp_path))
    with pytest.raises(ConfigError, match="--rounds=0"):
        _config(learner, tmp_path, rounds=0)
    with pytest.raises(ConfigError, match="--episodes=-1"):
        _config(learner, tmp_path, episodes=-1)
    with pytest.raises(ConfigError, match=r"takes 32 px images.*--image-size 64"):
        make_plan(_config(learner, tmp_path, image_size=64))
    with pytest.raises(ConfigError, match=r"trained on the 'static' task.*'chase'"):
        make_plan(_config(learner, tmp_path, task="chase"))


def test_an_output_folder_of_another_dagger_run_is_refused(learner, tmp_path):
    from causalnav.dagger.loop import _open_settings

    _open_settings(make_plan(_config(learner, tmp_path / "out")))
    _open_settings(make_plan(_config(learner, tmp_path / "out", rounds=3)))  # more rounds: the same run
    with pytest.raises(ConfigError, match=r"holds another DAgger run .*beta.*choose a new --out"):
        _open_settings(make_plan(_config(learner, tmp_path / "out", beta=0.9)))


def test_the_rounds_retrain_on_the_runs_label_or_the_one_asked(learner, tmp_path):
    # the learner learned expert labels: the rounds keep them, and the folder stores no label (as
    # folders written before the option existed)
    plan = make_plan(_config(learner, tmp_path / "a"))
    assert plan.label == "expert" and "label" not in plan.identity()
    target = make_plan(_config(learner, tmp_path / "b", label="target"))
    assert target.label == "target" and target.identity()["label"] == "target"
    with pytest.raises(ConfigError, match=r"--label 'displacement'.*expert, target"):
        _config(learner, tmp_path, label="displacement")
    # another label into the same folder is another run
    from causalnav.dagger.loop import _open_settings

    _open_settings(plan)
    with pytest.raises(ConfigError, match=r"holds another DAgger run .*label"):
        _open_settings(make_plan(_config(learner, tmp_path / "a", label="target")))


@pytest.mark.slow
def test_a_run_that_learned_target_labels_is_retrained_on_them(learner, tmp_path):
    first = make_plan(_config(learner, tmp_path / "first", label="target", episodes=1))
    data = fly_round(first, 1, str(learner))
    run = train_round(first, 1, str(learner), [data])
    config = json.loads((run / "config.json").read_text())["train"]
    assert config["label"] == "target" and config["extra_data"] == [str(data)]
    # a DAgger run started from that run continues with its label without being told
    assert make_plan(_config(run, tmp_path / "second")).label == "target"
