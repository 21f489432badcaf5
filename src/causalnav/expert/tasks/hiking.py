"""`hiking`: reach several markers on obstacle surfaces in turn (paper: "Hiking Task")."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.expert.planner import PlannerConfig, plan_path
from causalnav.expert.tasks.base import MapConfig, NavTask, check_positive, check_range
from causalnav.sim.tasks import register_task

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
        approach_offset: the expert flies to the free voxel (within reach of the blaze)
            nearest to a point this far out from the blaze, towards the drone, m.
        reach_radius: a blaze counts as reached within this distance of the drone, m.
        map: the lidar voxel cache the blazes are placed from.
    """

    n_markers: int = 3
    height: tuple[float, float] = (10.0, 30.0)
    min_separation: float = 10.0
    choices: int = 8
    max_tests: int = 20
    surface_offset: float = 0.3
    approach_offset: float = 2.0
    reach_radius: float = 3.0
    map: MapConfig = field(default_factory=MapConfig)

    def __post_init__(self) -> None:
        check_range(self, "height")
        check_positive(self, "n_markers", "min_separation", "choices", "max_tests", "reach_radius",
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
    the last is reached. :attr:`goal` is a free voxel within reach of the current blaze (its
    "stop"); a candidate blaze is accepted only when the initial map has a path to its stop."""

    name = "hiking"

    def __init__(self, config: HikingConfig | None = None) -> None:
        super().__init__(config or HikingConfig())
        self.blazes: NDArray[np.float64] = np.empty((0, 3))
        self.stops: NDArray[np.float64] = np.empty((0, 3))
        self.heights: tuple[float, float] = self.config.height

    def place(self, env: Any, rng: np.random.Generator) -> None:
        cfg: HikingConfig = self.config
        if env.n_markers - FIRST_BLAZE < cfg.n_markers:
            raise ConfigError(
                f"hiking needs {cfg.n_markers} blaze markers but the env has "
                f"{env.n_markers - FIRST_BLAZE}; raise MarkerConfig.n_blazes or lower n_markers"
            )
        start = np.asarray(env.position, dtype=np.float64)
        self.heights = blaze_heights(cfg, float(env.world.max_obstacle_height))
        found = choose_blazes(self.scan, env.lidar.origin(env.data), start, cfg, self.heights,
                              rng, accept=self._reachable_stop)
        if found is None:
            self.failure = "no-blazes"
            return
        self.blazes, self.stops = found
        self.n_phases = len(self.blazes)
        for i, b in enumerate(self.blazes):
            env.set_marker(FIRST_BLAZE + i, b)
        self.face = self.blazes[0]
        self.goal = self.stops[0]

    def _reachable_stop(
        self, blaze: NDArray[np.float64], previous: NDArray[np.float64]
    ) -> NDArray[np.float64] | None:
        """The stop for ``blaze`` when the initial map has a path to it from ``previous``."""
        stop = self.stop_near(blaze, previous, inflations=(None,))
        if stop is None:
            return None
        res = plan_path(self.vmap, previous, stop, _CHECK_PLANNER)
        return stop if res.reason == "ok" else None

    def stop_near(
        self,
        blaze: NDArray[np.float64],
        position: NDArray[np.float64],
        inflations: tuple[int | None, ...] = (None, 0),
    ) -> NDArray[np.float64] | None:
        """A free voxel centre (3,) m from which ``blaze`` counts as reached: within
        ``reach_radius - 0.75`` m of it, free in the inflated map (then, by ``inflations``, in
        the lidar voxels alone), nearest to the point ``approach_offset`` m out from the blaze
        towards ``position``. None when there is no such voxel."""
        cfg: HikingConfig = self.config
        b = np.asarray(blaze, dtype=np.float64)
        out = np.asarray(position, dtype=np.float64) - b
        out[2] = 0.0
        out /= max(float(np.linalg.norm(out)), 1e-9)
        prefer = b + cfg.approach_offset * out
        vs = self.vmap.voxel_size
        r = int(np.ceil(cfg.reach_radius / vs))
        g = np.arange(-r, r + 1)
        offs = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
        cells = (np.rint(b / vs) + offs) * vs
        cells = cells[np.linalg.norm(cells - b, axis=1) <= cfg.reach_radius - 0.75]
        dist = np.linalg.norm(cells - prefer, axis=1)
        cells = cells[np.lexsort((cells[:, 2], cells[:, 1], cells[:, 0], dist))]
        for inflation in inflations:
            free = ~self.vmap.occupied(cells, inflation)
            if free.any():
                return cells[int(np.argmax(free))]
        return None

    def _aim(self, position: NDArray[np.float64]) -> None:
        self.face = self.blazes[self.phase]
        stop = self.stop_near(self.blazes[self.phase], position)
        self.goal = stop if stop is not None else self.stops[self.phase]

    def retarget(self, position: NDArray[np.float64]) -> bool:
        """Move the goal to another free voxel within reach of the current blaze (the map
        grew and closed in on the old one); True when it moved."""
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
