"""Planner, spline and pure pursuit on maps filled from generated point clouds (trunks, walls)."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.planning.planner import PlannerConfig, Visibility, plan_path
from causalnav.planning.pursuit import PurePursuit, PursuitConfig
from causalnav.planning.spline import SplinePath
from causalnav.planning.voxel_map import VoxelMap


def trunk_points(x: float, y: float, radius: float, height: float = 10.0) -> np.ndarray:
    ang, z = np.meshgrid(np.linspace(0, 2 * np.pi, 48), np.arange(0.0, height, 0.4))
    return np.stack([x + radius * np.cos(ang), y + radius * np.sin(ang), z], -1).reshape(-1, 3)


def forest_map(seed: int, n: int = 40, inflation: int = 1) -> tuple[VoxelMap, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-5, 35, size=(n, 2))
    centres = centres[np.linalg.norm(centres - [0, 0], axis=1) > 4]
    centres = centres[np.linalg.norm(centres - [30, 0], axis=1) > 4]
    vm = VoxelMap(inflation=inflation)
    for cx, cy in centres:
        vm.insert(trunk_points(cx, cy, rng.uniform(0.3, 0.8)))
    return vm, centres


def assert_path_free(vm: VoxelMap, path: SplinePath, start: np.ndarray, goal: np.ndarray) -> None:
    pts = path.samples
    idx = vm.voxel_index(pts)
    ends = np.all(idx == vm.voxel_index(start[None]), axis=1) | np.all(
        idx == vm.voxel_index(goal[None]), axis=1
    )
    assert not vm.occupied(pts[~ends]).any()


def test_straight_line_in_empty_map() -> None:
    vm = VoxelMap()
    res = plan_path(vm, [0.0, 0.0, 2.0], [10.0, 0.0, 2.0])
    assert res.reason == "ok" and res.path is not None
    np.testing.assert_allclose(res.path.end, [10.0, 0.0, 2.0], atol=1e-9)
    assert res.path.length == pytest.approx(10.0, abs=1e-6)


def test_routes_around_a_wall() -> None:
    vm = VoxelMap(inflation=1)
    yy, zz = np.meshgrid(np.arange(-6.0, 6.5, 0.5), np.arange(0.0, 12.0, 0.5))
    vm.insert(np.stack([np.full(yy.size, 5.0), yy.ravel(), zz.ravel()], -1))
    start, goal = np.array([0.0, 0.0, 2.0]), np.array([10.0, 0.0, 2.0])
    res = plan_path(vm, start, goal, PlannerConfig(heuristic_weight=1.0))
    assert res.reason == "ok" and res.path is not None
    assert res.path.length > 14.0  # had to go around the 12 m wide wall
    assert_path_free(vm, res.path, start, goal)


@pytest.mark.parametrize("seed", range(6))
def test_never_routes_through_occupied_voxel(seed: int) -> None:
    vm, _ = forest_map(seed, n=70)
    start, goal = np.array([0.0, 0.0, 2.0]), np.array([30.0, 0.0, 2.5])
    res = plan_path(vm, start, goal)
    assert res.reason == "ok" and res.path is not None, res.reason
    assert_path_free(vm, res.path, start, goal)
    assert not vm.occupied(res.voxels[1:-1]).any()


def test_target_occupied_and_unreachable() -> None:
    vm = VoxelMap(inflation=1)
    vm.insert([[10.0, 0.0, 2.0]])
    assert plan_path(vm, [0.0, 0, 2], [10.0, 0, 2]).reason == "target-occupied"
    # goal enclosed by a closed box of lidar points
    g = np.arange(-3.0, 3.5, 0.5)
    shell = np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)
    shell = shell[np.abs(shell).max(axis=1) == 3.0] + [20.0, 0.0, 5.0]
    vm.insert(shell)
    res = plan_path(vm, [0.0, 0, 2], [20.0, 0, 5.0])
    assert res.reason == "unreachable" and res.path is None


def test_visibility_constraint_keeps_goal_in_sight() -> None:
    vm = VoxelMap(inflation=1)
    vm.insert(trunk_points(6.0, 0.0, 0.6))  # a trunk between start and goal
    start, goal = np.array([0.0, 3.0, 2.0]), np.array([12.0, 0.0, 2.0])
    res = plan_path(vm, start, goal, visibility=Visibility(vfov_deg=60.0))
    assert res.reason == "ok" and res.path is not None
    for v in res.voxels[1:]:
        assert vm.segment_free(v, goal, inflation=0) or np.linalg.norm(v - goal) < 1.5
    free_plan = plan_path(vm, start, goal)
    assert free_plan.reason == "ok"


def test_spline_nearest_and_linear() -> None:
    knots = np.array([[0.0, 0, 0], [5.0, 2, 0], [10.0, 0, 0], [15.0, 3, 1]])
    sp = SplinePath(knots)
    np.testing.assert_allclose(sp.at(sp.knot_s), knots, atol=1e-9)  # interpolates its knots
    s = sp.nearest_s([5.0, 2.5, 0.0])
    assert abs(s - sp.knot_s[1]) < 0.5
    assert sp.nearest_s([5.0, 2.5, 0.0], s_min=8.0) >= 8.0
    lin = SplinePath(knots, linear=True)
    np.testing.assert_allclose(lin.at(lin.knot_s[1] / 2), [2.5, 1.0, 0.0], atol=1e-9)
    with pytest.raises(ConfigError):
        SplinePath(np.empty((0, 3)))


def test_pursuit_follows_path_to_its_end() -> None:
    knots = np.array([[0.0, 0, 2], [6.0, 3, 2], [12.0, 0, 2], [18.0, 4, 3]])
    path = SplinePath(knots)
    cfg = PursuitConfig(speed=3.0, lookahead_time=0.8)
    assert cfg.lookahead == pytest.approx(2.4)
    pp = PurePursuit(cfg)
    p = np.array([0.0, 0.0, 2.0])
    pp.set_path(path, p)
    worst = 0.0
    for _ in range(400):
        _, v = pp.step(p)
        assert np.linalg.norm(v) <= cfg.speed + 1e-9
        p = p + v * 0.05
        worst = max(worst, float(np.min(np.linalg.norm(path.samples - p, axis=1))))
        if np.linalg.norm(p - path.end) < 0.3:
            break
    assert np.linalg.norm(p - path.end) < 0.3
    assert worst < 0.8  # stays close to the spline (pure pursuit cuts corners a little)
    # a new path restarts at the nearest point
    pp.set_path(SplinePath(knots[::-1]), p)
    assert pp.progress < 1.0


def test_planner_config_validation() -> None:
    with pytest.raises(ConfigError, match="heuristic_weight"):
        PlannerConfig(heuristic_weight=0.5)
    with pytest.raises(ConfigError, match="z_min"):
        PlannerConfig(z_min=5.0, z_max=2.0)
    with pytest.raises(ConfigError, match="speed"):
        PursuitConfig(speed=0.0)


def test_goal_radius_reaches_a_marker_on_a_wall() -> None:
    vm = VoxelMap(inflation=1)
    yy, zz = np.meshgrid(np.arange(-5.0, 5.5, 0.5), np.arange(0.0, 8.0, 0.5))
    vm.insert(np.stack([np.full(yy.size, 10.0), yy.ravel(), zz.ravel()], -1))
    marker = np.array([10.0, 0.0, 3.0])  # on the wall's surface: an occupied voxel
    start = np.array([0.0, 0.0, 3.0])
    assert plan_path(vm, start, marker).reason == "target-occupied"
    res = plan_path(vm, start, marker, goal_radius=2.4)
    assert res.reason == "ok" and res.path is not None
    assert np.linalg.norm(res.path.end - marker) <= 2.4
    assert not vm.occupied(res.path.end[None])[0]
    assert_path_free(vm, res.path, start, res.path.end)


def test_escape_when_inflation_closes_in_on_the_start() -> None:
    vm = VoxelMap(inflation=1)
    start = np.array([0.0, 0.0, 3.0])
    # lidar voxels 1 m around the start on every side but +x: all neighbours inflated
    ring = [[dx, dy, dz] for dx in (-1, 0) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
            if (dx, dy, dz) != (0, 0, 0) and (dx == -1 or dy != 0 or dz != 0)]
    vm.insert(start + 1.0 * np.array(ring, dtype=float))
    goal = np.array([8.0, 0.0, 3.0])
    assert vm.occupied((start + np.array([1.0, 0, 0]))[None])[0]  # even the open side is inflated
    stuck = plan_path(vm, start, goal, PlannerConfig(escape_radius=0))
    assert stuck.reason == "unreachable"
    res = plan_path(vm, start, goal)
    assert res.reason == "ok" and res.path is not None
    # it leaves through voxels that hold no lidar point
    assert not vm.occupied(res.path.samples, inflation=0).any()
