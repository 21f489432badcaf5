"""Vectorised ray casting of a lidar sweep against static MuJoCo primitives (numpy).

`mj_multiRay` tests every ray against every geom of the model (O(rays x geoms)), which for a
forest of ~2,500 hidden primitives costs ~20 ms per 16 x 360 sweep. A lidar sweep is a regular grid
of directions (rings of equal elevation, equally spaced azimuths), so each primitive can only be hit
by the rays inside the angular box of its bounding sphere: `GridRaycaster` finds those (ray,
primitive) pairs with index arithmetic and intersects only them, exactly, with the same closed
forms MuJoCo uses (plane, sphere, capsule, ellipsoid, cylinder, box). Results agree with `mj_ray`
to rounding.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
SUPPORTED_TYPES = frozenset({PLANE, SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX})
_EPS = 1e-9


def _quad_root(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Smallest non-negative root of a x^2 + 2 b x + c = 0 (inf if none), elementwise."""
    det = b * b - a * c
    ok = (det >= 0) & (a > 0)
    sq = np.sqrt(np.where(ok, det, 0.0))
    a_safe = np.where(ok, a, 1.0)
    x0 = (-b - sq) / a_safe
    x1 = (-b + sq) / a_safe
    out = np.where(x0 >= 0, x0, np.where(x1 >= 0, x1, np.inf))
    return np.where(ok, out, np.inf)


def _sphere(p: np.ndarray, v: np.ndarray, r: np.ndarray, centre_z: np.ndarray | float = 0.0) -> np.ndarray:
    q = p.copy()
    q[:, 2] -= centre_z
    return _quad_root(np.einsum("ij,ij->i", v, v), np.einsum("ij,ij->i", q, v), np.einsum("ij,ij->i", q, q) - r * r)


def _ellipsoid(p: np.ndarray, v: np.ndarray, s: np.ndarray) -> np.ndarray:
    ps, vs = p / s, v / s
    return _quad_root(np.einsum("ij,ij->i", vs, vs), np.einsum("ij,ij->i", ps, vs), np.einsum("ij,ij->i", ps, ps) - 1.0)


