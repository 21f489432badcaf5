"""Simulated lidar: one `mujoco.mj_multiRay` sweep from the drone, returning world-frame hit points.

Rays hit only geom groups 0 (ground) and 3 (hidden collision/ray primitives) and never the drone
body. The sensor is level (it turns with the drone's heading, not its roll and pitch). Weather never
touches it.
"""

from __future__ import annotations

import itertools
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from causalnav.errors import ConfigError
from causalnav.sim.contract import LIDAR_RANGE_M
from causalnav.sim.raycast import SUPPORTED_TYPES, GridRaycaster

LIDAR_BACKENDS = ("grid", "mujoco")


@dataclass(frozen=True)
class LidarConfig:
    """Lidar geometry.

    Attributes:
        channels: number of elevation rings.
        azimuth_steps: rays per ring, spread evenly over 360 degrees.
        vertical_fov_deg: (lowest, highest) elevation in degrees.
        max_range: range in m; farther surfaces are misses.
        offset_z: sensor height above the drone's centre in m.
        backend: "grid" casts only the (ray, primitive) pairs inside each primitive's angular box
            (`causalnav.sim.raycast`, several times faster in big worlds); "mujoco" uses
            `mj_multiRay` on the whole model. Both give the same distances (to rounding).
        threads: worker threads of the "mujoco" backend (`mj_multiRay` releases the GIL);
            0 = min(2, CPU count). Results do not depend on it.
    """

    channels: int = 16
    azimuth_steps: int = 360
    vertical_fov_deg: tuple[float, float] = (-30.0, 30.0)
    max_range: float = LIDAR_RANGE_M
    offset_z: float = 0.1
    backend: str = "grid"
    threads: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.channels, int) or self.channels < 1:
            raise ConfigError(f"LidarConfig.channels={self.channels!r} must be a positive integer")
        if not isinstance(self.azimuth_steps, int) or self.azimuth_steps < 1:
            raise ConfigError(f"LidarConfig.azimuth_steps={self.azimuth_steps!r} must be a positive integer")
        lo, hi = self.vertical_fov_deg
        if not -90.0 <= lo <= hi <= 90.0:
            raise ConfigError(
                f"LidarConfig.vertical_fov_deg={self.vertical_fov_deg!r} must be (low, high) with -90 <= low <= high <= 90"
            )
        if self.channels > 1 and lo == hi:
            raise ConfigError(f"LidarConfig.vertical_fov_deg={self.vertical_fov_deg!r} needs low < high for {self.channels} channels")
        if self.backend not in LIDAR_BACKENDS:
            raise ConfigError(f"LidarConfig.backend={self.backend!r}; allowed: {', '.join(LIDAR_BACKENDS)}")
        if not isinstance(self.threads, int) or not 0 <= self.threads <= 64:
            raise ConfigError(f"LidarConfig.threads={self.threads!r} must be an integer in [0, 64] (0 = auto)")
        if not (math.isfinite(self.max_range) and self.max_range > 0):
            raise ConfigError(f"LidarConfig.max_range={self.max_range!r} must be a positive number of metres")

    @property
    def n_rays(self) -> int:
        """Rays per sweep."""
        return self.channels * self.azimuth_steps

    def elevations(self) -> np.ndarray:
        """Ring elevations (channels,) in rad, evenly spaced over the vertical field of view."""
        lo, hi = np.deg2rad(self.vertical_fov_deg)
        return np.linspace(lo, hi, self.channels) if self.channels > 1 else np.array([0.5 * (lo + hi)])

    def directions(self) -> np.ndarray:
        """Unit ray directions (channels * azimuth_steps, 3) in the level sensor frame (x forward, z up).

        Ring-major: ray `c * azimuth_steps + a` has elevation `elevations()[c]` and azimuth
        `a * 360 / azimuth_steps` degrees from the heading.
        """
        elev = self.elevations()
        azim = np.arange(self.azimuth_steps) * (2.0 * np.pi / self.azimuth_steps)
        e, a = np.meshgrid(elev, azim, indexing="ij")
        return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)


#: `mj_multiRay` group mask: ground (0) and hidden primitives (3) only.
LIDAR_GEOMGROUP = np.array([1, 0, 0, 1, 0, 0], np.uint8)


