"""`causalnav/AirSim-v0` against the stand-in (real cosysairsim client, real RPC, a MuJoCo world
behind it): Gymnasium's checker, the env contract, and frames that agree with the MuJoCo env's
for the same world and start.

"Agree" means: world positions equal after the documented conversion (NED <-> z-up, then the
stand-in's integer origin offset) to 1e-9 m, orientations and velocities to 1e-9, RGB images bit
for bit, depth to float32 rounding, the same lidar hits, the same target mask, the same target.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from causalnav.errors import ConfigError
from causalnav.sim.airsim.env import AirSimEnv
from causalnav.sim.airsim.standin import StandIn, StandInConfig, standin_settings
from causalnav.sim.airsim.weather import weather_frames
from causalnav.sim.env import CausalNavEnv
from causalnav.tasks import rollout
from causalnav.weather import WeatherWrapper

SIZE = 32
#: 2 s of varied commands: speeding up, turning both ways (across +-pi), climbing and sinking
ACTIONS = [(2.0 * np.cos(k / 6), 1.5 * np.sin(k / 5), 0.4 * np.cos(k / 4), 3.1 * np.sin(k / 7)) for k in range(40)]


@pytest.fixture(scope="module")
def air(aligned: Any) -> Iterator[gym.Env]:
    env = gym.make("causalnav/AirSim-v0", image_size=SIZE, task="static", **aligned.kwargs)
    yield env
    env.close()


@pytest.fixture(scope="module")
def mj(aligned: Any) -> Iterator[CausalNavEnv]:
    env = CausalNavEnv("forest", image_size=SIZE, world_kwargs=aligned.world_kwargs, task="static")
    env.reset(seed=0, options={"world_seed": aligned.world_seed})
    yield env
    env.close()


def free_start(mj: CausalNavEnv, origin: np.ndarray, seed: int) -> np.ndarray:
    """A free MuJoCo start within 20 m of the stand-in's origin (ground truth)."""
    rng = np.random.default_rng(seed)
    for _ in range(500):
        p = mj.world.sample_free_position(rng, z_range=(1.5, 3.0), clearance=1.5)
        if np.linalg.norm(p[:2] - origin[:2]) < 20.0:
            return np.asarray(p, dtype=np.float64)
    raise AssertionError("no start near the origin")


