"""Best-first search over the free voxels of the lidar map, smoothed into a spline.

The search is A* (``heuristic_weight=1``) or a greedier best-first search (weight > 1) on a dense
box of the :class:`~causalnav.planning.voxel_map.VoxelMap` around start and goal: 26-connected,
Euclidean step costs and heuristic, no corner cutting (a diagonal move needs the face/edge
neighbours it passes to be free), expansions bounded. Optionally, voxels from which the goal is
hidden (line of sight through the lidar voxels, not inflated) or outside the camera's vertical
field of view are skipped, so the target stays in view while flying the path.

The voxel path is shortened by string pulling (keeping segments that stay in free voxels),
interpolated by a cubic spline over arc length, and the spline is checked against the same map;
if it clips an occupied voxel, the planner falls back to the spline through every voxel of the
path, then to the straight segments between them (which are free by construction). So a
returned path never passes through an occupied voxel, except inside the start and goal voxels
(and, when the inflation has closed in on the drone, the lidar-free voxels next to it that let it
out).
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from causalnav.errors import ConfigError
from causalnav.planning.spline import SplinePath
from causalnav.planning.voxel_map import DenseGrid, VoxelMap

#: reasons a plan can fail
TARGET_OCCUPIED = "target-occupied"
UNREACHABLE = "unreachable"


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of :func:`plan_path`.

    Attributes:
        max_expansions: bound on voxels expanded before giving up (``unreachable``).
        heuristic_weight: 1.0 = A* (shortest), larger = greedier best-first (faster).
        margin: metres added around the start/goal box on each horizontal side.
        z_min: lowest voxel centre the path may use, m (keeps it off the ground).
        z_max: highest voxel centre the path may use, m.
        z_margin: metres the box extends above the higher of start and goal.
        resolution: spacing of the spline samples used for checks and pursuit, m.
        goal_tolerance: when the goal's voxel is occupied in the inflated map (but holds no
            lidar point), the search also ends at a free voxel whose centre is within this
            distance of the goal (m); the path then ends at that voxel's centre.
        escape_radius: when the start's voxel is occupied in the inflated map, the voxels
            within this many voxels of it that hold no lidar point count as free.
    """

    max_expansions: int = 6000
    heuristic_weight: float = 1.5
    margin: float = 10.0
    z_min: float = 1.0
    z_max: float = 40.0
    z_margin: float = 4.0
    resolution: float = 0.1
    goal_tolerance: float = 1.45
    escape_radius: int = 2

    def __post_init__(self) -> None:
        if self.max_expansions < 1:
            raise ConfigError(f"max_expansions={self.max_expansions} must be >= 1")
        if self.heuristic_weight < 1.0:
            raise ConfigError(
                f"heuristic_weight={self.heuristic_weight} must be >= 1 (1 = A*, more = greedier)"
            )
        if self.margin < 0 or self.z_margin < 0:
            raise ConfigError(f"margin={self.margin}, z_margin={self.z_margin} must be >= 0 m")
        if not self.z_min < self.z_max:
            raise ConfigError(f"z_min={self.z_min} must be below z_max={self.z_max} (m)")
        if self.resolution <= 0:
            raise ConfigError(f"resolution={self.resolution} must be > 0 m")
        if isinstance(self.escape_radius, bool) or not isinstance(self.escape_radius, int) or self.escape_radius < 0:
            raise ConfigError(f"escape_radius={self.escape_radius!r} must be an integer >= 0 (voxels)")
        if self.goal_tolerance < 0:
            raise ConfigError(f"goal_tolerance={self.goal_tolerance} must be >= 0 m")

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class Visibility:
    """Keep the goal in view along the path: line of sight through the lidar voxels and, when
    ``vfov_deg`` is set, the goal within half that angle of the horizontal (the camera looks
    level, yaw facing the goal). Voxels within ``exempt_radius`` m of the goal are exempt."""

    vfov_deg: float | None = None
    exempt_radius: float = 2.5


@dataclass(frozen=True)
class PlanResult:
    """Outcome of :func:`plan_path`: ``path`` is None unless ``reason == "ok"``."""

    path: SplinePath | None
    reason: str
    expansions: int
    voxels: NDArray[np.float64]  # (P, 3) voxel centres of the search path, m (empty on failure)


