"""`static-detour` on the real simulator: an obstacle between the start and a target in view,
checked against the world's ground truth; the blind straight pilot crashes, the expert gets there."""

from __future__ import annotations

from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest

import causalnav  # noqa: F401  (headless rendering, env ids, tasks)
from causalnav.errors import ConfigError
from causalnav.expert import ExpertPilot
from causalnav.pilots import StraightPilot
from causalnav.planning.planner import plan_path
from causalnav.tasks import DetourConfig, DetourTask, make_task, rollout
from causalnav.tasks.base import in_frustum
from causalnav.tasks.occlusion import hidden_in_camera
from causalnav.tasks.rollout import NO_DETOUR_TARGET, PLACEMENT_FAILURES, REASONS

WORLD_SEED = 11  # one world per env, so the starts below cost no world builds
#: placed starts (episode seeds) in world 11, and one where no detour target exists
PLACED = {"causalnav/Forest-v0": (0, 1, 2, 3), "causalnav/Neighborhood-v0": (3, 4, 5, 6)}
NO_TARGET_SEED = 8  # forest
#: flown by both pilots (forest); measured: straight crashes on 5, the expert succeeds on 6
FLOWN = (0, 1, 6, 7, 9, 10)


@pytest.fixture(scope="module")
def envs() -> Iterator[dict[str, gym.Env]]:
    made = {env_id: gym.make(env_id, image_size=32, task="static-detour", max_episode_steps=1200)
            for env_id in PLACED}
    yield made
    for e in made.values():
        e.close()


def segment(a: np.ndarray, b: np.ndarray, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 3) on a -> b and their distance (n,) m from a."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    return a + t * (b - a), t[:, 0] * float(np.linalg.norm(b - a))


def test_registered_and_validated() -> None:
    task = make_task("static-detour")
    assert isinstance(task, DetourTask) and task.name == "static-detour" and task.keep_visible
    assert NO_DETOUR_TARGET in PLACEMENT_FAILURES and NO_DETOUR_TARGET in REASONS
    for bad in ({"block_margin": -0.1}, {"half_span": 0.0}, {"lateral_offsets": (0.0, 0.6)},
                {"lateral_offsets": ()}, {"min_visible": 0}, {"min_visible": 10},
                {"plan_attempts": 0}, {"block_slope_deg": 50.0}, {"distance": (20.0, 8.0)}):
        with pytest.raises(ConfigError):
            DetourConfig(**bad)


@pytest.mark.parametrize("env_id", sorted(PLACED))
def test_obstacle_between_start_and_target_in_view(envs: dict[str, gym.Env], env_id: str) -> None:
    env = envs[env_id]
    for seed in PLACED[env_id]:
        env.reset(seed=seed, options={"world_seed": WORLD_SEED})
        u = env.unwrapped
        task = u.task
        assert task.failure is None, (env_id, seed, task.failure)
        start, target = np.asarray(u.position, dtype=np.float64), task.target
        np.testing.assert_allclose(u.marker_positions()[0], target)
        assert task.goal is target and task.face is target
        # ground truth: the straight path hits an obstacle (for the drone's half span, 0.15 m),
        # between 2 m from the start and 2 m before the target; the target itself is free
        pts, along = segment(start, target)
        middle = pts[(along >= 2.0) & (along <= along[-1] - 2.0)]
        assert u.world.occupied(middle, margin=0.15).any(), (env_id, seed)
        assert not u.world.occupied(target[None], margin=0.3)[0], (env_id, seed)
        # the target is in view: in the frustum, and the camera's depth image (without the cube)
        # shows nothing in front of some part of it
        assert in_frustum(u, target[None], margin=0.1)[0]
        u.hide_marker(0)
        depth = u.render_frame().depth
        u.set_marker(0, target)
        assert not hidden_in_camera(u, target, depth), (env_id, seed)
        # ... and by ground truth: a free line of sight from the camera to its centre or a corner
        cam, _ = u.camera_pose()
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.24
        sight = [not u.world.occupied(segment(cam, p)[0][:-4], margin=0.0).any()
                 for p in np.concatenate([target[None], target + corners])]
        assert any(sight), (env_id, seed)
        # a way around exists on the placement map, and it leaves the straight line
        res = plan_path(task.placement_map, start, target)
        assert res.path is not None
        d = (target - start) / np.linalg.norm(target - start)
        rel = res.path.samples - start
        assert np.linalg.norm(rel - (rel @ d)[:, None] * d, axis=1).max() > 0.5
        info = task.info()
        assert info["task"] == "static-detour" and info["detour_clearance"] <= 0.2 + 1e-9


def test_placement_is_deterministic_and_can_fail(envs: dict[str, gym.Env]) -> None:
    env = envs["causalnav/Forest-v0"]
    targets = []
    for _ in range(2):
        env.reset(seed=PLACED["causalnav/Forest-v0"][0], options={"world_seed": WORLD_SEED})
        targets.append(env.unwrapped.task.target.copy())
    np.testing.assert_array_equal(targets[0], targets[1])
    out = rollout(env, StraightPilot(), seed=NO_TARGET_SEED, options={"world_seed": WORLD_SEED})
    assert out.steps == 0 and out.reason == NO_DETOUR_TARGET
    assert env.unwrapped.task.target is None and np.isnan(env.unwrapped.marker_positions()[0]).all()


@pytest.mark.slow
def test_straight_crashes_and_the_expert_goes_around(envs: dict[str, gym.Env]) -> None:
    env = envs["causalnav/Forest-v0"]
    straight, expert = [], []
    for seed in FLOWN:
        a = rollout(env, StraightPilot(), seed=seed, options={"world_seed": WORLD_SEED})
        b = rollout(env, ExpertPilot(), seed=seed, options={"world_seed": WORLD_SEED})
        assert a.steps > 0 and b.steps > 0, seed  # placed
        straight.append(a.reason)
        expert.append(b.reason)
    assert sum(r == "collision" for r in straight) >= 4, straight
    assert sum(r == "ok" for r in expert) >= 5, expert