class Lidar:
    """One sweep = `config.n_rays` rays from the drone; buffers are reused between sweeps."""

    def __init__(self, model: mujoco.MjModel, config: LidarConfig, exclude_body: int) -> None:
        self.model = model
        self.config = config
        self.exclude_body = int(exclude_body)
        self._local = config.directions()
        self._vec = np.empty_like(self._local)
        self._geomid = np.zeros(config.n_rays, np.int32)
        self._dist = np.zeros(config.n_rays, np.float64)
        self._grid: GridRaycaster | None = None
        self._grid_ready = config.backend != "grid"
        n_threads = config.threads or min(2, os.cpu_count() or 1)
        if config.backend == "grid":
            n_threads = 1
        n_threads = max(1, min(n_threads, config.n_rays // 256 or 1))
        bounds = np.linspace(0, config.n_rays, n_threads + 1).astype(int)
        self._chunks = [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self._pool = ThreadPoolExecutor(n_threads, thread_name_prefix="lidar") if n_threads > 1 else None
        self._thread_data: list[mujoco.MjData] = []

    def origin(self, data: mujoco.MjData) -> np.ndarray:
        """Sensor position (3,) in world m."""
        pos = data.xpos[self.exclude_body].copy()
        pos[2] += self.config.offset_z
        return pos

    def world_directions(self, yaw: float) -> np.ndarray:
        """Ray directions (n_rays, 3) in the world frame for heading `yaw` (rad)."""
        c, s = math.cos(yaw), math.sin(yaw)
        loc = self._local
        self._vec[:, 0] = c * loc[:, 0] - s * loc[:, 1]
        self._vec[:, 1] = s * loc[:, 0] + c * loc[:, 1]
        self._vec[:, 2] = loc[:, 2]
        return self._vec

    def distances(self, data: mujoco.MjData, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """Cast the sweep; return (distance (n_rays,) m with -1 for misses, geom id (n_rays,) with -1)."""
        origin = self.origin(data)
        vec = self.world_directions(yaw)
        grid = self._grid_caster(data)
        if grid is not None:
            dist, gid = grid.cast(origin, vec, yaw, self.config.max_range)
            self._dist[:] = dist
            self._geomid[:] = gid
            return self._dist, self._geomid

        def cast(chunk: tuple[int, int], d: mujoco.MjData) -> None:
            a, b = chunk
            mujoco.mj_multiRay(self.model, d, origin, vec[a:b].reshape(-1), LIDAR_GEOMGROUP, 1,
                               self.exclude_body, self._geomid[a:b], self._dist[a:b], None, b - a,
                               self.config.max_range)

        if self._pool is None:
            cast(self._chunks[0], data)
        else:
            # mj_multiRay takes its scratch memory from the MjData's stack: two threads on one
            # MjData overwrite each other's (and crash). Each thread casts on its own MjData,
            # holding this state's geom poses, which is all the rays read of it.
            if len(self._thread_data) != len(self._chunks):
                self._thread_data = [mujoco.MjData(self.model) for _ in self._chunks]
            for d in self._thread_data:
                d.geom_xpos[:] = data.geom_xpos
                d.geom_xmat[:] = data.geom_xmat
            list(self._pool.map(cast, self._chunks, self._thread_data))
        far = self._dist > self.config.max_range  # planes are not culled by the cutoff
        self._dist[far] = -1.0
        self._geomid[far] = -1
        return self._dist, self._geomid

    def _grid_caster(self, data: mujoco.MjData) -> GridRaycaster | None:
        """The grid caster over the static ground and hidden primitives (None: use mj_multiRay)."""
        if not self._grid_ready:
            self._grid_ready = True
            m = self.model
            ids = np.nonzero(LIDAR_GEOMGROUP[np.clip(m.geom_group, 0, 5)].astype(bool))[0]
            ids = ids[m.geom_bodyid[ids] != self.exclude_body]
            static = bool(np.all(m.geom_bodyid[ids] == 0))
            supported = set(m.geom_type[ids].tolist()) <= SUPPORTED_TYPES
            if static and supported:  # anything that moves or is a mesh goes through mj_multiRay
                self._grid = GridRaycaster(m, data, ids, self.config.elevations(), self.config.azimuth_steps)
        return self._grid

    def close(self) -> None:
        """Stop the worker threads (idempotent)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        self._pool = None

    def scan(self, data: mujoco.MjData, yaw: float) -> np.ndarray:
        """World-frame hit points (M, 3) in m of one sweep, misses dropped (M <= n_rays)."""
        dist, _ = self.distances(data, yaw)
        hit = dist >= 0.0
        return self.origin(data) + self._vec[hit] * dist[hit, None]