_OFFSETS = np.array(
    [o for o in itertools.product((-1, 0, 1), repeat=3) if any(o)], dtype=np.int64
)  # (26, 3)
_STEP_COST = np.linalg.norm(_OFFSETS, axis=1)


def _sub_offsets() -> NDArray[np.int64]:
    """(26, 7, 3): for each move, the moves along every non-empty subset of its axes (padded)."""
    out = np.zeros((26, 7, 3), dtype=np.int64)
    for i, off in enumerate(_OFFSETS):
        axes = np.flatnonzero(off)
        subs = []
        for r in range(1, len(axes) + 1):
            for comb in itertools.combinations(axes, r):
                sub = np.zeros(3, dtype=np.int64)
                sub[list(comb)] = off[list(comb)]
                subs.append(sub)
        subs += [off] * (7 - len(subs))
        out[i] = np.array(subs)
    return out


_SUBS = _sub_offsets()


class _Box:
    """The padded search box: free cells (inflated map), raw cells (for line of sight)."""

    def __init__(self, vmap: VoxelMap, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
        vs = vmap.voxel_size
        self.grid: DenseGrid = vmap.dense(lo - vs, hi + vs)  # one-voxel border, blocked
        self.raw = vmap.dense(lo - vs, hi + vs, inflation=0).occupied
        shape = np.array(self.grid.occupied.shape)
        self.shape = shape
        self.strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
        free = ~self.grid.occupied
        free[[0, -1], :, :] = False
        free[:, [0, -1], :] = False
        free[:, :, [0, -1]] = False
        self.free = free.reshape(-1)
        self.moves = _OFFSETS @ self.strides  # (26,)
        self.sub_moves = _SUBS @ self.strides  # (26, 7)

    def flat(self, idx: NDArray[np.int64]) -> NDArray[np.int64]:
        return idx @ self.strides

    def unflat(self, flat: NDArray[np.int64]) -> NDArray[np.int64]:
        return np.stack(np.unravel_index(flat, tuple(self.shape)), axis=-1).astype(np.int64)

    def segment_free(self, a: NDArray[np.float64], b: NDArray[np.float64], skip: set[int]) -> bool:
        """Segment a->b (grid coordinates) through free cells only (cells in ``skip`` allowed)."""
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / 0.25)) + 1)
        pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
        cells = self.flat(np.rint(pts).astype(np.int64))
        ok = self.free[cells]
        if not ok.all() and skip:
            ok |= np.isin(cells, list(skip))
        return bool(ok.all())


