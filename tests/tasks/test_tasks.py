"""Task placement on the real simulator (no flight): checked against the world's ground truth."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest

import causalnav
import causalnav.sim.registry  # noqa: F401  (env ids)
from causalnav.planning.planner import plan_path
from causalnav.planning.voxel_map import VoxelMap
from causalnav.tasks import (
    ChaseTask,
    HikingTask,
    OcclusionConfig,
    OcclusionTask,
    StaticTask,
)
from causalnav.tasks.base import in_frustum
from causalnav.tasks.protocol import make_task, task_names

WORLD_SEED = 11


@pytest.fixture(scope="module")
def env() -> Iterator[gym.Env]:
    e = gym.make("causalnav/Forest-v0", image_size=32)
    yield e
    e.close()


def reset_with(env: gym.Env, task: object, seed: int) -> object:
    env.unwrapped.task = task
    env.reset(seed=seed, options={"world_seed": WORLD_SEED})
    return env.unwrapped


def test_tasks_are_registered() -> None:
    assert {"static", "occlusion", "chase", "hiking"} <= set(task_names())
    assert isinstance(make_task("static"), StaticTask)


def test_lidar_points_land_in_occupied_voxels(env: gym.Env) -> None:
    u = reset_with(env, None, 0)
    scan = u.lidar_scan()
    assert scan.shape[0] > 1000
    vm = VoxelMap(inflation=0)
    vm.insert(scan)
    assert vm.occupied(scan).all()
    # the hits lie on real surfaces (ground or a hidden primitive)
    assert u.world.occupied(scan, margin=0.05).mean() > 0.99
    # and the free space the rays crossed is free in the map: points half-way to each hit
    mid = u.lidar.origin(u.data) + 0.5 * (scan - u.lidar.origin(u.data))
    assert vm.occupied(mid).mean() < 0.05


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_static_target_in_view_free_and_close(env: gym.Env, seed: int) -> None:
    task = StaticTask()
    u = reset_with(env, task, seed)
    assert task.failure is None
    target = task.target
    assert target is not None
    np.testing.assert_allclose(u.marker_positions()[0], target)
    assert np.linalg.norm(target[:2] - u.position[:2]) < 25.0
    assert in_frustum(u, target[None], margin=0.1)[0]
    assert not u.world.occupied(target[None], margin=0.3)[0]
    cam = u.data.cam_xpos[u.camera.camera_id]
    seg = cam + np.linspace(0, 1, 200)[:, None] * (target - cam)
    assert not u.world.occupied(seg[:-5], margin=0.0).any()  # clear line of sight (truth)
    _, _, info = task.step(u)[0], None, task.info()
    assert info["task"] == "static" and info["phase"] == 0 and not info["success"]


def test_occlusion_target_starts_hidden(env: gym.Env) -> None:
    hidden = 0
    for seed in range(4):
        task = OcclusionTask()
        u = reset_with(env, task, seed)
        assert task.failure is None
        if task.occlusion != "start-hidden":
            continue
        cam = u.data.cam_xpos[u.camera.camera_id]
        seg = cam + np.linspace(0, 1, 400)[:, None] * (task.target - cam)
        assert u.world.occupied(seg, margin=0.0).any()  # an obstacle hides it (ground truth)
        assert task.info()["occluded_at_start"]
        hidden += 1
    assert hidden >= 2


def test_occlusion_fallback_hides_the_target_for_a_while(env: gym.Env) -> None:
    task = OcclusionTask(OcclusionConfig(hide_window=(0.5, 1.0)))
    u = reset_with(env, task, 0)
    task.occlusion = "hidden-window"  # as when nothing in view can hide the target
    seen = []
    for _ in range(30):
        env.step(np.array([0.0, 0.0, 0.0, u.yaw], np.float32))
        seen.append(bool(np.isfinite(u.marker_positions()[0]).all()))
    assert seen[:9] == [True] * 9  # t = 0.05 .. 0.45 s
    assert seen[10:19] == [False] * 9  # t = 0.55 .. 0.95 s
    assert all(seen[21:])
    assert np.all(task.goal == task.target)  # the expert still knows where it is


def test_chase_path_from_random_walk(env: gym.Env) -> None:
    task = ChaseTask()
    u = reset_with(env, task, 5)
    assert task.failure is None and task.route is not None
    cfg = task.config
    assert cfg.length[0] - 1.0 <= task.route.length <= cfg.length[1] + 2.0
    assert 1 <= task.attempts_used <= cfg.attempts
    # the route stays clear of obstacles (ground truth, small margin), and starts at the drone
    assert not u.world.occupied(task.route.samples, margin=0.2).any()
    np.testing.assert_allclose(task.route.samples[0], u.position, atol=1e-6)
    cube = u.marker_positions()[0]
    # the look-ahead point is 3 m of path ahead: at most 3 m away in a straight line
    assert 0.5 * cfg.lookahead < np.linalg.norm(cube - u.position) <= cfg.lookahead + 1e-6
    if task.attempts_used == 1:  # the first walk starts along the heading: the cube is in view
        assert in_frustum(u, cube[None], margin=0.0)[0]


def test_hiking_blazes_follow_the_rules(env: gym.Env) -> None:
    task = HikingTask()
    u = reset_with(env, task, 3)
    assert task.failure is None, task.failure
    b = task.blazes
    lo, hi = task.heights
    assert b.shape == (task.config.n_markers, 3)
    assert np.all((b[:, 2] >= lo - 0.5) & (b[:, 2] <= hi + 0.5))
    d = np.linalg.norm(b[:, None] - b[None], axis=-1)
    assert d[np.triu_indices(len(b), 1)].min() >= task.config.min_separation
    p = u.position
    for prev, nxt in itertools.pairwise(b):
        assert (nxt - p) @ (prev - p) > (prev - p) @ (prev - p)  # far half-space
    # on an obstacle surface (ground truth): within half a metre of a primitive
    assert u.world.occupied(b, margin=0.6).all()
    np.testing.assert_allclose(u.marker_positions()[1 : 1 + len(b)], b)


def test_planner_on_real_lidar_map_avoids_obstacles(env: gym.Env) -> None:
    task = StaticTask()
    u = reset_with(env, task, 2)
    res = plan_path(task.placement_map, u.position, task.target)
    assert res.reason == "ok" and res.path is not None
    assert not u.world.occupied(res.path.samples, margin=0.25).any()
    vm = task.placement_map  # and through the lidar map: no occupied voxel but the start's and the goal's
    idx = vm.voxel_index(res.path.samples)
    ends = np.all(idx == vm.voxel_index(u.position[None]), axis=1) | np.all(
        idx == vm.voxel_index(task.target[None]), axis=1)
    assert not vm.occupied(res.path.samples[~ends]).any()