def _tube(p: np.ndarray, v: np.ndarray, r: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Side of the cylinder x^2 + y^2 = r^2 with |z| <= h."""
    a = v[:, 0] ** 2 + v[:, 1] ** 2
    b = p[:, 0] * v[:, 0] + p[:, 1] * v[:, 1]
    c = p[:, 0] ** 2 + p[:, 1] ** 2 - r * r
    det = b * b - a * c
    ok = (det >= 0) & (a > _EPS * _EPS)
    sq = np.sqrt(np.where(ok, det, 0.0))
    a_safe = np.where(ok, a, 1.0)
    best = np.full(p.shape[0], np.inf)
    for x in ((-b - sq) / a_safe, (-b + sq) / a_safe):
        valid = ok & (x >= 0) & (np.abs(p[:, 2] + x * v[:, 2]) <= h)
        best = np.where(valid & (x < best), x, best)
    return best


def _cylinder(p: np.ndarray, v: np.ndarray, s: np.ndarray) -> np.ndarray:
    r, h = s[:, 0], s[:, 1]
    best = _tube(p, v, r, h)
    vz = np.where(np.abs(v[:, 2]) > _EPS, v[:, 2], np.nan)
    for side in (-1.0, 1.0):
        x = (side * h - p[:, 2]) / vz
        hx, hy = p[:, 0] + x * v[:, 0], p[:, 1] + x * v[:, 1]
        valid = (x >= 0) & (hx * hx + hy * hy <= r * r)
        best = np.where(valid & (x < best), x, best)
    return best


def _capsule(p: np.ndarray, v: np.ndarray, s: np.ndarray) -> np.ndarray:
    r, h = s[:, 0], s[:, 1]
    best = _tube(p, v, r, h)
    for side in (-1.0, 1.0):
        x = _sphere(p, v, r, side * h)
        z = p[:, 2] + np.where(np.isfinite(x), x, 0.0) * v[:, 2]
        valid = np.isfinite(x) & (side * z >= h)
        best = np.where(valid & (x < best), x, best)
    return best


def _box(p: np.ndarray, v: np.ndarray, s: np.ndarray) -> np.ndarray:
    best = np.full(p.shape[0], np.inf)
    for axis in range(3):
        o1, o2 = (axis + 1) % 3, (axis + 2) % 3
        va = np.where(np.abs(v[:, axis]) > _EPS, v[:, axis], np.nan)
        for side in (-1.0, 1.0):
            x = (side * s[:, axis] - p[:, axis]) / va
            valid = (x >= 0) & (np.abs(p[:, o1] + x * v[:, o1]) <= s[:, o1]) & (np.abs(p[:, o2] + x * v[:, o2]) <= s[:, o2])
            best = np.where(valid & (x < best), x, best)
    return best


_INTERSECT = {SPHERE: lambda p, v, s: _sphere(p, v, s[:, 0]), CAPSULE: _capsule, ELLIPSOID: _ellipsoid,
              CYLINDER: _cylinder, BOX: _box}


class GridRaycaster:
    """Casts a grid of rays (channels x azimuths around a heading) against a fixed set of static geoms.

    Args:
        model: compiled model; `data` passed to `cast` must have had `mj_kinematics` run.
        geom_ids: ids of the geoms the rays can hit (static: world body, never moving).
        elevations: (C,) ring elevations in rad, evenly spaced (or a single ring).
        azimuth_steps: A, rays per ring over 360 degrees starting at the heading.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, geom_ids: np.ndarray, elevations: np.ndarray,
                 azimuth_steps: int) -> None:
        ids = np.asarray(geom_ids, np.int64)
        types = model.geom_type[ids]
        unsupported = set(types.tolist()) - SUPPORTED_TYPES
        if unsupported:
            raise ValueError(f"GridRaycaster cannot cast against geom types {sorted(unsupported)}")
        self.elevations = np.asarray(elevations, np.float64)
        self.azimuth_steps = int(azimuth_steps)
        self._astep = 2.0 * math.pi / self.azimuth_steps
        self._estep = float(self.elevations[1] - self.elevations[0]) if len(self.elevations) > 1 else 0.0
        planes = types == PLANE
        self.plane_ids = ids[planes]
        self._plane_pos = data.geom_xpos[self.plane_ids].copy()
        self._plane_mat = data.geom_xmat[self.plane_ids].reshape(-1, 3, 3).copy()
        self._plane_size = model.geom_size[self.plane_ids].copy()
        self.ids = ids[~planes]
        self.types = types[~planes]
        self.pos = data.geom_xpos[self.ids].copy()
        self.mat = data.geom_xmat[self.ids].reshape(-1, 3, 3).copy()
        self.size = model.geom_size[self.ids].copy()
        half = self.size.copy()
        for gtype, sel in ((SPHERE, [0, 0, 0]), (CYLINDER, [0, 0, 1]), (CAPSULE, [0, 0, 1])):
            m = self.types == gtype
            half[m] = self.size[m][:, sel]
        cap = self.types == CAPSULE
        half[cap, 2] += self.size[cap, 0]
        ext = np.einsum("nij,nj->ni", np.abs(self.mat), half)
        self.lo, self.hi = self.pos - ext, self.pos + ext  # world-frame bounding boxes
        self.identity = np.all(np.abs(self.mat - np.eye(3)) < 1e-12, axis=(1, 2))

    def _pairs(self, origin: np.ndarray, yaw: float, max_range: float) -> tuple[np.ndarray, np.ndarray]:
        """(geom index (P,), ray index (P,)) of the rays inside each candidate's angular bounding box.

        The box comes from the primitive's world-frame bounding box: azimuths of its footprint's
        corners, elevations from the nearest/farthest horizontal distance and the top/bottom.
        """
        gap = np.maximum(np.maximum(self.lo - origin, origin - self.hi), 0.0)
        keep = np.nonzero(np.einsum("ij,ij->i", gap, gap) <= max_range * max_range)[0]
        lo, hi = self.lo[keep] - origin, self.hi[keep] - origin
        gx = np.maximum(np.maximum(lo[:, 0], -hi[:, 0]), 0.0)
        gy = np.maximum(np.maximum(lo[:, 1], -hi[:, 1]), 0.0)
        rho_min = np.hypot(gx, gy)
        rho_max = np.hypot(np.maximum(np.abs(lo[:, 0]), np.abs(hi[:, 0])), np.maximum(np.abs(lo[:, 1]), np.abs(hi[:, 1])))
        el_hi = np.where(hi[:, 2] >= 0, np.arctan2(hi[:, 2], rho_min), np.arctan2(hi[:, 2], rho_max))
        el_lo = np.where(lo[:, 2] <= 0, np.arctan2(lo[:, 2], rho_min), np.arctan2(lo[:, 2], rho_max))
        n_el = len(self.elevations)
        if n_el > 1:
            c_lo = np.ceil((el_lo - self.elevations[0]) / self._estep - 1e-6).astype(np.int64)
            c_hi = np.floor((el_hi - self.elevations[0]) / self._estep + 1e-6).astype(np.int64)
            c_lo, c_hi = np.maximum(c_lo, 0), np.minimum(c_hi, n_el - 1)
        else:
            ok = (el_lo <= self.elevations[0] + 1e-9) & (self.elevations[0] - 1e-9 <= el_hi)
            c_lo, c_hi = np.zeros(len(keep), np.int64), np.where(ok, 0, -1)
        # azimuth span of the footprint rectangle (all azimuths when the sensor is above it)
        over = rho_min <= 0.0
        mid = np.arctan2(0.5 * (lo[:, 1] + hi[:, 1]), 0.5 * (lo[:, 0] + hi[:, 0]))
        corners = np.stack([np.arctan2(y, x) for x in (lo[:, 0], hi[:, 0]) for y in (lo[:, 1], hi[:, 1])], axis=1)
        rel = (corners - mid[:, None] + math.pi) % (2.0 * math.pi) - math.pi
        a_lo = np.floor((mid + rel.min(axis=1) - yaw) / self._astep).astype(np.int64)
        a_hi = np.ceil((mid + rel.max(axis=1) - yaw) / self._astep).astype(np.int64)
        n_az = np.where(over, self.azimuth_steps, np.minimum(a_hi - a_lo + 1, self.azimuth_steps))
        a_lo = np.where(over, 0, a_lo)
        n_ch = np.maximum(c_hi - c_lo + 1, 0)
        counts = n_az * n_ch
        total = int(counts.sum())
        geom = np.repeat(np.arange(len(keep)), counts)
        k = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        nch = n_ch[geom]
        az = (a_lo[geom] + k // nch) % self.azimuth_steps
        ch = c_lo[geom] + k % nch
        return keep[geom], ch * self.azimuth_steps + az

    def cast(self, origin: np.ndarray, directions: np.ndarray, yaw: float, max_range: float
             ) -> tuple[np.ndarray, np.ndarray]:
        """Distances (N,) in m (-1: no hit within `max_range`) and geom ids (N,) (-1) for unit `directions` (N, 3).

        `directions` must be the grid for heading `yaw` (ring-major: index = channel * A + azimuth).
        """
        n = directions.shape[0]
        best = np.full(n, np.inf)
        gid = np.full(n, -1, np.int64)
        # ground planes: hit only from the front face, inside the plane's rectangle
        for pos, mat, size, pid in zip(self._plane_pos, self._plane_mat, self._plane_size, self.plane_ids, strict=True):
            lp = mat.T @ (origin - pos)
            lv = directions @ mat
            vz = np.where(lv[:, 2] < -1e-15, lv[:, 2], np.nan)
            x = -lp[2] / vz
            px, py = lp[0] + x * lv[:, 0], lp[1] + x * lv[:, 1]
            ok = (x >= 0) & ((size[0] <= 0) | (np.abs(px) <= size[0])) & ((size[1] <= 0) | (np.abs(py) <= size[1]))
            better = ok & (x < best)
            best[better] = x[better]
            gid[better] = pid
        g, r = self._pairs(origin, yaw, max_range)
        if len(g):
            p = origin - self.pos[g]
            v = directions[r]
            turned = ~self.identity[g]
            if turned.any():
                mats = self.mat[g[turned]]
                p[turned] = np.einsum("nji,nj->ni", mats, p[turned])
                v[turned] = np.einsum("nji,nj->ni", mats, v[turned])
            t = np.full(len(g), np.inf)
            types = self.types[g]
            for gtype, fn in _INTERSECT.items():
                m = types == gtype
                if m.any():
                    t[m] = fn(p[m], v[m], self.size[g[m]])
            hit = np.isfinite(t)
            g, r, t = g[hit], r[hit], t[hit]
            nearest = np.full(n, np.inf)
            np.minimum.at(nearest, r, t)
            win = (t == nearest[r]) & (t < best[r])
            best[r[win]] = t[win]
            first = np.full(n, np.iinfo(np.int64).max)
            np.minimum.at(first, r[win], self.ids[g[win]])  # ties go to the lowest geom id, as in MuJoCo
            gid[r[win]] = first[r[win]]
        miss = best > max_range
        best[miss] = -1.0
        gid[miss] = -1
        return best, gid