def plan_path(
    vmap: VoxelMap,
    start: ArrayLike,
    goal: ArrayLike,
    config: PlannerConfig | None = None,
    visibility: Visibility | None = None,
    goal_radius: float | None = None,
) -> PlanResult:
    """Plan from ``start (3,)`` to ``goal (3,)`` (world frame, m) through free voxels of ``vmap``.

    Returns ``PlanResult(reason="target-occupied")`` when a lidar voxel holds the goal, and
    ``"unreachable"`` when the search exhausts the box or ``max_expansions``. With
    ``goal_radius`` (m) the goal may lie on an obstacle (a marker on a surface): the search ends
    at the first free voxel whose centre is within ``goal_radius`` of it, and the path ends there.
    """
    cfg = config or PlannerConfig()
    p0 = np.asarray(start, dtype=np.float64).reshape(3)
    p1 = np.asarray(goal, dtype=np.float64).reshape(3)
    empty = np.empty((0, 3))
    if goal_radius is None and vmap.occupied(p1[None], inflation=0)[0]:
        return PlanResult(None, TARGET_OCCUPIED, 0, empty)
    lo = np.minimum(p0, p1) - cfg.margin
    hi = np.maximum(p0, p1) + cfg.margin
    lo[2] = cfg.z_min
    hi[2] = max(cfg.z_min, min(cfg.z_max, max(p0[2], p1[2]) + cfg.z_margin))
    box = _Box(vmap, lo, hi)
    vs = vmap.voxel_size
    g0 = np.clip(box.grid.index_of(p0[None])[0], 1, box.shape - 2)
    g1 = np.clip(box.grid.index_of(p1[None])[0], 1, box.shape - 2)
    s_flat, t_flat = int(box.flat(g0)), int(box.flat(g1))
    goal_blocked = not box.free[t_flat]
    if not box.free[s_flat]:  # the inflation closed in on the drone: let it out through
        _free_escape(box, g0, cfg.escape_radius)  # the voxels around it with no lidar point
    box.free[s_flat] = True
    goal_grid = p1 / vs - box.grid.origin
    if goal_radius is not None:
        goal_cells = _goal_region(box, g1, goal_grid, goal_radius / vs)
        if goal_blocked:
            goal_cells.discard(t_flat)
        if not goal_cells:  # the inflation closed the goal in: use voxels free of lidar points
            goal_cells = _goal_region(box, g1, goal_grid, goal_radius / vs, box.raw.reshape(-1))
            goal_cells.discard(t_flat)
            box.free[list(goal_cells)] = True
        if not goal_cells:
            return PlanResult(None, UNREACHABLE, 0, empty)
    else:
        box.free[t_flat] = True
        goal_cells = {t_flat}
        if goal_blocked:
            goal_cells |= _goal_region(box, g1, goal_grid, cfg.goal_tolerance / vs)
    visible = _visibility_mask(box, goal_grid, visibility, vs) if visibility else None

    n_cells = box.free.shape[0]
    coords = np.indices(tuple(box.shape)).reshape(3, -1).T
    h_all = np.linalg.norm(coords - g1, axis=1) * (vs * cfg.heuristic_weight)
    g_cost = np.full(n_cells, np.inf)
    parent = np.full(n_cells, -1, dtype=np.int64)
    closed = np.zeros(n_cells, dtype=bool)
    g_cost[s_flat] = 0.0
    heap: list[tuple[float, int, int]] = [(0.0, 0, s_flat)]
    counter = 1
    expansions = 0
    found = False
    while heap and expansions < cfg.max_expansions:
        _, _, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        closed[cur] = True
        expansions += 1
        if cur in goal_cells:
            found = True
            break
        nbrs = cur + box.moves
        ok = box.free[cur + box.sub_moves].all(axis=1) & ~closed[nbrs]
        new_g = g_cost[cur] + _STEP_COST * vs
        ok &= new_g < g_cost[nbrs]
        if visible is not None:
            ok &= visible[nbrs]
        if not ok.any():
            continue
        cand, cand_g = nbrs[ok], new_g[ok]
        g_cost[cand] = cand_g
        parent[cand] = cur
        for f, c in zip((cand_g + h_all[cand]).tolist(), cand.tolist(), strict=True):
            heapq.heappush(heap, (f, counter, c))
            counter += 1
    if not found:
        return PlanResult(None, UNREACHABLE, expansions, empty)
    if cur != t_flat or goal_radius is not None:  # stopped at a free voxel near the goal
        p1 = box.grid.center_of(box.unflat(np.array([cur]))[0:1])[0]
        t_flat = cur
    chain = [t_flat]
    while chain[-1] != s_flat:
        chain.append(int(parent[chain[-1]]))
    cells = box.unflat(np.array(chain[::-1], dtype=np.int64))
    path = _smooth(box, cells, p0, p1, vs, cfg.resolution, {s_flat, t_flat})
    return PlanResult(path, "ok", expansions, box.grid.center_of(cells))


def _free_escape(box: _Box, g0: NDArray[np.int64], radius: int) -> None:
    """Mark the cells within ``radius`` voxels (Chebyshev) of the start that hold no lidar
    point as free (inside the box's blocked border)."""
    rng = np.arange(-radius, radius + 1)
    offs = np.stack(np.meshgrid(rng, rng, rng, indexing="ij"), axis=-1).reshape(-1, 3)
    cells = g0 + offs
    cells = cells[np.all((cells >= 1) & (cells < box.shape - 1), axis=1)]
    flat = box.flat(cells)
    box.free[flat[~box.raw.reshape(-1)[flat]]] = True


