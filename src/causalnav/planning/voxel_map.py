"""Voxel occupancy cache filled from lidar points: the only map the expert plans on.

The paper's cache: every lidar hit point is rounded to the nearest voxel (1 m) and placed in an
LRU cache of at most 100,000 entries. Here a voxel's integer index is ``round(p / voxel_size)``
per axis (voxel ``i`` is centred at ``i * voxel_size`` and spans half a voxel either side), and
the three indices are packed into one ``int64`` key.

Storage is two aligned numpy arrays kept sorted by key (``keys``, ``last_used``), so insertion
and lookup are ``np.searchsorted`` / ``np.insert`` over whole batches: no per-point Python loop.

*Used* (for the LRU order) means: the voxel was inserted, or a later lidar point fell in it
again. Queries do not count as a use. Within one ``insert`` call the points count as used in
their given order (a later point is more recent). When the cache holds more than ``capacity``
voxels after an insert, the least recently used ones are evicted.

Inflation (configuration space): the cache stores the voxels that lidar points hit; a query
treats a voxel as occupied when any cached voxel lies within ``inflation`` voxels of it
(Chebyshev distance, i.e. the 3x3x3 neighbourhood for ``inflation=1``). Applying the inflation at
query time keeps the LRU capacity in the paper's units (lidar voxels) and makes eviction remove a
voxel's whole inflated footprint consistently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from causalnav.errors import ConfigError

_BITS = 21
_OFFSET = 1 << (_BITS - 1)  # indices in [-2**20, 2**20) fit
_MASK = (1 << _BITS) - 1


def pack_indices(idx: NDArray[np.int64]) -> NDArray[np.int64]:
    """Pack voxel indices ``(N, 3)`` int into keys ``(N,)`` int64 (order = lexicographic (i, j, k))."""
    shifted = idx.astype(np.int64) + _OFFSET
    return (shifted[:, 0] << (2 * _BITS)) | (shifted[:, 1] << _BITS) | shifted[:, 2]


def unpack_keys(keys: NDArray[np.int64]) -> NDArray[np.int64]:
    """Inverse of :func:`pack_indices`: keys ``(N,)`` -> voxel indices ``(N, 3)`` int64."""
    out = np.empty((keys.shape[0], 3), dtype=np.int64)
    out[:, 0] = (keys >> (2 * _BITS)) & _MASK
    out[:, 1] = (keys >> _BITS) & _MASK
    out[:, 2] = keys & _MASK
    return out - _OFFSET


def _cube_offsets(radius: int) -> NDArray[np.int64]:
    """All integer offsets ``(M, 3)`` with Chebyshev norm <= radius, (0,0,0) first."""
    r = np.arange(-radius, radius + 1)
    grid = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    order = np.argsort(np.abs(grid).sum(axis=1), kind="stable")
    return grid[order].astype(np.int64)


@dataclass(frozen=True)
class DenseGrid:
    """A box of the map as a dense array (what the planner searches).

    ``occupied[i, j, k]`` is the voxel with index ``origin + (i, j, k)``; its centre in metres
    is ``(origin + (i, j, k)) * voxel_size``.
    """

    origin: NDArray[np.int64]  # (3,) voxel index of occupied[0, 0, 0]
    occupied: NDArray[np.bool_]  # (X, Y, Z)
    voxel_size: float

    def index_of(self, points: NDArray[np.float64]) -> NDArray[np.int64]:
        """Points ``(N, 3)`` m -> grid indices ``(N, 3)`` (may fall outside the box)."""
        return np.rint(np.asarray(points, dtype=np.float64) / self.voxel_size).astype(
            np.int64
        ) - self.origin

    def center_of(self, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        """Grid indices ``(N, 3)`` -> voxel centres ``(N, 3)`` in metres."""
        return (np.asarray(idx, dtype=np.int64) + self.origin) * self.voxel_size

    def inside(self, idx: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Which grid indices ``(N, 3)`` lie inside the box, ``(N,)`` bool."""
        shape = np.array(self.occupied.shape)
        return np.all((idx >= 0) & (idx < shape), axis=-1)


