"""The map knowledge of the AirSim backend without ground truth: ground height, home map, starts."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.sim.airsim.start import HomeMap, estimate_ground_ned_z, find_free_start


def test_home_map_voxels_clearance_and_lines_of_sight() -> None:
    wall = np.array([[5.0, y, z] for y in np.arange(-3, 3.1, 0.5) for z in np.arange(0.0, 4.1, 0.5)])
    m = HomeMap(wall)
    assert len(m) == 7 * 5  # y -3..3, z 0..4 in 1 m voxels (rounded to the nearest centre)
    assert m.occupied(np.array([[5.4, 0.0, 2.0], [5.6, 0.0, 2.0]])).tolist() == [True, False]
    assert not m.clear_around(np.array([4.0, 0.0, 2.0]), 1.5) and m.clear_around(np.array([1.0, 0.0, 2.0]), 1.5)
    assert not m.line_free(np.array([0.0, 0.0, 2.0]), np.array([9.0, 0.0, 2.0]))  # through the wall
    assert m.line_free(np.array([0.0, 0.0, 2.0]), np.array([0.0, 9.0, 2.0]))  # beside it


def test_ground_is_the_median_of_the_hits_below_the_sensor() -> None:
    rng = np.random.default_rng(0)
    ground = np.c_[rng.uniform(-8, 8, (200, 2)), np.full(200, 1.7)]  # NED: 1.7 m below the origin
    trees = np.c_[rng.uniform(-8, 8, (50, 2)), rng.uniform(-6.0, 1.0, 50)]
    sensor = np.array([0.0, 0.0, -2.0])
    assert estimate_ground_ned_z(np.vstack([ground, trees]), sensor) == pytest.approx(1.7)
    assert estimate_ground_ned_z(trees[trees[:, 2] < -2.5], sensor) is None  # nothing below: unknown


def test_free_starts_are_seeded_and_checked() -> None:
    m = HomeMap(np.array([[3.0, 0.0, 2.0]]))
    kw = {"radius": 10.0, "height": (1.5, 3.0), "clearance": 1.5, "bounds": (-50.0, 50.0, -50.0, 50.0),
          "attempts": 50}
    home = np.array([0.0, 0.0, 2.25])
    a = find_free_start(m, home, np.random.default_rng(1), accept=lambda p: True, **kw)
    b = find_free_start(m, home, np.random.default_rng(1), accept=lambda p: True, **kw)
    np.testing.assert_array_equal(a, b)
    assert np.linalg.norm(a[:2]) <= 10.0 and 1.5 <= a[2] <= 3.0 and m.clear_around(a, 1.5)
    with pytest.raises(ConfigError, match="no free start found in 50 candidates"):
        find_free_start(m, home, np.random.default_rng(1), accept=lambda p: False, **kw)