def _goal_region(
    box: _Box,
    g1: NDArray[np.int64],
    goal_grid: NDArray[np.float64],
    radius: float,
    occupied: NDArray[np.bool_] | None = None,
) -> set[int]:
    """Flat cells that end the search: the goal's cell and the free cells within ``radius``
    voxels of the goal point, free in the box or, given ``occupied`` (flat bool), not in it
    (the caller drops the goal's cell when it is not free)."""
    r = int(np.ceil(radius))
    rng = np.arange(-r, r + 1)
    offs = np.stack(np.meshgrid(rng, rng, rng, indexing="ij"), axis=-1).reshape(-1, 3)
    cells = g1 + offs
    cells = cells[np.all((cells >= 1) & (cells < box.shape - 1), axis=1)]
    near = np.linalg.norm(cells - goal_grid, axis=1) <= radius
    flat = box.flat(cells[near])
    free = box.free[flat] if occupied is None else ~occupied[flat]
    out = {int(c) for c in flat[free]}
    out.add(int(box.flat(g1)))
    return out


def _visibility_mask(
    box: _Box, goal_grid: NDArray[np.float64], vis: Visibility, vs: float
) -> NDArray[np.bool_]:
    """``(cells,)`` bool over the flat box: the goal is seen from the cell's centre (no lidar
    voxel on the line of sight, sampled every half voxel; within the vertical field of view
    unless within ``exempt_radius``). Computed for the free cells in vectorised chunks."""
    raw = box.raw.reshape(-1)
    goal_cell = int(box.flat(np.rint(goal_grid).astype(np.int64)))
    tan_half = np.tan(np.radians(vis.vfov_deg) / 2) if vis.vfov_deg is not None else None
    exempt = vis.exempt_radius / vs
    out = np.zeros(box.free.shape[0], dtype=bool)
    cells = np.flatnonzero(box.free)
    for lo in range(0, cells.shape[0], 2048):
        chunk = cells[lo : lo + 2048]
        centres = box.unflat(chunk).astype(np.float64)
        delta = goal_grid - centres
        dist = np.linalg.norm(delta, axis=1)
        n = max(2, int(np.ceil(dist.max() / 0.5)) + 1)
        t = np.linspace(0.0, 1.0, n, dtype=np.float64)[None, :, None]
        pts = np.rint(centres[:, None, :] + t * delta[:, None, :]).astype(np.int64)
        flat = pts @ box.strides
        ok = ~(raw[flat] & (flat != goal_cell)).any(axis=1)
        if tan_half is not None:
            horiz = np.linalg.norm(delta[:, :2], axis=1)
            ok &= (np.abs(delta[:, 2]) <= tan_half * horiz) | (dist <= exempt)
        out[chunk] = ok
    out[goal_cell] = True
    return out


def _smooth(
    box: _Box,
    cells: NDArray[np.int64],
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    vs: float,
    resolution: float,
    skip: set[int],
) -> SplinePath:
    """Voxel path (P, 3 grid indices) -> spline checked against the box (see module doc)."""
    pts = cells.astype(np.float64)
    pts[0] = p0 / vs - box.grid.origin
    pts[-1] = p1 / vs - box.grid.origin
    pulled = [0]
    i = 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not box.segment_free(pts[i], pts[j], skip):
            j -= 1
        pulled.append(j)
        i = j
    origin = box.grid.origin.astype(np.float64)
    for knots in (pts[pulled], _densify(pts[pulled]), pts):
        path = SplinePath((knots + origin) * vs, resolution)
        if _path_free(box, path, vs, skip):
            return path
    return SplinePath((_densify(pts, 0.2) + origin) * vs, resolution, linear=True)


def _densify(knots: NDArray[np.float64], step: float = 2.0) -> NDArray[np.float64]:
    """Insert points on each straight segment so consecutive knots are <= ``step`` apart."""
    out = [knots[:1]]
    for a, b in itertools.pairwise(knots):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.concatenate(out)


def _path_free(box: _Box, path: SplinePath, vs: float, skip: set[int]) -> bool:
    idx = np.rint(path.samples / vs - box.grid.origin).astype(np.int64)
    if not box.grid.inside(idx).all():
        return False
    cells = box.flat(idx)
    ok = box.free[cells] | np.isin(cells, list(skip))
    return bool(ok.all())
