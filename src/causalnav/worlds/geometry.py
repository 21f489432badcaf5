"""Low-poly mesh pieces for the procedural worlds: frusta, cones, blobs, boxes, prisms, fans.

Every builder returns a :class:`MeshPart` in world coordinates (metres): vertices ``(V, 3)``,
triangles ``(F, 3)`` (counter-clockwise seen from outside), texture coordinates ``(V, 2)``.
Parts of one material are concatenated by :func:`merge_parts` into a single MuJoCo mesh, which
is what keeps the draw-call count (and so the software-rasteriser frame time) low.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@dataclass(frozen=True)
class MeshPart:
    """One triangle soup: ``verts (V, 3)`` metres, ``faces (F, 3)`` int, ``uv (V, 2)``."""

    verts: np.ndarray
    faces: np.ndarray
    uv: np.ndarray

    @property
    def n_triangles(self) -> int:
        return int(self.faces.shape[0])


def merge_parts(parts: Sequence[MeshPart]) -> MeshPart:
    """Concatenate parts into one mesh (face indices shifted). ``parts`` must not be empty."""
    offsets = np.cumsum([0] + [p.verts.shape[0] for p in parts[:-1]])
    verts = np.concatenate([p.verts for p in parts], axis=0)
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=True)], axis=0)
    uv = np.concatenate([p.uv for p in parts], axis=0)
    return MeshPart(verts, faces.astype(np.int32), uv)


def rotation_z(yaw: float) -> np.ndarray:
    """``(3, 3)`` rotation about world z by ``yaw`` radians."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_zy(yaw: float, pitch: float) -> np.ndarray:
    """``(3, 3)`` rotation: pitch about y, then yaw about z (local z becomes the axis direction)."""
    c, s = np.cos(pitch), np.sin(pitch)
    ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return rotation_z(yaw) @ ry


def matrix_to_quat(rot: np.ndarray) -> np.ndarray:
    """``(3, 3)`` rotation matrix -> ``(4,)`` unit quaternion (w, x, y, z), w >= 0."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    quat = np.asarray(q, dtype=np.float64)
    quat /= np.linalg.norm(quat)
    return quat if quat[0] >= 0 else -quat


def _place(verts: np.ndarray, rot: np.ndarray | None, pos: Sequence[float]) -> np.ndarray:
    out = verts if rot is None else verts @ rot.T
    return out + np.asarray(pos, dtype=np.float64)


@lru_cache(maxsize=64)
def _ring_template(sides: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Angles, cos, sin ``(sides + 1,)`` and side / cone triangles of a ``sides``-gon frustum."""
    ang = np.linspace(0.0, 2 * np.pi, sides + 1)
    n = sides + 1
    k = np.arange(sides)
    side = np.concatenate([np.stack([k, k + 1, n + k + 1], 1), np.stack([k, n + k + 1, n + k], 1)])
    cone = np.stack([k, k + 1, n + k], 1)
    return ang, np.cos(ang), np.sin(ang), side.astype(np.int32), cone.astype(np.int32)