class VoxelMap:
    """LRU voxel occupancy cache (see the module docstring for the exact semantics).

    Args:
        voxel_size: edge of a voxel in metres (> 0).
        capacity: maximum number of cached lidar voxels (>= 1).
        inflation: radius in voxels by which occupancy is grown on query (>= 0).
    """

    def __init__(self, voxel_size: float = 1.0, capacity: int = 100_000, inflation: int = 1) -> None:
        if not (np.isfinite(voxel_size) and voxel_size > 0):
            raise ConfigError(f"voxel_size={voxel_size!r} must be a positive number of metres")
        if int(capacity) != capacity or capacity < 1:
            raise ConfigError(f"capacity={capacity!r} must be an integer >= 1 (voxels)")
        if int(inflation) != inflation or inflation < 0:
            raise ConfigError(f"inflation={inflation!r} must be an integer >= 0 (voxels)")
        self.voxel_size = float(voxel_size)
        self.capacity = int(capacity)
        self.inflation = int(inflation)
        self._keys = np.empty(0, dtype=np.int64)
        self._last_used = np.empty(0, dtype=np.int64)
        self._clock = 0
        self._offsets: dict[int, NDArray[np.int64]] = {}

    # ------------------------------------------------------------------ storage
    def __len__(self) -> int:
        return int(self._keys.shape[0])

    def voxel_index(self, points: ArrayLike) -> NDArray[np.int64]:
        """Points ``(N, 3)`` in metres (world frame) -> voxel indices ``(N, 3)`` int64."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        idx = np.rint(pts / self.voxel_size)
        if idx.size and np.abs(idx).max() >= _OFFSET:
            raise ConfigError(
                f"points up to {np.abs(pts).max():.3g} m lie outside the map's range of "
                f"+-{_OFFSET * self.voxel_size:.3g} m; pass world-frame points near the origin"
            )
        return idx.astype(np.int64)

    def insert(self, points: ArrayLike) -> int:
        """Add lidar hit points ``(N, 3)`` (world frame, m); non-finite rows are ignored.

        Each point marks its voxel as used now (later points in the batch are more recent).
        Returns the number of voxels evicted to stay within ``capacity``.
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        n = pts.shape[0]
        if n == 0:
            return 0
        keys = pack_indices(self.voxel_index(pts))
        # last occurrence of each key in the batch gives its use time
        rev_unique, rev_first = np.unique(keys[::-1], return_index=True)
        stamps = self._clock + (n - 1 - rev_first).astype(np.int64)
        self._clock += n
        pos = np.searchsorted(self._keys, rev_unique)
        hit = pos < self._keys.shape[0]
        hit[hit] = self._keys[pos[hit]] == rev_unique[hit]
        self._last_used[pos[hit]] = stamps[hit]
        new = ~hit
        if new.any():
            self._keys = np.insert(self._keys, pos[new], rev_unique[new])
            self._last_used = np.insert(self._last_used, pos[new], stamps[new])
        excess = self._keys.shape[0] - self.capacity
        if excess > 0:
            oldest = np.argpartition(self._last_used, excess - 1)[:excess]
            keep = np.ones(self._keys.shape[0], dtype=bool)
            keep[oldest] = False
            self._keys = self._keys[keep]
            self._last_used = self._last_used[keep]
            return int(excess)
        return 0

    def clear(self) -> None:
        """Forget every voxel."""
        self._keys = np.empty(0, dtype=np.int64)
        self._last_used = np.empty(0, dtype=np.int64)

    def voxels(self) -> NDArray[np.float64]:
        """Centres ``(n, 3)`` m of the cached (lidar-hit, not inflated) voxels, sorted by key."""
        return unpack_keys(self._keys).astype(np.float64) * self.voxel_size

    def last_used(self, points: ArrayLike) -> NDArray[np.int64]:
        """Use time of the voxels holding ``points (N, 3)``; -1 where the voxel is not cached."""
        keys = pack_indices(self.voxel_index(points))
        pos, found = self._lookup(keys)
        out = np.full(keys.shape[0], -1, dtype=np.int64)
        out[found] = self._last_used[pos[found]]
        return out

    def _lookup(self, keys: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        pos = np.searchsorted(self._keys, keys)
        found = pos < self._keys.shape[0]
        found[found] = self._keys[pos[found]] == keys[found]
        return pos, found

    def _cube(self, radius: int) -> NDArray[np.int64]:
        if radius not in self._offsets:
            self._offsets[radius] = _cube_offsets(radius)
        return self._offsets[radius]

    # ------------------------------------------------------------------ queries
    def occupied(self, points: ArrayLike, inflation: int | None = None) -> NDArray[np.bool_]:
        """Occupancy of the voxels holding ``points (N, 3)`` m -> ``(N,)`` bool.

        ``inflation`` overrides the map's radius (0 = only voxels a lidar point fell in).
        """
        radius = self.inflation if inflation is None else int(inflation)
        idx = self.voxel_index(points)
        if idx.shape[0] == 0 or self._keys.shape[0] == 0:
            return np.zeros(idx.shape[0], dtype=bool)
        offs = self._cube(radius)
        keys = pack_indices((idx[:, None, :] + offs[None, :, :]).reshape(-1, 3))
        _, found = self._lookup(keys)
        return found.reshape(idx.shape[0], offs.shape[0]).any(axis=1)

    def segment_points(self, a: ArrayLike, b: ArrayLike, step: float | None = None) -> NDArray[np.float64]:
        """Points ``(S, 3)`` on the segment a->b, both ends included, spaced <= ``step`` m
        (default a quarter voxel, so no voxel the segment crosses is skipped by more than a corner)."""
        pa = np.asarray(a, dtype=np.float64).reshape(3)
        pb = np.asarray(b, dtype=np.float64).reshape(3)
        step = 0.25 * self.voxel_size if step is None else float(step)
        n = max(2, int(np.ceil(np.linalg.norm(pb - pa) / step)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return pa + t * (pb - pa)

    def segment_free(self, a: ArrayLike, b: ArrayLike, inflation: int | None = None) -> bool:
        """True when no point of the segment a->b (m) lies in an occupied voxel
        (sampled at a quarter voxel; ``inflation`` as in :meth:`occupied`)."""
        return not bool(self.occupied(self.segment_points(a, b), inflation).any())

    def nearest_free(
        self, point: ArrayLike, max_radius: float = 5.0, inflation: int | None = None
    ) -> NDArray[np.float64] | None:
        """Centre ``(3,)`` m of the free voxel nearest to ``point`` within ``max_radius`` m
        (Euclidean between voxel centres; ties broken deterministically), or None."""
        p = np.asarray(point, dtype=np.float64).reshape(3)
        r = max(0, int(np.ceil(max_radius / self.voxel_size)))
        base = self.voxel_index(p[None])[0]
        offs = self._cube(r)
        centres = (base + offs) * self.voxel_size
        dist = np.linalg.norm(centres - p, axis=1)
        order = np.lexsort((np.arange(offs.shape[0]), dist))
        order = order[dist[order] <= max_radius + 0.5 * np.sqrt(3) * self.voxel_size]
        free = ~self.occupied(centres[order], inflation)
        if not free.any():
            return None
        return centres[order[int(np.argmax(free))]]

    def dense(
        self, lo: ArrayLike, hi: ArrayLike, inflation: int | None = None
    ) -> DenseGrid:
        """The box of voxels whose centres lie in ``[lo, hi]`` (m, (3,) each) as a dense grid,
        occupancy inflated by ``inflation`` (default: the map's)."""
        radius = self.inflation if inflation is None else int(inflation)
        ilo = self.voxel_index(np.asarray(lo, dtype=np.float64)[None])[0]
        ihi = self.voxel_index(np.asarray(hi, dtype=np.float64)[None])[0]
        if np.any(ihi < ilo):
            raise ConfigError(f"dense box lo={lo!r} must be <= hi={hi!r} on every axis")
        shape = ihi - ilo + 1
        grid = np.zeros(tuple(int(s) for s in shape + 2 * radius), dtype=bool)
        idx = unpack_keys(self._keys) - (ilo - radius)
        inside = np.all((idx >= 0) & (idx < shape + 2 * radius), axis=1)
        idx = idx[inside]
        grid[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        if radius > 0:
            grid = _dilate(grid, radius)
        crop = grid[radius : radius + shape[0], radius : radius + shape[1], radius : radius + shape[2]]
        return DenseGrid(origin=ilo, occupied=np.ascontiguousarray(crop), voxel_size=self.voxel_size)


def _dilate(grid: NDArray[np.bool_], radius: int) -> NDArray[np.bool_]:
    """Grow True cells by ``radius`` cells along each axis (separable cube dilation)."""
    out = grid
    for axis in range(3):
        acc = out.copy()
        for shift in range(1, radius + 1):
            sl_dst = [slice(None)] * 3
            sl_src = [slice(None)] * 3
            sl_dst[axis], sl_src[axis] = slice(shift, None), slice(None, -shift)
            acc[tuple(sl_dst)] |= out[tuple(sl_src)]
            acc[tuple(sl_src)] |= out[tuple(sl_dst)]
        out = acc
    return out


@dataclass(frozen=True)
class MapConfig:
    """The lidar voxel cache (paper: 1 m voxels, LRU of 100,000 entries)."""

    voxel_size: float = 1.0
    capacity: int = 100_000
    inflation: int = 1

    def build(self) -> VoxelMap:
        """A new empty :class:`VoxelMap` with these settings (validated there)."""
        return VoxelMap(self.voxel_size, self.capacity, self.inflation)
