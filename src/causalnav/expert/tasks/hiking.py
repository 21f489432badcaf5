"""`hiking`: reach several markers on obstacle surfaces in turn (paper: "Hiking Task")."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.expert.tasks.base import MapConfig, NavTask, check_positive, check_range
from causalnav.sim.tasks import register_task

FIRST_BLAZE = 1  # marker index of the first hiking blaze (0 is the target cube, kept hidden)


@dataclass(frozen=True)
class HikingConfig:
    """Blaze placement (the paper's GetBlazes) and the reach test.

    Attributes:
        n_markers: blazes per episode (the env must have at least this many blaze markers).
        height: blaze height above the ground, (low, high) m (paper: 10-30 m). When the world's
            obstacles are lower, both ends are scaled by ``0.9 * max_obstacle_height / high``
            (see :func:`blaze_heights`).
        min_separation: blazes are at least this far from each other (and the first from the
            start, horizontally), m (paper: 10 m).
        choices: each blaze is drawn at random among this many nearest valid lidar points (the
            paper takes the nearest; drawing among a few varies the episodes).
        surface_offset: the blaze sits this far in front of the surface, towards the lidar, m.
        approach_offset: the expert flies to the free voxel nearest to a point this far out
            from the blaze (towards the start), m.
        reach_radius: a blaze counts as reached within this distance of the drone, m.
        map: the lidar voxel cache the blazes are placed from.
    """

    n_markers: int = 3
    height: tuple[float, float] = (10.0, 30.0)
    min_separation: float = 10.0
    choices: int = 8
    surface_offset: float = 0.3
    approach_offset: float = 2.0
    reach_radius: float = 3.0
    map: MapConfig = field(default_factory=MapConfig)

    def __post_init__(self) -> None:
        check_range(self, "height")
        check_positive(self, "n_markers", "min_separation", "choices", "reach_radius",
                       "approach_offset")
        if self.surface_offset < 0:
            raise ConfigError(f"HikingConfig.surface_offset={self.surface_offset!r} must be >= 0 m")


def blaze_heights(config: HikingConfig, max_obstacle_height: float) -> tuple[float, float]:
    """The (low, high) blaze heights in m for a world whose obstacles reach
    ``max_obstacle_height`` m: the configured range, scaled down when the obstacles are lower
    than ``high / 0.9``."""
    lo, hi = config.height
    scale = min(1.0, 0.9 * max_obstacle_height / hi) if hi > 0 else 1.0
    return lo * scale, hi * scale


def choose_blazes(
    scan: NDArray[np.float64],
    origin: NDArray[np.float64],
    start: NDArray[np.float64],
    config: HikingConfig,
    heights: tuple[float, float],
    rng: np.random.Generator,
) -> NDArray[np.float64] | None:
    """Blaze positions ``(n, 3)`` m from lidar hit points ``scan (M, 3)`` seen from ``origin``
    (3,): each within ``heights``, at least ``min_separation`` from the others, and in the far
    half-space of the previous blaze, ``(v - p) . (b - p) > |b - p|^2`` with ``p = start``.
    Returns None when no valid set exists."""
    pts = scan[(scan[:, 2] >= heights[0]) & (scan[:, 2] <= heights[1])]
    if pts.shape[0] == 0:
        return None
    pts = pts[np.argsort(np.linalg.norm(pts - start, axis=1), kind="stable")]
    chosen: list[NDArray[np.float64]] = []
    for _ in range(config.n_markers):
        ok = np.ones(pts.shape[0], dtype=bool)
        if chosen:
            b = chosen[-1]
            ok &= (pts - start) @ (b - start) > float((b - start) @ (b - start))
            for c in chosen:
                ok &= np.linalg.norm(pts - c, axis=1) >= config.min_separation
        else:
            ok &= np.linalg.norm((pts - start)[:, :2], axis=1) >= config.min_separation
        valid = np.flatnonzero(ok)
        if valid.size == 0:
            return None
        pick = valid[int(rng.integers(min(config.choices, valid.size)))]
        chosen.append(pts[pick])
    out = np.array(chosen)
    toward = origin - out
    toward /= np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-9)
    return out + config.surface_offset * toward


@register_task("hiking")
class HikingTask(NavTask):
    """Blazes (red cubes, markers 1..n) on obstacle surfaces seen by the initial lidar sweep;
    the drone reaches each in turn. ``phase`` = index of the blaze being flown to; success when
    the last is reached. :attr:`goal` is a free voxel just in front of the current blaze."""

    name = "hiking"

    def __init__(self, config: HikingConfig | None = None) -> None:
        super().__init__(config or HikingConfig())
        self.blazes: NDArray[np.float64] = np.empty((0, 3))
        self.heights: tuple[float, float] = self.config.height
        self._start = np.zeros(3)

    def place(self, env: Any, rng: np.random.Generator) -> None:
        cfg: HikingConfig = self.config
        if env.n_markers - FIRST_BLAZE < cfg.n_markers:
            raise ConfigError(
                f"hiking needs {cfg.n_markers} blaze markers but the env has "
                f"{env.n_markers - FIRST_BLAZE}; raise MarkerConfig.n_blazes or lower n_markers"
            )
        self._start = np.asarray(env.position, dtype=np.float64)
        self.heights = blaze_heights(cfg, float(env.world.max_obstacle_height))
        blazes = choose_blazes(self.scan, env.lidar.origin(env.data), self._start, cfg,
                               self.heights, rng)
        if blazes is None:
            self.failure = "no-blazes"
            return
        self.blazes = blazes
        self.n_phases = len(blazes)
        for i, b in enumerate(blazes):
            env.set_marker(FIRST_BLAZE + i, b)
        self._aim()

    def approach_point(self, index: int, position: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """A free voxel centre (3,) m in front of blaze ``index``, on the side of ``position``."""
        b = self.blazes[index]
        out = np.asarray(position, dtype=np.float64) - b
        out[2] = 0.0
        out /= max(float(np.linalg.norm(out)), 1e-9)
        return self.vmap.nearest_free(b + self.config.approach_offset * out, max_radius=3.0)

    def _aim(self, position: NDArray[np.float64] | None = None) -> None:
        pos = self._start if position is None else position
        self.face = self.blazes[self.phase]
        goal = self.approach_point(self.phase, pos)
        self.goal = goal if goal is not None else self.blazes[self.phase]

    def retarget(self, position: NDArray[np.float64]) -> bool:
        """Move the goal to another free voxel in front of the current blaze (the map grew)."""
        old = self.goal
        self._aim(np.asarray(position, dtype=np.float64))
        return old is None or not np.array_equal(old, self.goal)

    def progress(self, env: Any) -> float:
        pos = np.asarray(env.position, dtype=np.float64)
        if np.linalg.norm(pos - self.blazes[self.phase]) >= self.config.reach_radius:
            return 0.0
        if self.phase + 1 >= len(self.blazes):
            self.success = True
        else:
            self.phase += 1
            self._aim(pos)
        return 1.0

    def info(self) -> dict[str, Any]:
        out = super().info()
        out["n_blazes"] = len(self.blazes)
        return out
