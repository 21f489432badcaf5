"""The hidden primitives of a world (group 3) and a vectorised inside/outside test on them.

Primitive semantics follow MuJoCo (``size`` as in ``mjModel.geom_size``): box = half extents,
cylinder/capsule = (radius, half length along local z, -), ellipsoid = semi-axes,
sphere = (radius, -, -). Quaternions are (w, x, y, z) and rotate local into world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from causalnav.geometry import quaternion_to_matrix

SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
BOX = int(mujoco.mjtGeom.mjGEOM_BOX)

#: Obstacle category names; ``Obstacles.category`` holds indices into this tuple.
CATEGORIES: tuple[str, ...] = (
    "trunk", "crown", "bush", "fern", "rock", "log", "stump",
    "house", "roof", "fence", "car", "pole", "mailbox", "hydrant", "hedge", "bin",
)


def category_id(name: str) -> int:
    """Index of ``name`` in :data:`CATEGORIES`."""
    return CATEGORIES.index(name)


@dataclass(frozen=True, eq=False)
class Obstacles:
    """Arrays of the hidden collision/ray primitives, one row each.

    Attributes:
        type: ``(N,)`` int32 MuJoCo geom type (``mjtGeom``).
        pos: ``(N, 3)`` float64 centre, world frame, metres.
        size: ``(N, 3)`` float64 MuJoCo size, metres (unused entries 0).
        quat: ``(N, 4)`` float64 orientation (w, x, y, z).
        category: ``(N,)`` int16 index into :data:`CATEGORIES`.
    """

    type: np.ndarray
    pos: np.ndarray
    size: np.ndarray
    quat: np.ndarray
    category: np.ndarray
    _index: dict[str, object] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return int(self.type.shape[0])

    @property
    def rotation(self) -> np.ndarray:
        """``(N, 3, 3)`` local-to-world rotation of each primitive."""
        if "rot" not in self._index:
            self._index["rot"] = quaternion_to_matrix(self.quat)
        return self._index["rot"]  # type: ignore[return-value]

    def local_half_extent(self) -> np.ndarray:
        """``(N, 3)`` half extents of each primitive's local bounding box, metres."""
        s = self.size
        half = s.copy()
        cyl = (self.type == CYLINDER) | (self.type == CAPSULE)
        half[cyl] = np.stack([s[cyl, 0], s[cyl, 0], s[cyl, 1]], -1)
        cap = self.type == CAPSULE
        half[cap, 2] += s[cap, 0]
        sph = self.type == SPHERE
        half[sph] = s[sph, :1]
        return half

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """World-frame axis-aligned boxes: ``(lo (N, 3), hi (N, 3))``, metres."""
        ext = np.einsum("nij,nj->ni", np.abs(self.rotation), self.local_half_extent())
        return self.pos - ext, self.pos + ext

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """``(M,)`` bool: inside any primitive inflated by ``margin`` metres (ground not included).

        Boxes and cylinders are inflated per axis (a slightly conservative Minkowski sum),
        spheres and capsules exactly, ellipsoids by adding ``margin`` to each semi-axis.
        Vectorised: an xy k-d tree prunes candidate pairs, then one exact test per pair.
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        inside = np.zeros(pts.shape[0], dtype=bool)
        if len(self) == 0 or pts.shape[0] == 0:
            return inside
        ptree = cKDTree(pts[:, :2])
        for idx, tree, lo, hi, reach in self._buckets():
            # an inflated box's xy corner lies at most reach + sqrt(2) * margin from its centre
            mat = ptree.sparse_distance_matrix(tree, reach + 1.5 * margin, output_type="ndarray")
            if mat.size == 0:
                continue
            pi, oj = mat["i"].astype(np.int64), mat["j"].astype(np.int64)
            keep = ~inside[pi]
            pi, oj = pi[keep], oj[keep]
            p = pts[pi]
            box_ok = np.all((p >= lo[oj] - margin) & (p <= hi[oj] + margin), axis=1)
            pi, oj = pi[box_ok], idx[oj[box_ok]]
            hit = self._exact(pts[pi], oj, margin)
            inside[pi[hit]] = True
        return inside

    def distance(self, points: np.ndarray, max_distance: float = 10.0) -> np.ndarray:
        """``(M,)`` distance of each point to the nearest primitive's surface, metres (negative
        inside; ellipsoids approximately), capped at ``max_distance`` (ground not included)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.full(pts.shape[0], float(max_distance))
        if len(self) == 0 or pts.shape[0] == 0:
            return out
        ptree = cKDTree(pts[:, :2])
        for idx, tree, _, _, reach in self._buckets():
            mat = ptree.sparse_distance_matrix(tree, reach + max_distance, output_type="ndarray")
            if mat.size == 0:
                continue
            pi, oj = mat["i"].astype(np.int64), idx[mat["j"].astype(np.int64)]
            np.minimum.at(out, pi, self._signed_distance(pts[pi], oj))
        return np.minimum(out, max_distance)

    def _signed_distance(self, p: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Signed distance of points ``p (K, 3)`` to primitives ``j (K,)`` (m, negative inside)."""
        local = np.einsum("kji,kj->ki", self.rotation[j], p - self.pos[j])
        s, t = self.size[j], self.type[j]
        out = np.zeros(p.shape[0])
        m = t == SPHERE
        out[m] = np.linalg.norm(local[m], axis=1) - s[m, 0]
        m = t == CAPSULE
        zc = np.clip(local[m, 2], -s[m, 1], s[m, 1])
        out[m] = np.linalg.norm(local[m] - np.stack([0 * zc, 0 * zc, zc], -1), axis=1) - s[m, 0]
        m = t == ELLIPSOID
        k0 = np.linalg.norm(local[m] / s[m], axis=1)
        k1 = np.maximum(np.linalg.norm(local[m] / s[m] ** 2, axis=1), 1e-12)
        out[m] = k0 * (k0 - 1.0) / k1
        m = t == CYLINDER
        d = np.stack([np.hypot(local[m, 0], local[m, 1]) - s[m, 0], np.abs(local[m, 2]) - s[m, 1]], -1)
        out[m] = np.minimum(d.max(axis=1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=1)
        m = t == BOX
        q = np.abs(local[m]) - s[m]
        out[m] = np.minimum(q.max(axis=1), 0.0) + np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return out

    def _buckets(self) -> list[tuple[np.ndarray, cKDTree, np.ndarray, np.ndarray, float]]:
        """Primitives grouped by xy reach (powers of two), each with an xy k-d tree."""
        if "buckets" not in self._index:
            lo, hi = self.aabb()
            centre = 0.5 * (lo + hi)
            reach = np.hypot(hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1]) * 0.5
            level = np.ceil(np.log2(np.maximum(reach, 0.25))).astype(int)
            buckets = []
            for lv in np.unique(level):
                idx = np.nonzero(level == lv)[0]
                tree = cKDTree(centre[idx, :2])
                buckets.append((idx, tree, lo[idx], hi[idx], float(2.0**lv)))
            self._index["buckets"] = buckets
        return self._index["buckets"]  # type: ignore[return-value]

    def _exact(self, p: np.ndarray, j: np.ndarray, margin: float) -> np.ndarray:
        """Exact inside test of points ``p (K, 3)`` against primitives ``j (K,)``."""
        local = np.einsum("kji,kj->ki", self.rotation[j], p - self.pos[j])
        s = self.size[j]
        t = self.type[j]
        out = np.zeros(p.shape[0], dtype=bool)
        m = t == SPHERE
        out[m] = np.linalg.norm(local[m], axis=1) <= s[m, 0] + margin
        m = t == CAPSULE
        zc = np.clip(local[m, 2], -s[m, 1], s[m, 1])
        d = np.linalg.norm(local[m] - np.stack([0 * zc, 0 * zc, zc], -1), axis=1)
        out[m] = d <= s[m, 0] + margin
        m = t == ELLIPSOID
        out[m] = np.sum((local[m] / (s[m] + margin)) ** 2, axis=1) <= 1.0
        m = t == CYLINDER
        out[m] = (np.hypot(local[m, 0], local[m, 1]) <= s[m, 0] + margin) & (
            np.abs(local[m, 2]) <= s[m, 1] + margin
        )
        m = t == BOX
        out[m] = np.all(np.abs(local[m]) <= s[m] + margin, axis=1)
        return out


class ObstacleList:
    """Append-only builder of :class:`Obstacles` used by the world generators."""

    def __init__(self) -> None:
        self._type: list[int] = []
        self._pos: list[np.ndarray] = []
        self._size: list[np.ndarray] = []
        self._quat: list[np.ndarray] = []
        self._cat: list[int] = []

    def add(
        self,
        geom_type: int,
        pos: np.ndarray | list[float],
        size: np.ndarray | list[float],
        category: str,
        quat: np.ndarray | list[float] | None = None,
    ) -> None:
        """Append one primitive (MuJoCo size semantics, padded to 3 entries)."""
        sz = np.zeros(3)
        s = np.asarray(size, dtype=np.float64).ravel()
        sz[: s.size] = s
        self._type.append(int(geom_type))
        self._pos.append(np.asarray(pos, dtype=np.float64))
        self._size.append(sz)
        self._quat.append(np.asarray([1.0, 0, 0, 0] if quat is None else quat, dtype=np.float64))
        self._cat.append(category_id(category))

    def __len__(self) -> int:
        return len(self._type)

    def build(self) -> Obstacles:
        n = len(self._type)
        return Obstacles(
            type=np.asarray(self._type, dtype=np.int32).reshape(n),
            pos=np.asarray(self._pos, dtype=np.float64).reshape(n, 3),
            size=np.asarray(self._size, dtype=np.float64).reshape(n, 3),
            quat=np.asarray(self._quat, dtype=np.float64).reshape(n, 4),
            category=np.asarray(self._cat, dtype=np.int16).reshape(n),
        )
