"""`static`: navigate to a red cube on a random free voxel in view (paper: "Navigation to Static
Target")."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.planning.voxel_map import MapConfig, VoxelMap
from causalnav.sim.contract import check_marker_size
from causalnav.tasks.base import (
    NavTask,
    camera_view,
    check_positive,
    check_range,
    clear_of_lidar,
    in_frustum,
    sample_view_candidates,
)
from causalnav.tasks.protocol import register_task
from causalnav.tasks.rollout import NO_TARGET

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv

TARGET = 0  # marker index of the red cube


@dataclass(frozen=True)
class StaticConfig:
    """Target placement and success test of the static (and occlusion) task.

    Attributes:
        distance: horizontal distance of the target from the drone at the start, (low, high) m
            (the paper: less than 25 m).
        height: target height above the ground, (low, high) m; snapped to voxel centres
            (3 or 4 m with 1 m voxels: above the inflated undergrowth).
        success_radius: the task succeeds when the drone is this close to the target, m.
        frustum_margin: the target projects at least this fraction of the image side inside
            the image edges at the start.
        candidates: random voxels tried per placement.
        clearance: the target voxel is at least this many voxels from any lidar voxel
            horizontally (vertically: the map's inflation), so it rarely turns out occupied.
        near_fallback: when no candidate is found from ``distance[0]`` on (a wall close in
            front), candidates from this distance on are tried, m.
        target_size: edge of the red cube, m (the paper's voxel: 1.0), set at each placement;
            None (the default) leaves the env's own marker as it was built (0.5 m: ours). At
            64 px a 0.5 m cube 15 to 25 m away covers under 3 pixels at the start
            (``causalnav data target-pixels``); ``collect --target-size 1.0`` doubles its side.
        min_bearing_deg: the target lies at least this many degrees off the camera axis at the
            start (``collect --start-yaw-offset``: the data then holds the turns toward it); at
            most :func:`max_bearing_deg` (the target must stay inside the frustum margin).
        map: the lidar voxel cache used for placement (and by the expert).
    """

    distance: tuple[float, float] = (8.0, 24.0)
    height: tuple[float, float] = (2.6, 4.4)
    success_radius: float = 1.5
    frustum_margin: float = 0.15
    candidates: int = 600
    clearance: int = 2
    near_fallback: float = 3.0
    min_bearing_deg: float = 0.0
    target_size: float | None = None
    map: MapConfig = field(default_factory=MapConfig)

    def __post_init__(self) -> None:
        check_range(self, "distance")
        check_range(self, "height")
        check_positive(self, "success_radius", "candidates", "near_fallback")
        if isinstance(self.clearance, bool) or not isinstance(self.clearance, int) or self.clearance < 0:
            raise ConfigError(f"{type(self).__name__}.clearance={self.clearance!r} must be an integer >= 0")
        if self.target_size is not None:
            check_marker_size(self.target_size, f"target size {self.target_size!r}", " (the paper's voxel: 1.0)")
        largest = max_bearing_deg(self.frustum_margin)
        if not (isinstance(self.min_bearing_deg, int | float) and 0 <= self.min_bearing_deg < largest):
            raise ConfigError(
                f"start yaw offset {self.min_bearing_deg!r} deg would put the target out of view: "
                f"use 0 <= offset < {largest:.1f} deg (the camera's 90 deg field of view less the "
                f"frustum margin {self.frustum_margin})")


def max_bearing_deg(frustum_margin: float, hfov_deg: float = 90.0) -> float:
    """The largest bearing off the camera axis (deg) at which a target still projects inside
    the image less ``frustum_margin`` of its side on each edge (90 deg fov, margin 0.15: 35)."""
    return math.degrees(math.atan((1.0 - 2.0 * frustum_margin) * math.tan(math.radians(hfov_deg) / 2)))


def set_target_size(env: FlightEnv, config: StaticConfig) -> None:
    """Give the target cube the config's edge (None: leave the env's own)."""
    if config.target_size is not None:
        env.set_marker_size(TARGET, config.target_size)


def visible_free_targets(
    env: FlightEnv, rng: np.random.Generator, config: StaticConfig, vmap: VoxelMap
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Random free voxels ``(N, 3)`` m in front of the drone (in the camera frustum, free in
    the inflated map) and whether each has a clear line of sight from the camera ``(N,)``."""
    cand = np.empty((0, 3))
    for lo in (config.distance[0], min(config.distance[0], config.near_fallback)):
        cand = sample_view_candidates(env, rng, config.candidates, (lo, config.distance[1]),
                                      config.height, vmap)
        cand = cand[clear_of_lidar(vmap, cand, config.clearance)]
        if cand.shape[0]:
            break
    cand = cand[in_frustum(env, cand, config.frustum_margin)]
    if config.min_bearing_deg > 0:
        pos = np.asarray(env.position, dtype=np.float64)
        off = np.arctan2(cand[:, 1] - pos[1], cand[:, 0] - pos[0]) - float(env.yaw)
        off = (off + math.pi) % (2 * math.pi) - math.pi
        cand = cand[np.abs(off) >= math.radians(config.min_bearing_deg)]
    cam, _ = camera_view(env)
    # the line of sight starts a voxel out from the camera: a wall right beside the drone may
    # share the camera's voxel without hiding anything in front
    ahead = cand - cam
    start = cam + ahead / np.maximum(np.linalg.norm(ahead, axis=1, keepdims=True), 1e-9) * vmap.voxel_size
    sight = np.array([vmap.segment_free(a, c, inflation=0) for a, c in zip(start, cand, strict=True)],
                     dtype=bool)
    return cand, sight


@register_task("static")
class StaticTask(NavTask):
    """Red cube on a random free voxel < 25 m away, in the camera frustum, with a clear line of
    sight through the lidar map; success within ``success_radius`` of it. Phase is always 0."""

    name = "static"
    keep_visible = True

    def __init__(self, config: StaticConfig | None = None) -> None:
        super().__init__(config or StaticConfig())
        self.target: NDArray[np.float64] | None = None

    def choose(self, env: FlightEnv, candidates: NDArray[np.float64], sight: NDArray[np.bool_]) -> int | None:
        """Index of the candidate to use (first one in sight), or None."""
        hits = np.flatnonzero(sight)
        return int(hits[0]) if hits.size else None

    def place(self, env: FlightEnv, rng: np.random.Generator) -> None:
        set_target_size(env, self.config)
        cand, sight = visible_free_targets(env, rng, self.config, self.placement_map)
        pick = self.choose(env, cand, sight)
        if pick is None:
            self.failure = NO_TARGET
            self.target = None
            return
        self.target = cand[pick].copy()
        env.set_marker(TARGET, self.target)
        self.goal = self.target
        self.face = self.target

    def progress(self, env: FlightEnv) -> float:
        assert self.target is not None
        if np.linalg.norm(np.asarray(env.position) - self.target) < self.config.success_radius:
            self.success = True
            return 1.0
        return 0.0
