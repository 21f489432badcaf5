"""Collection on the real simulator and expert (tiny: 32 px images, 2 episodes).

One uninterrupted in-process run is the reference; a ``--workers 2`` CLI run in a subprocess is
killed (with its workers) after its first episode lands and then rerun: the result must equal the
reference bit for bit, so resuming and the number of workers change nothing.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from causalnav.data.collect import CollectConfig, collect
from causalnav.data.reader import open_dataset
from causalnav.data.windows import WindowDataset
from causalnav.models.inputs import frames_to_input

ARGS = ["--task", "static", "--world", "forest", "--episodes", "2", "--seed", "3",
        "--image-size", "32", "--weather", "clear"]


def _drop_code_version(doc: object) -> object:
    if isinstance(doc, dict):
        return {k: _drop_code_version(v) for k, v in doc.items() if k != "code_version"}
    return doc


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative path -> bytes); in JSON files the ``code_version``
    entries are dropped (other engineers commit while the test runs, which moves HEAD)."""
    files: dict[str, bytes] = {}
    for p in sorted(root.rglob("*")):
        if p.is_file():
            raw = p.read_bytes()
            if p.suffix == ".json":
                raw = json.dumps(_drop_code_version(json.loads(raw)), sort_keys=True).encode()
            files[p.relative_to(root).as_posix()] = raw
    return files


@pytest.fixture(scope="module")
def reference(collected_static_forest: Path) -> Path:
    """The uninterrupted in-process collection of ``ARGS`` (1 worker): the session's
    :func:`collected_static_forest`, shared with the analysis tests."""
    return collected_static_forest


def test_expert_episodes_are_stored_with_self_describing_attrs(reference: Path) -> None:
    ds = open_dataset(reference, verify="full")
    assert [e.slot for e in ds.entries] == [0, 1]
    attrs = ds.attrs(0)
    assert attrs["env_id"] == "causalnav/Forest-v1" and attrs["task"] == "static"
    assert attrs["image_size"] == 32 and attrs["weather"] == "Clear-v0"
    assert attrs["episode_seed"] == ds.entry(0).seed
    assert {"world", "pilot_config", "pilot_stats", "camera", "code_version"} <= set(attrs)
    assert ds.config["expert"]["speed"] == attrs["pilot_config"]["speed"]


def test_labels_are_unit_vectors_consistent_with_stored_poses(reference: Path) -> None:
    windows = WindowDataset(reference, "train", window=32, stride=16, transform=frames_to_input)
    raw = open_dataset(reference)
    assert len(windows) > 0
    for index in range(len(windows)):
        slot, start = windows.window_index(index)
        images, labels = windows[index]
        assert images.shape == (32, 3, 32, 32)
        lab = labels.numpy().astype(np.float64)
        np.testing.assert_allclose(np.linalg.norm(lab, axis=1), 1.0, atol=1e-5)
        pos = raw.read(slot, "position", start, start + 33)
        disp = np.diff(pos, axis=0)
        moving = np.linalg.norm(disp, axis=1) > 1e-6
        unit = disp[moving] / np.linalg.norm(disp[moving], axis=1, keepdims=True)
        world = heading_axes_to_world(lab, raw.read(slot, "quaternion", start, start + 32))
        np.testing.assert_allclose(world[moving], unit, atol=1e-4)


def heading_axes_to_world(labels: np.ndarray, quaternions: np.ndarray) -> np.ndarray:
    """Heading-frame vectors -> world, from MuJoCo's own rotation matrices (independent of
    causalnav's geometry): x = the body x axis flattened, y = up x forward, z = up."""
    import mujoco

    out = np.empty_like(labels)
    for i, (lab, q) in enumerate(zip(labels, quaternions, strict=True)):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        forward = mat.reshape(3, 3)[:, 0] * [1.0, 1.0, 0.0]
        forward /= np.linalg.norm(forward)
        left = np.cross([0.0, 0.0, 1.0], forward)
        out[i] = lab[0] * forward + lab[1] * left + lab[2] * np.array([0.0, 0.0, 1.0])
    return out


@pytest.mark.slow
def test_killed_two_worker_collection_resumes_to_the_reference(reference: Path,
                                                               tmp_path: Path) -> None:
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "causalnav.cli.main", "collect", *ARGS, "--workers", "2",
           "--no-progress", "--out", str(out)]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            groups = list((out / "episodes").glob("0*")) if (out / "episodes").is_dir() else []
            if groups:
                break
            time.sleep(0.05)
        assert proc.poll() is None, f"collection ended before it could be killed: {proc.stderr}"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert len(open_dataset(out).entries) < 2  # it really was interrupted
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr
    got, want = _tree(out), _tree(reference)
    differing = sorted(k for k in set(got) | set(want) if got.get(k) != want.get(k))
    assert not differing, f"resumed dataset differs from the reference in {differing[:10]}"


def test_recorded_images_are_rendered_from_their_recorded_state(reference: Path) -> None:
    """Each stored image is what the camera renders from the stored simulator state (clear
    weather): the record's image belongs to its pose, and a frame can be re-rendered later."""
    import gymnasium as gym

    ds = open_dataset(reference)
    for entry in ds.entries:
        attrs = ds.attrs(entry.slot)
        env = gym.make(attrs["env_id"], image_size=attrs["image_size"])
        try:
            env.reset(seed=attrs["episode_seed"], options={"world_seed": attrs["world_seed"]})
            u = env.unwrapped
            images = ds.read(entry.slot, "image")
            state = {k: ds.read(entry.slot, k) for k in ("qpos", "qvel", "mocap_pos")}
            rows = np.linspace(0, entry.length - 1, 12).astype(int)
            for i in rows:
                u.restore_sim_state({k: v[i] for k, v in state.items()})
                np.testing.assert_array_equal(u.render_frame().rgb, images[i], err_msg=f"record {i}")
            # and a neighbouring record's state gives another image (the check can fail)
            u.restore_sim_state({k: v[rows[-1]] for k, v in state.items()})
            assert not np.array_equal(u.render_frame().rgb, images[rows[0]])
        finally:
            env.close()


def test_scripts_exit_cleanly_with_nothing_on_stderr(tmp_path: Path) -> None:
    """An env left open at interpreter exit, and one closed, leave stderr empty."""
    script = tmp_path / "fly.py"
    script.write_text(
        "import gymnasium as gym, causalnav\n"
        "a = gym.make('causalnav/Forest-v0', image_size=32, task='static')\n"
        "a.reset(seed=0); a.step(a.action_space.sample()); a.close()\n"
        "b = gym.make('causalnav/Forest-v0', image_size=32)\n"
        "b.reset(seed=1)  # left open on purpose\n"
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stderr == ""


@pytest.mark.slow
def test_collection_on_local_ray_equals_local_workers(reference: Path, tmp_path: Path) -> None:
    out = collect(CollectConfig(task="static", world="forest", episodes=2, seed=3, image_size=32,
                                weather="clear", out=tmp_path / "ray", workers=2, progress=False,
                                ray_address="local"))
    got, want = _tree(out), _tree(reference)
    assert sorted(got) == sorted(want)
    assert [k for k in got if got[k] != want[k]] == []
