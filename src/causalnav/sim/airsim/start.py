"""What the AirSim backend knows of its map without ground truth: the ground height, a lidar map
swept from one point (the *home*), and seeded free starts found in that map.

The map (:class:`HomeMap`) holds only what the lidar saw from the home, as 1 m voxels (the
expert's voxel size; a start needs no more than this, so the sim stage keeps to its own small
map). A start candidate is drawn from the episode's start stream (uniform in the disc of
``start_radius`` around the home, height uniform in ``start_height``) and kept when it lies
inside the bounds, no lidar voxel lies within ``start_clearance`` of it horizontally (one voxel
up or down), and the straight line from the home to it crosses no lidar voxel (so the lidar
looked through that space). The env then flies there and checks a fresh sweep before it accepts
the start.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.sim.airsim.config import AirSimConfig
from causalnav.sim.airsim.frames import NedFrame

if TYPE_CHECKING:
    from causalnav.sim.airsim.vehicle import AirSimVehicle

#: The survey starts this far above the vehicle's spawn (the PlayerStart must be in the open), m.
SURVEY_HEIGHT = 2.0
CONTROL_DT = 0.05

#: Lidar hits at least this far below the sensor's horizon count as ground, rad.
GROUND_ELEVATION = math.radians(10.0)


def estimate_ground_ned_z(points_ned: NDArray[np.float64], sensor_ned: NDArray[np.float64]) -> float | None:
    """NED z (m) of the ground: the median height of hits ``(N, 3)`` (vehicle NED) seen at least
    10 degrees below the sensor at ``sensor_ned`` (3,); None when there are none."""
    rel = np.asarray(points_ned, dtype=np.float64).reshape(-1, 3) - np.asarray(sensor_ned, dtype=np.float64)
    down = np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1])) > GROUND_ELEVATION  # NED z is down
    if not down.any():
        return None
    return float(np.median(points_ned[down, 2]))


class HomeMap:
    """Lidar hits ``(N, 3)`` world m as voxels: voxel ``i`` is centred at ``i * voxel`` m (the
    expert's convention) and occupied when any hit falls in it."""

    def __init__(self, points: NDArray[np.float64], voxel: float = 1.0) -> None:
        self.voxel = float(voxel)
        self._keys = np.unique(self._pack(np.asarray(points, dtype=np.float64).reshape(-1, 3)))

    def _pack(self, points: NDArray[np.float64]) -> NDArray[np.int64]:
        idx = np.rint(points / self.voxel).astype(np.int64) + (1 << 20)
        return (idx[:, 0] << 42) | (idx[:, 1] << 21) | idx[:, 2]

    def __len__(self) -> int:
        return int(self._keys.size)

    def occupied(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each point ``(N, 3)`` m lies in a voxel a hit fell in, ``(N,)``."""
        keys = self._pack(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        pos = np.clip(np.searchsorted(self._keys, keys), 0, max(self._keys.size - 1, 0))
        return self._keys[pos] == keys if self._keys.size else np.zeros(keys.shape, bool)

    def clear_around(self, point: NDArray[np.float64], radius: float) -> bool:
        """No occupied voxel within ``radius`` m of ``point`` horizontally, one voxel up or down."""
        n = math.ceil(radius / self.voxel)
        r = np.arange(-n, n + 1) * self.voxel
        grid = np.stack(np.meshgrid(r, r, [-self.voxel, 0.0, self.voxel], indexing="ij"), axis=-1).reshape(-1, 3)
        grid = grid[np.hypot(grid[:, 0], grid[:, 1]) <= radius + 0.5 * self.voxel]
        return not bool(self.occupied(np.asarray(point) + grid).any())

    def line_free(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        """No occupied voxel on the segment from ``a`` to ``b`` (3,) m (sampled every voxel / 4)."""
        n = max(2, math.ceil(4.0 * float(np.linalg.norm(np.asarray(b) - np.asarray(a))) / self.voxel) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return not bool(self.occupied(np.asarray(a) + t * (np.asarray(b) - np.asarray(a))).any())


def find_free_start(vmap: HomeMap, home: NDArray[np.float64], rng: np.random.Generator, *,
                    radius: float, height: tuple[float, float], clearance: float,
                    bounds: tuple[float, float, float, float], attempts: int,
                    accept: Callable[[NDArray[np.float64]], bool]) -> NDArray[np.float64]:
    """The first candidate (3,) world m that is free in ``vmap`` and passes ``accept`` (the env's
    check on a fresh sweep from there); ``ConfigError`` after ``attempts`` candidates."""
    xmin, xmax, ymin, ymax = bounds
    home = np.asarray(home, dtype=np.float64)
    for _ in range(attempts):
        r = radius * math.sqrt(rng.uniform())
        a = rng.uniform(-math.pi, math.pi)
        p = np.array([home[0] + r * math.cos(a), home[1] + r * math.sin(a), rng.uniform(*height)])
        inside = xmin + clearance < p[0] < xmax - clearance and ymin + clearance < p[1] < ymax - clearance
        if not inside or not vmap.clear_around(p, clearance) or not vmap.line_free(home, p):
            continue
        if accept(p):
            return p
    raise ConfigError(
        f"no free start found in {attempts} candidates within {radius:g} m of the home {home.round(2).tolist()} "
        f"(lidar map of {len(vmap)} voxels, clearance {clearance:g} m); put the vehicle's spawn (PlayerStart) "
        "in the open, or change start_radius / start_clearance / home"
    )


@dataclass(frozen=True)
class Survey:
    """What the env knows of the map: its frame, the home (3,) world m, the home's lidar map,
    the flyable ``bounds`` (xmin, xmax, ymin, ymax) m and the tallest obstacle, m."""

    frame: NedFrame
    home: NDArray[np.float64]
    home_map: HomeMap
    bounds: tuple[float, float, float, float]
    max_obstacle_height: float


def wait_for_lidar(vehicle: AirSimVehicle, config: AirSimConfig) -> NDArray[np.float64]:
    """Vehicle-frame NED hits of the first non-empty sweep, hovering up to ``lidar_wait_s``."""
    for _ in range(max(1, math.ceil(config.lidar_wait_s / CONTROL_DT))):
        points = vehicle.lidar_ned()
        if points.shape[0]:
            return points
        vehicle.hover(CONTROL_DT)
    raise ConfigError(f"lidar {config.lidar!r} at {config.address} returned no points in "
                      f"{config.lidar_wait_s:g} s of simulated time; check its Enabled, Range and LimitPoints settings")


def survey(vehicle: AirSimVehicle, config: AirSimConfig) -> Survey:
    """Find the ground (unless ``ground_z`` is given: from a sweep ``SURVEY_HEIGHT`` above the
    spawn), then sweep the home's lidar map from the middle start height. Sets ``vehicle.frame``."""
    vehicle.teleport_ned(np.array([0.0, 0.0, -SURVEY_HEIGHT]), 0.0)
    points = wait_for_lidar(vehicle, config)
    if config.ground_z is None:
        ground = estimate_ground_ned_z(points, vehicle.kinematics()["position"])
        if ground is None:
            raise ConfigError(f"the lidar {config.lidar!r} sees no ground below the vehicle's spawn; give "
                              "ground_z= (the NED z of the ground below the spawn, m)")
        vehicle.frame = NedFrame(ground, vehicle.settings.vehicle_origin)
    hx, hy = config.home if config.home is not None else (0.0, 0.0)
    home = np.array([hx, hy, 0.5 * sum(config.start_height)])
    vehicle.teleport(home, 0.0)
    scan = vehicle.lidar_world()
    home_map = HomeMap(scan)
    reach = vehicle.settings.lidar.range_m
    bounds = config.bounds or (hx - reach, hx + reach, hy - reach, hy + reach)
    top = float(scan[:, 2].max()) if scan.size else 1.0
    return Survey(frame=vehicle.frame, home=home, home_map=home_map, bounds=tuple(bounds),  # type: ignore[arg-type]
                  max_obstacle_height=float(config.max_obstacle_height or max(1.0, top)))
