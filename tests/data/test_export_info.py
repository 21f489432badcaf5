"""`data export` (projection, video files) and `data info` (summary numbers)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from causalnav.cli.main import app
from causalnav.data.export import ExportConfig, export_episode, project_points
from causalnav.data.info import dataset_summary
from causalnav.data.reader import open_dataset
from causalnav.data.synthetic import write_synthetic_dataset
from causalnav.errors import ConfigError
from causalnav.sim.drone import camera_settings

DEFAULT_CAMERA = camera_settings()  # the env's forward camera: 0.17 m ahead, 90 degrees


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_dataset(tmp_path_factory.mktemp("x") / "ds", episodes=3, length=70,
                                   image_size=16, val_fraction=0.34)


def test_projection_follows_the_forward_camera() -> None:
    yaw = 0.7
    quat = np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
    pos = np.array([1.0, 2.0, 3.0])
    fwd, left = np.array([np.cos(yaw), np.sin(yaw), 0]), np.array([-np.sin(yaw), np.cos(yaw), 0])
    cam = pos + 0.17 * fwd
    pts = np.stack([cam + 10 * fwd, cam + 10 * fwd + 2 * left, cam + 10 * fwd + np.array([0, 0, 2.0]),
                    cam - 5 * fwd])
    uv = project_points(pts, pos, quat, DEFAULT_CAMERA, size=64)
    np.testing.assert_allclose(uv[0], [32, 32], atol=1e-9)
    assert uv[1, 0] < 32 and abs(uv[1, 1] - 32) < 1e-9  # left of centre
    assert uv[2, 1] < 32 and abs(uv[2, 0] - 32) < 1e-9  # above centre
    # 90 degree field of view: a point 10 m ahead and 10 m left sits on the image edge
    edge = project_points((cam + 10 * fwd + 10 * left)[None], pos, quat, DEFAULT_CAMERA, 64)
    np.testing.assert_allclose(edge[0], [0, 32], atol=1e-9)
    assert np.isnan(uv[3]).all()  # behind the camera


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_export_writes_one_annotated_frame_per_record(dataset: Path, tmp_path: Path,
                                                      suffix: str) -> None:
    import imageio.v2 as iio

    out = export_episode(ExportConfig(path=dataset, episode=1, out=tmp_path / f"ep{suffix}",
                                      scale=4, horizon=20))
    frames = list(iio.get_reader(out).iter_data())
    assert len(frames) == 70
    assert frames[0].shape[:2] == (64, 64)
    raw = open_dataset(dataset).read(1, "image", 0, 1)[0]
    plain = np.kron(raw, np.ones((4, 4, 1), dtype=np.uint8))
    assert np.abs(frames[0][..., :3].astype(int) - plain).mean() > 1.0  # something was drawn


def test_export_rejects_bad_output(dataset: Path, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"ending in \.mp4 or \.gif"):
        ExportConfig(path=dataset, episode=0, out=tmp_path / "ep.avi")


def test_info_counts_sizes_and_label_statistics(dataset: Path) -> None:
    s = dataset_summary(dataset)
    assert s["episodes"] == 3 and s["records"] == 210
    assert s["splits"]["train"]["episodes"] + s["splits"]["val"]["episodes"] == 3
    assert s["length"] == {"min": 70, "mean": 70.0, "max": 70}
    assert 0 < s["bytes_per_record"] * 210 <= s["bytes_on_disk"]
    assert s["label_mean"][0] > 0.5  # the synthetic drone flies forward
    assert all(0 <= v <= 1 for v in s["label_abs_mean"])
    assert s["kept_fraction"] == 1.0


def test_cli_info_and_errors(dataset: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["data", "info", str(dataset), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["episodes"] == 3
    res = runner.invoke(app, ["data", "info", str(dataset)])
    assert res.exit_code == 0 and "labels (heading frame)" in res.output
    res = runner.invoke(app, ["data", "export", str(dataset), "--episode", "1",
                              "--out", str(tmp_path / "e.gif"), "--scale", "2"])
    assert res.exit_code == 0 and (tmp_path / "e.gif").is_file()


def test_projection_matches_the_simulator_camera() -> None:
    import gymnasium as gym
    import mujoco

    import causalnav.sim.registry  # noqa: F401  (registers the env ids)

    env = gym.make("causalnav/Forest-v0", image_size=32)
    try:
        _, info = env.reset(seed=4)
        for _ in range(5):
            _, _, _, _, info = env.step(np.array([1.0, 0.5, 0.2, 0.7], np.float32))
        u = env.unwrapped
        mujoco.mj_forward(u.model, u.data)  # camera pose of the state reported in info
        cam = u.camera.camera_id
        camera = {"fovy_deg": float(u.model.cam_fovy[cam]),
                  "pos": [float(v) for v in u.model.cam_pos[cam]],
                  "quat": [float(v) for v in u.model.cam_quat[cam]]}
        pts = np.asarray(info["position"]) + np.random.default_rng(0).normal(size=(40, 3)) * 6
        want = u.camera.project(u.data, pts)
        got = project_points(pts, np.asarray(info["position"]), np.asarray(info["quaternion"]),
                             camera, 32)
    finally:
        env.close()
    assert np.isnan(want).any() and (~np.isnan(want)).any()
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got[~np.isnan(want)], want[~np.isnan(want)], atol=1e-6)