def assert_agree(o_mj: dict, i_mj: dict, o_air: dict, i_air: dict, origin: np.ndarray) -> None:
    np.testing.assert_allclose(i_air["position"] + origin, i_mj["position"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(i_air["quaternion"], i_mj["quaternion"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(i_air["velocity"], i_mj["velocity"], rtol=0, atol=1e-9)
    assert i_air["collision"] == i_mj["collision"] and i_air["step"] == i_mj["step"]
    np.testing.assert_array_equal(o_air["image"], o_mj["image"])
    np.testing.assert_allclose(o_air["depth"], o_mj["depth"], rtol=1e-6)
    np.testing.assert_allclose(o_air["state"][3:], o_mj["state"][3:], rtol=0, atol=1e-5)
    assert ("target" in i_air) == ("target" in i_mj)
    if "target" in i_mj:
        np.testing.assert_array_equal(i_air["target"] + origin, i_mj["target"])


def test_gymnasium_env_checker_passes(aligned: Any) -> None:
    env = AirSimEnv(image_size=SIZE, config=aligned.kwargs)
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_frames_agree_with_the_mujoco_env(air: gym.Env, mj: CausalNavEnv, aligned: Any) -> None:
    origin = aligned.origin
    start, yaw = free_start(mj, origin, 1), 0.7
    o_mj, i_mj = mj.reset(seed=5, options={"world_seed": aligned.world_seed, "start": start, "yaw": yaw})
    o_air, i_air = air.reset(seed=5, options={"start": start - origin, "yaw": yaw})
    assert i_mj["task_failure"] is None and "target" in i_mj  # the same target, placed from the lidar
    assert_agree(o_mj, i_mj, o_air, i_air, origin)
    u = air.unwrapped
    # the same lidar hits (the stand-in's lidar also hits the target cube; the env drops those)
    hits_air = u.lidar_scan() + origin
    hits_mj = mj.lidar_scan()
    assert hits_air.shape == hits_mj.shape and hits_mj.shape[0] > 1000
    np.testing.assert_allclose(hits_air[np.lexsort(hits_air.T)], hits_mj[np.lexsort(hits_mj.T)], atol=1e-9)
    np.testing.assert_allclose(u.lidar_origin() + origin, mj.lidar_origin(), atol=1e-12)
    # the same target mask, from the simulator's segmentation colours
    seg_air, seg_mj = u.render_frame(segmentation=True).seg, mj.render_frame(segmentation=True).seg
    np.testing.assert_array_equal(seg_air == u.target_geom_id, seg_mj == mj.target_geom_id)
    # the same camera model
    np.testing.assert_allclose(u.camera.intrinsics(), mj.camera.intrinsics())
    pos_a, rot_a = u.camera_pose()
    pos_m, rot_m = mj.camera_pose()
    np.testing.assert_allclose(pos_a + origin, pos_m, atol=1e-9)
    np.testing.assert_allclose(rot_a, rot_m, atol=1e-9)
    assert u.camera_settings()["fovy_deg"] == mj.camera_settings()["fovy_deg"]
    path = 0.0
    for a in ACTIONS:
        act = np.array(a, np.float32)
        before = i_mj["position"]
        o_mj, r_mj, t_mj, _, i_mj = mj.step(act)
        o_air, r_air, t_air, _, i_air = air.step(act)
        assert_agree(o_mj, i_mj, o_air, i_air, origin)
        assert (r_mj, t_mj) == (r_air, t_air) and i_air["distance"] == pytest.approx(i_mj["distance"], abs=1e-9)
        path += float(np.linalg.norm(i_mj["position"] - before))
    assert path > 1.5  # it flew


def test_seeded_starts_are_free_deterministic_and_differ(air: gym.Env, aligned: Any, standin: StandIn) -> None:
    o1, i1 = air.reset(seed=21)
    o2, i2 = air.reset(seed=21)
    np.testing.assert_array_equal(i1["position"], i2["position"])
    np.testing.assert_array_equal(o1["image"], o2["image"])
    np.testing.assert_array_equal(i1["target"], i2["target"])
    starts = [air.reset(seed=s)[1]["position"] for s in (22, 23, 24)]
    assert len({tuple(np.round(p, 6)) for p in [i1["position"], *starts]}) == 4
    u = air.unwrapped
    lo, hi = u.config.start_height
    for p in starts:
        assert lo <= p[2] <= hi and np.linalg.norm(p[:2] - u.home[:2]) <= u.config.start_radius
    # free in the ground truth, which only the stand-in knows
    occupied = standin.run(lambda w: w.env.world.occupied(np.array(starts) + aligned.origin, margin=1.0))
    assert not occupied.any()


def test_contract_what_does_not_exist_is_none(air: gym.Env, mj: CausalNavEnv) -> None:
    u = air.unwrapped
    assert u.world is None and u.world_seed is None and not u.has_ground_truth
    _, info = air.reset(seed=3)
    _, info_mj = mj.reset(seed=3)
    assert set(info) == set(info_mj) | {"weather"}
    assert info["world_seed"] is None and info["weather"]["mode"] == "simulator"
    assert air.observation_space == mj.observation_space and air.action_space == mj.action_space
    with pytest.raises(ConfigError, match="no procedural world"):
        air.reset(seed=3, options={"world_seed": 4})
    out = rollout(air, ConstantPilot(), seed=3, max_steps=4)
    assert out.reason == "timeout" and out.steps == 4 and out.min_clearance is None  # missing, not zero
    assert out.task["task"] == "static"
    info = u.world_info()
    assert info["kind"] == "airsim" and not info["procedural"] and not info["ground_truth"]
    assert u.sim_state()["qpos"].shape == (7,) and u.sim_state()["mocap_pos"].shape == (u.n_markers, 3)


class ConstantPilot:
    """Flies straight ahead, slowly: a trained policy's place in the rollout loop."""

    name = "constant"

    def reset(self, env: Any, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.yaw = float(info["yaw"])

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        return np.array([0.5 * np.cos(self.yaw), 0.5 * np.sin(self.yaw), 0.0, self.yaw])


def test_flying_into_the_ground_is_a_collision_on_both(air: gym.Env, mj: CausalNavEnv, aligned: Any) -> None:
    start = free_start(mj, aligned.origin, 2)
    mj.reset(seed=9, options={"world_seed": aligned.world_seed, "start": start, "yaw": 0.0})
    air.reset(seed=9, options={"start": start - aligned.origin, "yaw": 0.0})
    down = np.array([0.0, 0.0, -2.0, 0.0], np.float32)
    for k in range(60):
        _, _, t_mj, _, i_mj = mj.step(down)
        _, _, t_air, _, i_air = air.step(down)
        assert i_air["collision"] == i_mj["collision"] and t_air == t_mj, k
        if i_mj["collision"]:
            break
    assert i_air["collision"] and t_air


def test_markers_are_scene_objects_the_env_filters_from_the_lidar(air: gym.Env) -> None:
    u = air.unwrapped
    air.reset(seed=4)
    ahead = u.position + 3.0 * np.array([np.cos(u.yaw), np.sin(u.yaw), 0.0])
    u.set_marker(0, ahead)
    u.set_marker(2, ahead + np.array([0.0, 0.0, 5.0]))
    u.hide_marker(1)
    marks = u.marker_positions()
    np.testing.assert_array_equal(marks[0], ahead)
    assert np.isnan(marks[1]).all() and np.isfinite(marks[2]).all()
    raw = u.sim.lidar(u.settings.lidar.name)
    assert any(lab == u.markers.names[0] for lab in raw.groundtruth)  # the simulator's lidar sees the cube
    hits = u.lidar_scan()
    assert np.linalg.norm(hits - ahead, axis=1).min() > 0.45  # the env does not
    seg = u.render_frame(segmentation=True).seg
    assert (seg == u.target_geom_id).sum() > 4  # the cube fills the middle of the view
    state = u.sim_state()
    np.testing.assert_array_equal(state["mocap_pos"][1], [0.0, 0.0, -1000.0])
    image = u.render_frame().rgb.copy()
    air.step(np.array([1.0, 0.0, 0.0, 0.0], np.float32))
    u.restore_sim_state(state)
    np.testing.assert_array_equal(u.render_frame().rgb, image)
    with pytest.raises(ConfigError, match="marker index 9 is out of range"):
        u.set_marker(9, ahead)


def test_simulator_weather_and_postprocess_weather_on_the_same_frame(aligned: Any) -> None:
    fog = gym.make("causalnav/AirSim-v0", image_size=SIZE, weather="fog", **aligned.kwargs)
    try:
        obs, info = fog.reset(seed=6)
        assert info["weather"] == {"name": "Fog-v0", "intensity": 1.0, "mode": "simulator",
                                   "episode_seed": 6, "step": 0}
        frames = weather_frames(fog, "fog")
        assert not np.array_equal(frames["simulator"], frames["clear"])
        assert not np.array_equal(frames["postprocess"], frames["clear"])
        np.testing.assert_array_equal(fog.unwrapped.render_frame().rgb, obs["image"])  # its own fog is back
        assert fog.unwrapped.world_info()["sim_weather"] == {"Fog": 0.3}
    finally:
        fog.close()
    post = gym.make("causalnav/AirSim-v0", image_size=SIZE, weather="fog", weather_mode="postprocess",
                    **aligned.kwargs)
    try:
        layers, e = [], post
        while hasattr(e, "env"):
            layers.append(e)
            e = e.env
        assert any(isinstance(w, WeatherWrapper) for w in layers)
        obs, info = post.reset(seed=6)
        assert info["weather"]["name"] == "Fog-v0" and "mode" not in info["weather"]
        assert not np.array_equal(obs["image"], post.unwrapped.render_frame().rgb)  # ours, on clear frames
        assert post.unwrapped.world_info()["sim_weather"] == {}
    finally:
        post.close()
    with pytest.raises(ConfigError, match="no Cosys-AirSim counterpart"):
        gym.make("causalnav/AirSim-v0", image_size=SIZE, weather="dusk", **aligned.kwargs)


def test_a_larger_capture_is_reduced_to_the_requested_size() -> None:
    fast = {"texture_size": 64}
    with StandIn(StandInConfig(world_kwargs=fast, world_seed=5, settings=standin_settings(2 * SIZE))) as sim:
        origin = sim.run(lambda w: w.origin.copy())
        env = gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address, ground_z=0.0)
        big = CausalNavEnv("forest", image_size=2 * SIZE, world_kwargs=fast)
        try:
            start = free_start_in(big, origin)
            big.reset(seed=1, options={"world_seed": 5, "start": start, "yaw": 1.0})
            obs, _ = env.reset(seed=1, options={"start": start - origin, "yaw": 1.0})
            frame = big.render_frame()
            want = np.rint(frame.rgb.reshape(SIZE, 2, SIZE, 2, 3).mean(axis=(1, 3))).astype(np.uint8)
            np.testing.assert_array_equal(obs["image"], want)
            np.testing.assert_allclose(obs["depth"], frame.depth[1::2, 1::2], rtol=1e-6)
            assert obs["image"].shape == (SIZE, SIZE, 3) and env.unwrapped.camera.size == SIZE
        finally:
            env.close()
            big.close()


def free_start_in(env: CausalNavEnv, origin: np.ndarray) -> np.ndarray:
    env.reset(seed=0, options={"world_seed": 5})
    return free_start(env, origin, 3)


def test_markers_keep_the_size_they_were_spawned_at(aligned: Any) -> None:
    """AirSim-v0 does not rescale its marker objects: the size it spawned them at (its config's)
    is accepted, another one is refused, and a static task without a size option flies there."""
    env = gym.make("causalnav/AirSim-v0", image_size=SIZE, task="static", target_size=1.0, **aligned.kwargs)
    try:
        env.reset(seed=0)  # the static task leaves the target as spawned (1 m)
        u = env.unwrapped
        u.set_marker_size(0, 1.0)
        with pytest.raises(ConfigError, match=r"spawned it at 1.0 m; a 0.5 m cube is not supported"):
            u.set_marker_size(0, 0.5)
    finally:
        env.close()
