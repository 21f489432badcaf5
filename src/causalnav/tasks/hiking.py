"""`hiking`: reach several markers on obstacle surfaces in turn (paper: "Hiking Task")."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.planning.planner import PlannerConfig, plan_path
from causalnav.planning.voxel_map import MapConfig
from causalnav.sim.contract import check_marker_size
from causalnav.tasks.base import NavTask, check_positive, check_range
from causalnav.tasks.protocol import register_task
from causalnav.tasks.rollout import NO_BLAZES

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv

FIRST_BLAZE = 1  # marker index of the first hiking blaze (0 is the target cube, kept hidden)
#: the reachability test of a candidate blaze on the initial map (cheaper than the expert's)
_CHECK_PLANNER = PlannerConfig(max_expansions=2500, heuristic_weight=2.0)

#: accept(blaze (3,), previous stop (3,)) -> the stop (3,) the expert flies to for it, or None
Accept = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64] | None]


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
        choices: the nearest this-many valid lidar points are tried first, in a random order
            (the paper takes the nearest; a random order varies the episodes).
        max_tests: candidates tested per blaze (each test plans a path on the initial map).
        surface_offset: the blaze sits this far in front of the surface, towards the lidar, m.
        reach_radius: a blaze counts as reached within this distance of the drone, m; the
            expert plans to a free voxel within ``reach_radius - 0.6`` m of it.
        map: the lidar voxel cache the blazes are placed from.
        target_size: edge of every blaze's red cube, m (None: the env's own; the paper's voxel: 1.0).
    """

    n_markers: int = 3
    height: tuple[float, float] = (10.0, 30.0)
    min_separation: float = 10.0
    choices: int = 8
    max_tests: int = 20
    surface_offset: float = 0.3
    reach_radius: float = 3.0
    map: MapConfig = field(default_factory=MapConfig)
    target_size: float | None = None

    def __post_init__(self) -> None:
        if self.target_size is not None:
            check_marker_size(self.target_size, f"target size {self.target_size!r}", " (the paper's voxel: 1.0)")
        check_range(self, "height")
        check_positive(self, "n_markers", "min_separation", "choices", "max_tests")
        if not self.reach_radius > 1.0:
            raise ConfigError(f"HikingConfig.reach_radius={self.reach_radius!r} must exceed 1 m")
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
    accept: Accept | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Blazes ``(n, 3)`` m and their stops ``(n, 3)`` m, from lidar hit points ``scan (M, 3)``
    seen from ``origin (3,)``: each within ``heights``, at least ``min_separation`` from the
    others (the first that far from ``start`` horizontally), in the far half-space of the
    previous blaze, ``(v - p) . (b - p) > |b - p|^2`` with ``p = start``, and accepted by
    ``accept`` (which returns the stop, e.g. a reachable free voxel in front of the blaze; by
    default the blaze itself). Candidates are tried nearest first (the paper's order), the
    first ``choices`` of them in a random order. Returns None when no valid set is found."""
    pts = scan[(scan[:, 2] >= heights[0]) & (scan[:, 2] <= heights[1])]
    if pts.shape[0] == 0:
        return None
    toward = origin - pts
    toward /= np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-9)
    pts = pts + config.surface_offset * toward
    pts = pts[np.argsort(np.linalg.norm(pts - start, axis=1), kind="stable")]
    chosen: list[NDArray[np.float64]] = []
    stops: list[NDArray[np.float64]] = []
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
        head = min(config.choices, valid.size)
        order = np.concatenate([valid[:head][rng.permutation(head)], valid[head:]])
        previous = stops[-1] if stops else start
        for i in order[: config.max_tests]:
            stop = pts[i] if accept is None else accept(pts[i], previous)
            if stop is not None:
                chosen.append(pts[i])
                stops.append(np.asarray(stop, dtype=np.float64))
                break
        else:
            return None
    return np.array(chosen), np.array(stops)


@register_task("hiking")
class HikingTask(NavTask):
    """Blazes (red cubes, markers 1..n) on obstacle surfaces seen by the initial lidar sweep;
    the drone reaches each in turn. ``phase`` = index of the blaze being flown to; success when
    the last is reached. :attr:`goal` is the current blaze, to be reached within
    :attr:`goal_radius`; a candidate blaze is accepted only when the initial map has a path to
    it from the previous one's stop (the path's end). ``info["markers_reached"]``: how many
    blazes were reached so far (``n_blazes`` at success)."""

    name = "hiking"

    def __init__(self, config: HikingConfig | None = None) -> None:
        super().__init__(config or HikingConfig())
        self.blazes: NDArray[np.float64] = np.empty((0, 3))
        self.stops: NDArray[np.float64] = np.empty((0, 3))
        self.heights: tuple[float, float] = self.config.height
        self.goal_radius = self.config.reach_radius - 0.6

    def place(self, env: FlightEnv, rng: np.random.Generator) -> None:
        cfg: HikingConfig = self.config
        if env.n_markers - FIRST_BLAZE < cfg.n_markers:
            raise ConfigError(
                f"hiking needs {cfg.n_markers} blaze markers but the env has "
                f"{env.n_markers - FIRST_BLAZE}; raise MarkerConfig.n_blazes or lower n_markers"
            )
        start = np.asarray(env.position, dtype=np.float64)
        self.heights = blaze_heights(cfg, float(env.max_obstacle_height))
        found = choose_blazes(self.scan, env.lidar_origin(), start, cfg, self.heights,
                              rng, accept=self._reachable_stop)
        if found is None:
            self.failure = NO_BLAZES
            return
        self.blazes, self.stops = found
        self.n_phases = len(self.blazes)
        for i, b in enumerate(self.blazes):
            if cfg.target_size is not None:
                env.set_marker_size(FIRST_BLAZE + i, cfg.target_size)
            env.set_marker(FIRST_BLAZE + i, b)
        self.face = self.goal = self.blazes[0]

    def _reachable_stop(
        self, blaze: NDArray[np.float64], previous: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        """Where a path on the initial map from ``previous`` reaches ``blaze`` (within
        :attr:`goal_radius`), or None when there is none."""
        res = plan_path(self.placement_map, previous, blaze, _CHECK_PLANNER, goal_radius=self.goal_radius)
        return None if res.path is None else res.path.end

    def progress(self, env: FlightEnv) -> float:
        pos = np.asarray(env.position, dtype=np.float64)
        if np.linalg.norm(pos - self.blazes[self.phase]) >= self.config.reach_radius:
            return 0.0
        if self.phase + 1 >= len(self.blazes):
            self.success = True
        else:
            self.phase += 1
            self.face = self.goal = self.blazes[self.phase]
        return 1.0

    def info(self) -> dict[str, Any]:
        out = super().info()
        out["n_blazes"] = len(self.blazes)
        out["markers_reached"] = int(self.phase) + int(self.success) if len(self.blazes) else 0
        return out