def frustum(
    pos: Sequence[float],
    r_bottom: float,
    r_top: float,
    height: float,
    sides: int = 8,
    *,
    rot: np.ndarray | None = None,
    uv_offset: tuple[float, float] = (0.0, 0.0),
    uv_scale: float | tuple[float, float] = 0.5,
    caps: bool = False,
) -> MeshPart:
    """Open (or capped) truncated cone along local +z from ``pos``; ``r_top`` may be 0 (a cone).

    A scalar ``uv_scale`` (per metre) wraps the texture a whole number of times around the
    circumference (seamless); a ``(u, v)`` pair maps circumference and height metres directly
    (for colour-band textures, where a tiny u scale keeps one colour).
    """
    ang, cos, sin, side_faces, cone_faces = _ring_template(sides)
    n = sides + 1
    verts = np.empty((2 * n, 3))
    verts[:n, 0], verts[:n, 1], verts[:n, 2] = r_bottom * cos, r_bottom * sin, 0.0
    verts[n:, 0], verts[n:, 1], verts[n:, 2] = r_top * cos, r_top * sin, height
    circ = 2 * np.pi * max(r_bottom, 1e-3)
    if isinstance(uv_scale, tuple):
        su, sv = uv_scale
        u = ang / (2 * np.pi) * circ * su
    else:
        su = sv = uv_scale
        u = ang / (2 * np.pi) * max(1.0, round(circ * su))
    uv = np.empty((2 * n, 2))
    uv[:n, 0], uv[n:, 0], uv[:n, 1], uv[n:, 1] = u, u, 0.0, height * sv
    faces = cone_faces if r_top <= 0.0 else side_faces
    parts = [MeshPart(verts, faces, uv)]
    if caps:
        for z, r, flip in ((0.0, r_bottom, True), (height, r_top, False)):
            if r > 0:
                parts.append(disc([0.0, 0.0, z], r, sides, flip=flip))
    part = merge_parts(parts) if len(parts) > 1 else parts[0]
    return MeshPart(_place(part.verts, rot, pos), part.faces, part.uv + np.asarray(uv_offset))


def disc(
    pos: Sequence[float], radius: float, sides: int = 8, *, flip: bool = False
) -> MeshPart:
    """Horizontal polygon (fan) centred at ``pos``; facing up, or down when ``flip``."""
    ang = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    rim = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros_like(ang)], axis=1)
    verts = np.concatenate([np.zeros((1, 3)), rim], axis=0) + np.asarray(pos, dtype=np.float64)
    k = np.arange(sides)
    faces = np.stack([np.zeros_like(k), 1 + k, 1 + (k + 1) % sides], axis=1)
    if flip:
        faces = faces[:, ::-1]
    uv = verts[:, :2] * 0.25
    return MeshPart(verts, faces, uv)


