"""`CausalNavEnv` in the real forest: determinism, seeding, collisions, markers, state round trip, checker."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from causalnav.errors import ConfigError
from causalnav.sim.env import CausalNavEnv
from causalnav.worlds.obstacles import CYLINDER, category_id

SMALL = {"world_kwargs": {"texture_size": 64}, "image_size": 32}


@pytest.fixture(scope="module")
def env() -> CausalNavEnv:
    e = CausalNavEnv(world="forest", **SMALL)  # type: ignore[arg-type]
    yield e
    e.close()


def rollout(env: CausalNavEnv, seed: int, n: int = 5) -> list[dict[str, np.ndarray]]:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for k in range(n):
        obs, _, term, _, _ = env.step(np.array([1.0, 0.5 * k / n, 0.1, 0.3], np.float32))
        assert not term
        out.append(obs)
    return out


def test_same_seed_gives_identical_frames_and_states(env: CausalNavEnv) -> None:
    a = rollout(env, seed=11)
    other = CausalNavEnv(world="forest", **SMALL)  # type: ignore[arg-type]
    b = rollout(other, seed=11)
    other.close()
    for x, y in zip(a, b, strict=True):
        for key in ("image", "depth", "state"):
            assert np.array_equal(x[key], y[key]), key
    assert not np.array_equal(a[0]["state"], a[-1]["state"])  # it moved


def test_different_seeds_give_different_worlds_and_frames(env: CausalNavEnv) -> None:
    obs1, info1 = env.reset(seed=11)
    world1 = env.world
    obs2, info2 = env.reset(seed=12)
    world2 = env.world
    assert info1["world_seed"] != info2["world_seed"]
    assert not np.array_equal(world1.obstacles.pos[:10], env.world.obstacles.pos[:10])
    assert not np.array_equal(obs1["image"], obs2["image"])
    # a fixed world seed keeps the world (from the cache) but moves the start
    _, info3 = env.reset(seed=13, options={"world_seed": info2["world_seed"]})
    assert info3["world_seed"] == info2["world_seed"]
    assert env.world is world2  # not rebuilt
    assert not np.allclose(info3["position"], info2["position"])


def test_observation_and_info_follow_the_contract(env: CausalNavEnv) -> None:
    obs, info = env.reset(seed=5)
    assert env.observation_space.contains(obs)
    assert obs["image"].shape == (32, 32, 3) and obs["depth"].dtype == np.float32
    state = obs["state"]
    assert np.allclose(state[:3], info["position"]) and np.allclose(state[3:7], info["quaternion"])
    assert {"position", "quaternion", "velocity", "yaw", "collision", "step", "time", "world_seed"} <= set(info)
    assert "target" not in info
    assert 1.5 <= info["position"][2] <= 3.0
    assert not env.world.occupied(info["position"][None], margin=1.5)[0]
    for _ in range(20):
        obs, reward, term, trunc, info = env.step(np.array([0.0, 0.0, 0.0, info["yaw"]], np.float32))
    assert info["step"] == 20 and info["time"] == pytest.approx(1.0)
    assert reward == 0.0 and not term and not trunc


def test_flying_into_a_tree_ends_in_a_collision(env: CausalNavEnv) -> None:
    env.reset(seed=21)
    world = env.world
    obs = world.obstacles
    trunks = np.nonzero((obs.category == category_id("trunk")) & (obs.type == CYLINDER))[0]
    rng = np.random.default_rng(0)
    for i in rng.permutation(trunks):
        radius, centre = obs.size[i, 0], obs.pos[i]
        heading = rng.uniform(-np.pi, np.pi)
        direction = np.array([np.cos(heading), np.sin(heading), 0.0])
        start = np.array([centre[0], centre[1], 2.0]) - direction * (radius + 4.0)
        path = start + np.linspace(0.0, 3.2, 30)[:, None] * direction
        if 1.5 < obs.pos[i, 2] + obs.size[i, 1] and not world.occupied(path, margin=0.5).any():
            break
    else:
        pytest.fail("no trunk with a clear 4 m approach in this world")
    env.reset(seed=21, options={"start": start, "yaw": heading})
    for _ in range(200):
        _, _, term, _, info = env.step(np.array([*(2.0 * direction[:2]), 0.0, heading], np.float32))
        if term:
            break
    assert term and info["collision"]
    gap = np.linalg.norm(info["position"][:2] - centre[:2]) - radius
    assert 0.0 < gap < 0.35  # the 0.3 m wide drone touched the bark


def test_markers_target_info_and_sim_state_round_trip(env: CausalNavEnv) -> None:
    _, info = env.reset(seed=7)
    ahead = info["position"] + 4.0 * np.array([np.cos(info["yaw"]), np.sin(info["yaw"]), 0.0])
    env.set_marker(0, ahead)
    frame = env.render_frame(segmentation=True)
    assert (frame.seg == env.target_geom_id).any()
    _, _, _, _, info = env.step(np.array([0.0, 0.0, 0.0, info["yaw"]], np.float32))
    assert np.allclose(info["target"], ahead)
    state = env.sim_state()
    before = env.render_frame()
    for _ in range(5):
        env.step(np.array([1.0, 0.0, 0.0, 0.0], np.float32))
    env.hide_marker(0)
    _, _, _, _, info = env.step(np.array([0.0, 0.0, 0.0, 0.0], np.float32))
    assert "target" not in info and np.isnan(env.marker_positions()[0]).all()
    env.restore_sim_state(state)
    after = env.render_frame()
    assert np.array_equal(before.rgb, after.rgb) and np.array_equal(before.depth, after.depth)
    assert np.allclose(env.marker_positions()[0], ahead)
    with pytest.raises(ConfigError, match="marker index"):
        env.set_marker(env.n_markers, ahead)


def test_lidar_points_lie_on_the_world_truth(env: CausalNavEnv) -> None:
    _, info = env.reset(seed=3)
    points = env.lidar_scan()
    assert points.shape[0] > 1000 and points.shape[1] == 3
    assert np.all(np.linalg.norm(points - info["position"], axis=1) < 45.0 + 0.2)
    assert env.world.occupied(points, margin=0.02).mean() > 0.99


class ReachAhead:
    """A small real task: a target 3 m ahead, reward 1 and termination once within 1 m."""

    name = "reach-ahead"

    def reset(self, env: Any, rng: np.random.Generator) -> None:
        self.goal = env.position + 3.0 * np.array([np.cos(env.yaw), np.sin(env.yaw), 0.0])
        env.set_marker(0, self.goal)

    def step(self, env: Any) -> tuple[float, bool, dict[str, Any]]:
        close = bool(np.linalg.norm(env.position - self.goal) < 1.0)
        return float(close), close, {"phase": 0}


def test_a_task_object_is_reset_and_stepped_by_the_env() -> None:
    e = CausalNavEnv(world="forest", task=ReachAhead(), **SMALL)  # type: ignore[arg-type]
    _, info = e.reset(seed=4)
    goal = info["target"]
    direction = (goal - info["position"]) / np.linalg.norm(goal - info["position"])
    for _ in range(100):
        _, reward, term, _, info = e.step(np.array([*(1.5 * direction), info["yaw"]], np.float32))
        if term:
            break
    e.close()
    assert term and reward == 1.0 and info["phase"] == 0 and not info["collision"]


@pytest.mark.slow
def test_gymnasium_env_checker_passes(env: CausalNavEnv) -> None:
    check_env(env, skip_render_check=True)


def test_registered_id_wraps_weather_and_time_limit() -> None:
    e = gym.make("causalnav/Forest-v0", weather="fog", **SMALL)
    assert e.spec is not None and e.spec.max_episode_steps == 600
    obs, info = e.reset(seed=2)
    clear = e.unwrapped.render_frame().rgb  # type: ignore[attr-defined]
    assert obs["image"].shape == clear.shape and not np.array_equal(obs["image"], clear)
    assert info["weather"]["name"] == "Fog-v0"
    _, info = e.reset()  # unseeded: the weather stream follows the env's own episode seed
    assert info["weather"]["episode_seed"] == info["episode_seed"]
    e.close()


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"world": "moon"}, "forest"),
    ({"image_size": 31}, "image_size"),
    ({"image_size": 0}, "image_size"),
    ({"task": "no-such-task"}, "no-such-task"),
    ({"world_kwargs": {"density": 9.0}}, "density"),
])
def test_bad_constructor_arguments_raise_clear_errors(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        CausalNavEnv(**kwargs)


def test_unknown_weather_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="Fog-v0"):
        gym.make("causalnav/Forest-v0", weather="sandstorm", **SMALL)


@pytest.mark.parametrize("action", [[np.nan, 0, 0, 0], [0, 0, 0], [[0, 0, 0, 0]], "fast"])
def test_bad_actions_raise_clear_errors(env: CausalNavEnv, action: Any) -> None:
    env.reset(seed=1)
    with pytest.raises(ConfigError, match="action"):
        env.step(action)


def test_a_seed_without_free_start_raises_a_clear_error() -> None:
    e = CausalNavEnv(world="forest", start_clearance=60.0, **SMALL)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="no free start"):
        e.reset(seed=1)
    e.close()


def test_render_mode_rgb_array_returns_the_clear_camera_image() -> None:
    e = CausalNavEnv(world="forest", render_mode="rgb_array", **SMALL)  # type: ignore[arg-type]
    obs, _ = e.reset(seed=9)
    assert np.array_equal(e.render(), obs["image"])
    e.close()
    with pytest.raises(ConfigError, match="render_mode"):
        CausalNavEnv(world="forest", render_mode="human")


def test_per_geom_build_has_the_same_world_and_sensors(env: CausalNavEnv) -> None:
    _, info = env.reset(seed=17)
    merged_points = env.lidar_scan()
    merged_ngeom = env.model.ngeom
    e = CausalNavEnv(world="forest", merged=False, **SMALL)  # type: ignore[arg-type]
    _, info2 = e.reset(seed=17)
    assert e.model.ngeom > merged_ngeom + 100  # one visual geom per object
    assert np.allclose(info["position"], info2["position"])
    assert np.array_equal(e.lidar_scan(), merged_points)  # same hidden primitives
    # and the same visible geometry: the camera's metric depth agrees pixel for pixel
    depth, merged_depth = e.render_frame().depth, env.render_frame().depth
    np.testing.assert_allclose(depth, merged_depth, rtol=1e-4)
    e.close()
