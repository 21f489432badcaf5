"""VoxelMap: LRU eviction, inflation, segment and nearest-free queries, speed-independent checks."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.planning.voxel_map import VoxelMap, pack_indices, unpack_keys


def test_pack_roundtrip() -> None:
    rng = np.random.default_rng(0)
    idx = rng.integers(-(2**20), 2**20, size=(1000, 3))
    np.testing.assert_array_equal(unpack_keys(pack_indices(idx)), idx)


def test_points_round_to_nearest_voxel() -> None:
    vm = VoxelMap(voxel_size=1.0, inflation=0)
    vm.insert([[2.4, -0.6, 3.49]])
    np.testing.assert_array_equal(vm.voxels(), [[2.0, -1.0, 3.0]])
    assert vm.occupied([[1.6, -1.4, 2.6], [2.6, -1.0, 3.0]]).tolist() == [True, False]


def test_lru_evicts_least_recently_used() -> None:
    vm = VoxelMap(voxel_size=1.0, capacity=3, inflation=0)
    a, b, c, d = ([float(i), 0.0, 0.0] for i in range(0, 40, 10))
    vm.insert([a])
    vm.insert([b])
    vm.insert([c])
    vm.insert([a])  # a hit again by a lidar point: now b is the least recently used
    assert vm.occupied([a, b]).all()  # queries are not uses
    evicted = vm.insert([d])
    assert evicted == 1
    assert len(vm) == 3
    assert vm.occupied([a, b, c, d]).tolist() == [True, False, True, True]


def test_lru_order_within_one_batch() -> None:
    vm = VoxelMap(capacity=2, inflation=0)
    vm.insert([[0.0, 0, 0], [5.0, 0, 0], [9.0, 0, 0], [0.0, 0, 0]])  # 5 is oldest
    assert vm.occupied([[0.0, 0, 0], [5.0, 0, 0], [9.0, 0, 0]]).tolist() == [True, False, True]
    assert vm.last_used([[0.0, 0, 0]])[0] > vm.last_used([[9.0, 0, 0]])[0]


def test_capacity_holds_under_many_points() -> None:
    rng = np.random.default_rng(1)
    vm = VoxelMap(capacity=500, inflation=0)
    for _ in range(5):
        vm.insert(rng.uniform(-50, 50, size=(400, 3)))
    assert len(vm) == 500
    last = rng.uniform(-50, 50, size=(400, 3))
    vm.insert(last)
    assert vm.occupied(last).all()  # the newest points always survive


def test_inflation_marks_neighbours_only() -> None:
    vm = VoxelMap(inflation=1)
    vm.insert([[10.0, 10.0, 5.0]])
    near = [[11.0, 11.0, 6.0], [9.0, 10.0, 4.0], [10.0, 10.0, 5.0]]
    far = [[12.0, 10.0, 5.0], [10.0, 8.0, 5.0], [11.0, 11.0, 7.0]]
    assert vm.occupied(near).all()
    assert not vm.occupied(far).any()
    assert vm.occupied(near, inflation=0).tolist() == [False, False, True]
    vm2 = VoxelMap(inflation=2)
    vm2.insert([[10.0, 10.0, 5.0]])
    assert vm2.occupied(far[:2]).all()


def test_segment_free() -> None:
    vm = VoxelMap(inflation=0)
    vm.insert([[5.0, 0.0, 2.0]])
    assert not vm.segment_free([0.0, 0.0, 2.0], [10.0, 0.0, 2.0])
    assert vm.segment_free([0.0, 1.0, 2.0], [10.0, 1.0, 2.0])
    # grazing the voxel's corner (x 4.5..5.5, y -0.5..0.5) is caught by the quarter-voxel sampling
    assert not vm.segment_free([4.0, -1.2, 2.0], [6.0, 0.6, 2.0])
    vm1 = VoxelMap(inflation=1)
    vm1.insert([[5.0, 0.0, 2.0]])
    assert not vm1.segment_free([0.0, 1.0, 2.0], [10.0, 1.0, 2.0])
    assert vm1.segment_free([0.0, 2.0, 2.0], [10.0, 2.0, 2.0])


def test_nearest_free() -> None:
    vm = VoxelMap(inflation=0)
    block = np.stack(np.meshgrid(range(-1, 2), range(-1, 2), range(-1, 2)), -1).reshape(-1, 3)
    vm.insert(block.astype(float))  # a 3x3x3 block around the origin
    p = vm.nearest_free([0.2, 0.0, 0.0], max_radius=5.0)
    assert p is not None
    np.testing.assert_allclose(p, [2.0, 0.0, 0.0])
    assert not vm.occupied(p[None])[0]
    assert vm.nearest_free([0.0, 0.0, 0.0], max_radius=1.0) is None
    q = vm.nearest_free([7.0, 3.0, 1.0])
    np.testing.assert_allclose(q, [7.0, 3.0, 1.0])


def test_dense_matches_point_queries() -> None:
    rng = np.random.default_rng(2)
    vm = VoxelMap(inflation=1)
    vm.insert(rng.uniform(0, 20, size=(60, 3)))
    grid = vm.dense([-2.0, -2.0, -2.0], [22.0, 22.0, 22.0])
    idx = np.argwhere(np.ones(grid.occupied.shape, dtype=bool))
    np.testing.assert_array_equal(grid.occupied.reshape(-1), vm.occupied(grid.center_of(idx)))


def test_points_on_cylinder_fill_its_voxels() -> None:
    # a trunk of radius 0.6 m at (3, 4), points on its surface from 0 to 8 m
    ang, z = np.meshgrid(np.linspace(0, 2 * np.pi, 60), np.linspace(0, 8, 40))
    pts = np.stack([3 + 0.6 * np.cos(ang), 4 + 0.6 * np.sin(ang), z], -1).reshape(-1, 3)
    vm = VoxelMap(inflation=0)
    vm.insert(pts)
    assert vm.occupied(pts).all()
    assert vm.occupied([[3.0, 4.6, 4.0]])[0]
    assert not vm.occupied([[6.0, 4.0, 4.0]])[0]


@pytest.mark.parametrize(
    "kwargs", [{"voxel_size": 0.0}, {"capacity": 0}, {"inflation": -1}, {"capacity": 2.5}]
)
def test_bad_config_raises(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        VoxelMap(**kwargs)


def test_non_finite_points_ignored_and_far_points_rejected() -> None:
    vm = VoxelMap()
    vm.insert([[np.nan, 0, 0], [np.inf, 1, 1], [1.0, 1.0, 1.0]])
    assert len(vm) == 1
    with pytest.raises(ConfigError, match="outside the map"):
        vm.insert([[1e7, 0.0, 0.0]])
