"""`causalnav data relabel DATA --label avoid`: the avoid label computed from the stored states of
a real (simulator) dataset, stored beside the episodes, resumed episode by episode, read by the
training windows and the probe; the errors; the shadow labeller gives the same labels in flight."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from causalnav.cli.main import app
from causalnav.data.labels import target_labels
from causalnav.data.reader import open_dataset
from causalnav.data.record import record_flight
from causalnav.data.relabel import is_relabelled, read_relabelled, relabel, relabel_dir
from causalnav.data.store import DatasetWriter
from causalnav.data.synthetic import write_synthetic_dataset
from causalnav.data.windows import WindowDataset
from causalnav.errors import ConfigError, DataError
from causalnav.expert import ExpertConfig, ShadowedFlight
from causalnav.expert.avoid import CLEAR, KINDS, UNSEEN, AvoidConfig, avoid_label
from causalnav.sim import make_env

ENV = "causalnav/Forest-v1"


@pytest.fixture
def dataset(collected_static_forest: Path, tmp_path: Path) -> Path:
    """A copy of the session's 2 collected episodes (the shared one is read-only)."""
    return Path(shutil.copytree(collected_static_forest, tmp_path / "ds"))


def test_relabel_round_trip_resume_and_training_windows(dataset: Path) -> None:
    result = CliRunner().invoke(app, ["data", "relabel", str(dataset), "--label", "avoid", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "2 episodes written, 0 already done" in result.output
    ds = open_dataset(dataset)
    stored = {}
    for entry in ds.entries:
        labels, kinds = read_relabelled(ds, entry.slot)
        assert labels.shape == (entry.length, 3) and kinds.shape == (entry.length,)
        assert set(np.unique(kinds)) <= set(range(len(KINDS)))
        np.testing.assert_allclose(np.linalg.norm(labels, axis=1), 1.0, atol=1e-5)
        # where the corridor is free (or unseen) it is the target label, exactly
        straight = target_labels(ds.read(entry.slot, "position"), ds.read(entry.slot, "target"),
                                 ds.read(entry.slot, "quaternion"))
        same = np.isin(kinds, [CLEAR, UNSEEN])
        assert same.mean() > 0.5  # the expert's static flights are mostly in the open
        np.testing.assert_allclose(labels[same], straight[same], atol=1e-6)
        stored[entry.slot] = labels
    # the episodes themselves are untouched: the full check still passes
    assert len(open_dataset(dataset, verify="full").entries) == 2
    # the training windows read them
    windows = WindowDataset(dataset, "all", window=8, stride=8, label="avoid")
    slot = windows.episodes[0]
    np.testing.assert_array_equal(windows.labels(slot), stored[slot])
    _, first = windows[0]
    np.testing.assert_array_equal(first.numpy(), stored[slot][:8])

    # resume: nothing to do; then one episode lost and a killed write's leftover
    again = relabel(dataset)
    assert (again.written, again.kept) == (0, 2)
    folder = relabel_dir(dataset, "avoid")
    lost = ds.entries[1]
    shutil.rmtree(folder / lost.name)
    (folder / ".partial" / f"{lost.name}-1-dead").mkdir(parents=True)
    done = []
    resumed = relabel(dataset, progress=lambda i, n: done.append((i, n)))
    assert (resumed.written, resumed.kept) == (1, 1) and done == [(1, 2), (2, 2)]
    assert not (folder / ".partial").exists()
    np.testing.assert_array_equal(read_relabelled(ds, lost.slot)[0], stored[lost.slot])
    assert resumed.counts == again.counts and resumed.records == sum(e.length for e in ds.entries)

    # an episode collected again since (another SHA-256) is not read, and is relabelled anew
    meta_path = folder / lost.name / "zarr.json"
    meta = json.loads(meta_path.read_text())
    meta["attributes"]["source_checksum"] = "sha256:other"
    meta_path.write_text(json.dumps(meta))
    assert not is_relabelled(ds, lost.slot)
    with pytest.raises(DataError, match=r"another recording of it; rerun `causalnav data relabel .* --label avoid`"):
        read_relabelled(ds, lost.slot)
    assert relabel(dataset).written == 1 and is_relabelled(ds, lost.slot)

    # other settings in the same folder are refused, naming them
    with pytest.raises(ConfigError, match=r"other settings \(margin_m\); remove .*relabel/avoid"):
        relabel(dataset, config=AvoidConfig(margin_m=0.5))


def test_train_on_a_dataset_not_relabelled_names_the_command(collected_static_forest: Path, tmp_path: Path) -> None:
    with pytest.raises(DataError, match=rf"no avoid labels yet; .* `causalnav data relabel {collected_static_forest} --label avoid`"):
        WindowDataset(collected_static_forest, "all", window=8, stride=8, label="avoid")
    result = CliRunner().invoke(app, ["train", "--data", str(collected_static_forest), "--label", "avoid",
                                      "--model", "cnn", "--epochs", "1", "--window", "8",
                                      "--out", str(tmp_path / "run"), "--no-progress"])
    assert result.exit_code != 0
    assert "causalnav data relabel" in str(result.exception) + result.output


def test_a_dataset_whose_depth_cannot_be_re_rendered_says_what_is_missing(tmp_path: Path) -> None:
    write_synthetic_dataset(tmp_path / "synthetic", episodes=1, length=20)
    with pytest.raises(DataError, match=r"without a procedural world .* cannot be re-rendered from the stored states"):
        relabel(tmp_path / "synthetic")
    # an episode without its seeds
    ds = open_dataset(tmp_path / "synthetic")
    group = tmp_path / "synthetic" / "episodes" / ds.entries[0].name / "zarr.json"
    meta = json.loads(group.read_text())
    del meta["attributes"]["world_seed"]
    group.write_text(json.dumps(meta))
    result = CliRunner().invoke(app, ["data", "relabel", str(tmp_path / "synthetic")])
    assert result.exit_code != 0
    assert "lacks the attributes ['world_seed'] that re-render its depth" in str(result.exception) + result.output
    with pytest.raises(ConfigError, match="not computed by `data relabel`; use one of avoid"):
        relabel(tmp_path / "synthetic", label="expert")
    assert not (tmp_path / "synthetic" / "relabel").exists()


class AvoidLog:
    """An observer keeping the shadow labeller's avoid label of every step."""

    def __init__(self, pilot: ShadowedFlight) -> None:
        self.pilot, self.labels, self.kinds, self.again = pilot, [], [], []

    def on_step(self, env, obs, info, action) -> None:
        step = self.pilot.last
        assert step is not None and step.avoid is not None
        self.labels.append(step.avoid)
        self.kinds.append(step.avoid_kind)
        face = env.task.face
        cam_pos, cam_rot = env.camera_pose()
        self.again.append(avoid_label(env.render_frame().depth, env.camera.intrinsics(), cam_pos, cam_rot,
                                      info["position"], float(info["yaw"]), face, AvoidConfig()).label)


def test_the_shadow_labeller_gives_the_avoid_label_of_the_learners_own_states(tmp_path: Path) -> None:
    """The learner's states (here: it drifts right of the target) get the avoid label in flight,
    from the observed depth; relabelling the recorded episode gives the same labels."""
    from causalnav.tasks.engine import fly_episode

    class Drift:
        name = "drift"

        def reset(self, env, obs, info) -> None:
            pass

        def act(self, obs, info) -> np.ndarray:
            yaw = float(info["yaw"])
            return np.array([1.5 * np.cos(yaw) + 0.8 * np.sin(yaw), 1.5 * np.sin(yaw) - 0.8 * np.cos(yaw), 0.0, yaw])

    env = make_env(ENV, task="static", image_size=32, max_steps=60)
    try:
        pilot = ShadowedFlight(ExpertConfig(yaw="velocity"), Drift(), beta=0.0, seed=5, avoid=AvoidConfig())
        flight = fly_episode(env, pilot, 5, observers=[AvoidLog(pilot)], max_steps=60)
        log = flight.observers[0]
        assert flight.outcome.steps > 20
        np.testing.assert_array_equal(np.stack(log.labels), np.stack(log.again))  # the frame's own depth
        assert set(log.kinds) <= set(range(len(KINDS)))
        # the same flight recorded (the learner's crash kept): relabelling it gives the same labels
        pilot = ShadowedFlight(ExpertConfig(yaw="velocity"), Drift(), beta=0.0, seed=5, avoid=AvoidConfig())
        recorded = record_flight(env, ENV, 5, pilot, image_size=32, keep="any", max_steps=60)
    finally:
        env.close()
    assert recorded.episode is not None and recorded.episode.length == len(log.labels)
    writer = DatasetWriter(tmp_path / "round", {"task": "static"}, requested_episodes=1, val_fraction=0.0)
    writer.write(0, recorded.episode, seed=5, attempt=0)
    relabel(tmp_path / "round")
    ds = open_dataset(tmp_path / "round")
    labels, kinds = read_relabelled(ds, 0)
    np.testing.assert_allclose(labels, np.stack(log.labels), atol=1e-6)
    np.testing.assert_array_equal(kinds, np.array(log.kinds))