@lru_cache(maxsize=32)
def _sphere_template(lon: int, lat: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit UV-sphere vertices ``(2 + (lat - 1) lon, 3)`` (poles first/last) and its triangles."""
    theta = np.linspace(0.0, np.pi, lat + 1)[1:-1]
    phi = np.linspace(0.0, 2 * np.pi, lon, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    unit = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(-1, 3)
    unit = np.concatenate([[[0.0, 0.0, 1.0]], unit, [[0.0, 0.0, -1.0]]], axis=0)
    rows = lat - 1
    top, bottom = 0, unit.shape[0] - 1
    idx = 1 + np.arange(rows * lon).reshape(rows, lon)
    faces = []
    for j in range(lon):
        j2 = (j + 1) % lon
        faces.append([top, idx[0, j], idx[0, j2]])
        faces.append([bottom, idx[-1, j2], idx[-1, j]])
        for i in range(rows - 1):
            a, b, c, d = idx[i, j], idx[i, j2], idx[i + 1, j2], idx[i + 1, j]
            faces += [[a, d, c], [a, c, b]]
    return unit, np.asarray(faces, np.int32)


def blob(
    pos: Sequence[float],
    radii: Sequence[float],
    rng: np.random.Generator,
    *,
    lon: int = 8,
    lat: int = 5,
    jitter: float = 0.15,
    uv_offset: tuple[float, float] = (0.0, 0.0),
    uv_scale: float = 0.35,
    rot: np.ndarray | None = None,
) -> MeshPart:
    """Lumpy ellipsoid with semi-axes ``radii`` (metres), radially jittered by ``jitter`` (fraction).

    Jitter only shrinks or slightly grows the surface (factor in ``[1 - jitter, 1 + jitter/3]``)
    so the hidden ellipsoid of the same radii stays a close, mostly enclosing fit.
    """
    unit, faces = _sphere_template(lon, lat)
    scale = rng.uniform(1.0 - jitter, 1.0 + jitter / 3.0, size=(unit.shape[0], 1))
    verts = unit * scale * np.asarray(radii, dtype=np.float64)
    uv = np.stack([verts[:, 0] + verts[:, 1] * 0.7, verts[:, 2]], 1) * uv_scale
    return MeshPart(
        _place(verts, rot, pos), faces, uv + np.asarray(uv_offset)
    )


_BOX_FACES = (  # (axis, sign) of each face's normal; corners counter-clockwise from outside
    (0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1),
)
_BOX_UV = {0: (1, 2), 1: (0, 2), 2: (0, 1)}  # texture (u, v) axes per face normal axis


def box(
    pos: Sequence[float],
    half: Sequence[float],
    *,
    rot: np.ndarray | None = None,
    uv_offset: tuple[float, float] = (0.0, 0.0),
    uv_scale: float | tuple[float, float] = 0.5,
    skip_bottom: bool = True,
) -> MeshPart:
    """Box of half extents ``half`` centred at ``pos``, flat-shaded (4 vertices per face).

    Side faces map texture u along the horizontal edge and v along z (metres times
    ``uv_scale``, a scalar or ``(u, v)`` pair); the top face maps (x, y).
    """
    h = np.asarray(half, dtype=np.float64)
    verts, faces, uvs = [], [], []
    for axis, sign in _BOX_FACES:
        if skip_bottom and axis == 2 and sign < 0:
            continue
        a1, a2 = (axis + 1) % 3, (axis + 2) % 3
        corners = []
        for s1, s2 in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            c = np.zeros(3)
            c[axis], c[a1], c[a2] = sign * h[axis], s1 * h[a1], s2 * h[a2]
            corners.append(c)
        if sign < 0:
            corners = corners[::-1]
        o = len(verts)
        verts += corners
        faces += [[o, o + 1, o + 2], [o, o + 2, o + 3]]
        u_axis, v_axis = _BOX_UV[axis]
        uvs += [[c[u_axis], c[v_axis]] for c in corners]
    uv = np.asarray(uvs) * uv_scale + np.asarray(uv_offset)
    return MeshPart(_place(np.asarray(verts), rot, pos), np.asarray(faces, np.int32), uv)


def gable_roof(
    pos: Sequence[float],
    half_x: float,
    half_y: float,
    height: float,
    *,
    rot: np.ndarray | None = None,
    uv_offset: tuple[float, float] = (0.0, 0.0),
    uv_scale: float | tuple[float, float] = 0.5,
    hip: float = 0.0,
) -> MeshPart:
    """Roof on a rectangle (eaves at ``pos`` z), ridge along local x, ``height`` above the eaves.

    ``hip`` in ``[0, 1)`` pulls the ridge ends inwards (0 = gable with triangular ends,
    close to 1 = pyramid).
    """
    rx = half_x * (1.0 - hip)
    v = np.array(
        [
            [-half_x, -half_y, 0.0], [half_x, -half_y, 0.0], [half_x, half_y, 0.0],
            [-half_x, half_y, 0.0], [-rx, 0.0, height], [rx, 0.0, height],
        ]
    )
    quads = [(0, 1, 5, 4), (2, 3, 4, 5)]  # the two slopes
    tris = [(1, 2, 5), (3, 0, 4)]  # the two ends
    verts, faces, uvs = [], [], []
    slope = np.hypot(half_y, height)
    for q in quads:
        o = len(verts)
        verts += [v[i] for i in q]
        faces += [[o, o + 1, o + 2], [o, o + 2, o + 3]]
        uvs += [[v[q[0], 0], 0.0], [v[q[1], 0], 0.0], [v[q[2], 0], slope], [v[q[3], 0], slope]]
    for t in tris:
        o = len(verts)
        verts += [v[i] for i in t]
        faces.append([o, o + 1, o + 2])
        uvs += [[v[i, 1], v[i, 2]] for i in t]
    uv = np.asarray(uvs) * uv_scale + np.asarray(uv_offset)
    return MeshPart(_place(np.asarray(verts), rot, pos), np.asarray(faces, np.int32), uv)


def fan(
    pos: Sequence[float],
    radius: float,
    height: float,
    rng: np.random.Generator,
    *,
    fronds: int = 7,
    uv_offset: tuple[float, float] = (0.0, 0.0),
) -> MeshPart:
    """A fern: ``fronds`` arching leaves (double-sided triangles) radiating from ``pos``."""
    base = np.asarray(pos, dtype=np.float64)
    a = 2 * np.pi * np.arange(fronds) / fronds + rng.uniform(-0.3, 0.3, fronds)
    r = radius * rng.uniform(0.7, 1.0, fronds)[:, None]
    d = np.stack([np.cos(a), np.sin(a), np.zeros(fronds)], 1)
    side = np.stack([-d[:, 1], d[:, 0], np.zeros(fronds)], 1) * 0.18 * r
    mid = base + d * 0.55 * r + [0.0, 0.0, height]
    tip = base + d * r + [0.0, 0.0, height * 0.35]
    stem = np.broadcast_to(base + np.array([0.0, 0.0, 0.05]), (fronds, 3))
    verts = np.stack([stem, mid + side, mid - side, tip], 1).reshape(-1, 3)
    o = 4 * np.arange(fronds)[:, None]
    quad_faces = np.array([[0, 1, 2], [0, 2, 1], [1, 3, 2], [1, 2, 3]])
    faces = (o[:, None, :] + quad_faces[None]).reshape(-1, 3).astype(np.int32)
    uv = (verts[:, :2] - base[:2]) * 0.8 + np.asarray(uv_offset)
    return MeshPart(verts, faces, uv)


def quad(
    centre: Sequence[float],
    u: Sequence[float],
    v: Sequence[float],
    *,
    uv_offset: tuple[float, float] = (0.0, 0.0),
    uv_scale: float | tuple[float, float] = 0.5,
) -> MeshPart:
    """Rectangle ``centre +- u +- v`` (half-edge vectors, metres), facing ``u x v``.

    Texture u runs along ``u``, v along ``v`` (metres times ``uv_scale``, scalar or pair).
    """
    c, a, b = (np.asarray(x, dtype=np.float64) for x in (centre, u, v))
    verts = np.stack([c - a - b, c + a - b, c + a + b, c - a + b])
    la, lb = np.linalg.norm(a), np.linalg.norm(b)
    uv = np.array([[-la, -lb], [la, -lb], [la, lb], [-la, lb]]) * uv_scale + np.asarray(uv_offset)
    return MeshPart(verts, np.array([[0, 1, 2], [0, 2, 3]], np.int32), uv)


def ground_patch(
    pos: Sequence[float],
    radius: float,
    rng: np.random.Generator,
    *,
    sides: int = 10,
    jitter: float = 0.35,
    height: float = 0.015,
    uv_scale: float = 0.25,
) -> MeshPart:
    """Irregular flat polygon lying ``height`` m above the ground (moss, grass, mulch).

    Texture coordinates follow world x, y (times ``uv_scale``), so patches of one material
    line up with each other.
    """
    ang = np.sort(rng.uniform(0.0, 2 * np.pi, sides))
    r = radius * rng.uniform(1.0 - jitter, 1.0, sides)
    c = np.asarray(pos, dtype=np.float64)
    rim = np.stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang), np.full(sides, height)], 1)
    verts = np.concatenate([[[c[0], c[1], height]], rim], axis=0)
    k = np.arange(sides)
    faces = np.stack([np.zeros_like(k), 1 + k, 1 + (k + 1) % sides], axis=1).astype(np.int32)
    return MeshPart(verts, faces, verts[:, :2] * uv_scale)
