"""`chase`: follow a red cube that rides the pure-pursuit look-ahead point of a random path
(paper: "Chase Task")."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.planning.pursuit import PurePursuit, PursuitConfig
from causalnav.planning.spline import SplinePath
from causalnav.planning.voxel_map import MapConfig, VoxelMap
from causalnav.sim.contract import check_marker_size
from causalnav.tasks.base import (
    NavTask,
    check_positive,
    check_range,
    clear_of_lidar,
)
from causalnav.tasks.protocol import register_task
from causalnav.tasks.rollout import NO_PATH

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv

TARGET = 0
#: the path counts as followed up to a point while the drone is within this distance of it, m
FOLLOW_RADIUS_M = 2.0
_MOVES = np.array(
    [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)],
    dtype=np.float64,
)  # (26, 3) voxel steps


@dataclass(frozen=True)
class ChaseConfig:
    """The random path and the moving cube.

    Attributes:
        length: path length drawn per episode, (low, high) m (paper: 20-30 m).
        min_voxels: a walk that gets stuck before this many voxels is discarded (paper: 20).
        attempts: random walks tried before the placement fails (paper: never more than 10).
        momentum: how strongly each step keeps the previous direction (von Mises-like
            concentration on the cosine between successive steps, >= 0).
        height: heights above the ground the walk may use, (low, high) m (voxel centres 2-3 m
            with 1 m voxels: below most crowns, above the inflated undergrowth).
        knot_every: every n-th voxel of the walk becomes a spline knot (more of them when
            that spline clips an occupied voxel).
        lookahead: distance of the cube ahead of the drone's nearest path point, m.
        clearance: walk voxels are at least this many voxels from any lidar voxel horizontally
            (vertically: the map's inflation), so that obstacles seen later rarely land on the
            fixed path; the spline is checked with the map's own inflation.
        success_radius: the task succeeds when the drone is this close to the path's end, m.
        target_size: edge of the red cube, m (None: the env's own; the paper's voxel: 1.0).
        map: the lidar voxel cache the walk is checked against.
    """

    length: tuple[float, float] = (20.0, 30.0)
    min_voxels: int = 20
    attempts: int = 10
    momentum: float = 4.0
    height: tuple[float, float] = (1.5, 3.4)
    knot_every: int = 3
    lookahead: float = 3.0
    clearance: int = 2
    success_radius: float = 1.5
    map: MapConfig = field(default_factory=MapConfig)
    target_size: float | None = None

    def __post_init__(self) -> None:
        if self.target_size is not None:
            check_marker_size(self.target_size, f"target size {self.target_size!r}", " (the paper's voxel: 1.0)")
        check_range(self, "length")
        check_range(self, "height")
        check_positive(self, "min_voxels", "attempts", "knot_every", "lookahead", "success_radius")
        if isinstance(self.clearance, bool) or not isinstance(self.clearance, int) or self.clearance < 0:
            raise ConfigError(f"ChaseConfig.clearance={self.clearance!r} must be an integer >= 0 (voxels)")
        if self.momentum < 0:
            raise ConfigError(f"ChaseConfig.momentum={self.momentum!r} must be >= 0")


def random_walk(
    vmap: VoxelMap,
    start: NDArray[np.float64],
    heading: float,
    length: float,
    rng: np.random.Generator,
    config: ChaseConfig,
    bounds: tuple[float, float, float, float],
    clearance: int | None = None,
) -> NDArray[np.float64] | None:
    """A walk with momentum over free, unvisited voxels from the drone's voxel, first stepping
    along ``heading`` (rad), until its polyline reaches ``length`` m. Returns the voxel centres
    ``(P, 3)`` m, or None when it gets stuck before ``config.min_voxels`` voxels and the
    shortest allowed length. ``clearance`` overrides ``config.clearance``."""
    clear = config.clearance if clearance is None else clearance
    vs = vmap.voxel_size
    cur = np.rint(start / vs) * vs
    cur[2] = np.clip(cur[2], config.height[0], config.height[1])
    walk = [cur.copy()]
    visited = {tuple(np.rint(cur / vs).astype(int))}
    direction = np.array([np.cos(heading), np.sin(heading), 0.0])
    travelled = 0.0
    xmin, xmax, ymin, ymax = bounds
    while travelled < length:
        nxt = cur + _MOVES * vs
        unit = _MOVES / np.linalg.norm(_MOVES, axis=1, keepdims=True)
        cos = unit @ direction
        ok = (cos > 0.0) & (nxt[:, 2] >= config.height[0]) & (nxt[:, 2] <= config.height[1])
        ok &= (nxt[:, 0] > xmin) & (nxt[:, 0] < xmax) & (nxt[:, 1] > ymin) & (nxt[:, 1] < ymax)
        keys = np.rint(nxt / vs).astype(int)
        ok &= np.array([tuple(k) not in visited for k in keys])
        if ok.any():
            ok[ok] = clear_of_lidar(vmap, nxt[ok], clear)
        if not ok.any():
            long_enough = len(walk) >= config.min_voxels and travelled >= config.length[0]
            return np.array(walk) if long_enough else None
        weight = np.where(ok, np.exp(config.momentum * (cos - 1.0)), 0.0)
        pick = int(rng.choice(len(weight), p=weight / weight.sum()))
        step = nxt[pick] - cur
        travelled += float(np.linalg.norm(step))
        direction = 0.7 * direction + 0.3 * step / np.linalg.norm(step)
        direction /= np.linalg.norm(direction)
        cur = nxt[pick]
        visited.add(tuple(keys[pick]))
        walk.append(cur.copy())
    return np.array(walk) if len(walk) >= config.min_voxels else None


@register_task("chase")
class ChaseTask(NavTask):
    """The cube rides the pure-pursuit look-ahead point (``lookahead`` m ahead of the drone's
    nearest point) of a 20-30 m spline from a random walk with momentum over free, unvisited
    voxels of the initial lidar map (the first attempt starts along the camera's heading, later
    ones turn ever wider); the path is fixed for the episode (:attr:`route`). Success:
    the drone within ``success_radius`` of the path's end. Phase is always 0.
    ``info["path_fraction"]``: the share of the route's length followed, the furthest pursuit
    progress reached while within :data:`FOLLOW_RADIUS_M` of the path, over its length (1.0 at
    success)."""

    name = "chase"

    def __init__(self, config: ChaseConfig | None = None) -> None:
        super().__init__(config or ChaseConfig())
        self.pursuit: PurePursuit | None = None
        self.attempts_used = 0
        self.followed = 0.0  # m of the route followed (see the class docstring)

    def place(self, env: FlightEnv, rng: np.random.Generator) -> None:
        cfg: ChaseConfig = self.config
        start = np.asarray(env.position, dtype=np.float64)
        self.followed = 0.0
        for attempt in range(1, cfg.attempts + 1):
            length = float(rng.uniform(*cfg.length))
            # first along the camera's heading, then ever wider to the sides; the later half of
            # the attempts with only the map's inflation as clearance
            heading = float(env.yaw) + (attempt > 1) * float(rng.uniform(-1, 1)) * min(np.pi, 0.4 * attempt)
            clearance = cfg.clearance if attempt <= cfg.attempts // 2 else self.placement_map.inflation
            walk = random_walk(self.placement_map, start, heading, length, rng, cfg, env.bounds,
                               clearance)
            if walk is None:
                continue
            path = self.fit(start, walk)
            if path is None:
                continue
            self.attempts_used = attempt
            self.route = path
            break
        if self.route is None:
            self.failure = NO_PATH
            self.attempts_used = cfg.attempts
            return
        pursuit_cfg = PursuitConfig(min_lookahead=cfg.lookahead, lookahead_time=1e-9, speed=1.0,
                                    min_speed=1.0)
        self.pursuit = PurePursuit(pursuit_cfg)
        self.pursuit.set_path(self.route, start)
        if cfg.target_size is not None:
            env.set_marker_size(TARGET, cfg.target_size)
        self._move_cube(env)

    def fit(self, start: NDArray[np.float64], walk: NDArray[np.float64]) -> SplinePath | None:
        """The spline through every ``knot_every``-th voxel of the walk, or through more of them
        when that one clips an occupied voxel of the map; None when all do."""
        for every in sorted({self.config.knot_every, 2, 1}, reverse=True):
            inner = walk[1:-1][every - 1 :: every]
            path = SplinePath(np.concatenate([[start], inner, walk[-1:]]))
            if not self.placement_map.occupied(path.samples[path.s > 1.0]).any():
                return path
        return None

    def _move_cube(self, env: FlightEnv) -> None:
        assert self.pursuit is not None
        cube = self.pursuit.lookahead_point(np.asarray(env.position, dtype=np.float64))
        env.set_marker(TARGET, cube)
        self.face = cube
        self.goal = cube

    def progress(self, env: FlightEnv) -> float:
        assert self.route is not None and self.pursuit is not None
        self._move_cube(env)
        pos = np.asarray(env.position, dtype=np.float64)
        s = self.pursuit.progress
        if np.linalg.norm(pos - self.route.at(s)) <= FOLLOW_RADIUS_M:
            self.followed = max(self.followed, s)
        if np.linalg.norm(pos - self.route.end) < self.config.success_radius:
            self.success = True
            self.followed = self.route.length
            return 1.0
        return 0.0

    def goal_distance(self, env: FlightEnv) -> float:
        """Distance (m) to the end of the route (the chase succeeds there); NaN without one."""
        if self.route is None:
            return float("nan")
        return float(np.linalg.norm(np.asarray(env.position) - self.route.end))

    def info(self) -> dict[str, Any]:
        out = super().info()
        out["path_attempts"] = self.attempts_used
        if self.route is not None:
            out["path_fraction"] = float(min(1.0, self.followed / max(self.route.length, 1e-9)))
        return out
