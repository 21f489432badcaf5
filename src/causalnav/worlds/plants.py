"""Trees, shrubs, ferns, rocks and logs: one visible object plus its hidden primitives each.

Every builder takes a generator, a ground position ``(x, y)`` in metres and an
:class:`ObstacleList` to which it appends the primitives that stand in for it in collisions
and ray casts (group 3), and returns a :class:`SceneObject` whose meshes are in world frame.
Visual and hidden shapes are kept close: trunks are cylinders of the base radius, conical
crown layers are cylinders of ~70 % of the layer radius, blob crowns and shrubs are ellipsoids.
"""

from __future__ import annotations

import numpy as np

from causalnav.worlds import geometry as geo
from causalnav.worlds.obstacles import CYLINDER, ELLIPSOID, ObstacleList
from causalnav.worlds.world import SceneObject

Rng = np.random.Generator


def _uv(rng: Rng) -> tuple[float, float]:
    """A random texture offset, so objects of one material get different tints."""
    return (float(rng.random()), float(rng.random()))


def _trunk(rng: Rng, x: float, y: float, radius: float, height: float, material: str,
           obstacles: ObstacleList, sides: int = 8, flare: bool = False) -> list[tuple[str, geo.MeshPart]]:
    parts = [(material, geo.frustum([x, y, 0.0], radius, radius * 0.35, height, sides,
                                    uv_offset=_uv(rng), uv_scale=0.6))]
    obstacles.add(CYLINDER, [x, y, height / 2.0], [radius, height / 2.0], "trunk")
    if flare:
        fh = min(1.5, 0.1 * height)
        parts.append((material, geo.frustum([x, y, 0.0], radius * 1.35, radius, fh, sides,
                                            uv_offset=_uv(rng), uv_scale=0.6)))
        obstacles.add(CYLINDER, [x, y, fh / 2.0], [radius * 1.35, fh / 2.0], "trunk")
    return parts


def _cone_layers(rng: Rng, x: float, y: float, z0: float, z1: float, r_max: float, layers: int,
                 material: str, obstacles: ObstacleList, sides: int = 9) -> list[tuple[str, geo.MeshPart]]:
    """Stacked cones from ``z0`` to ``z1``, radius shrinking with height (a conifer crown)."""
    parts = []
    span = z1 - z0
    step = span / layers
    for k in range(layers):
        zb = z0 + k * step
        frac = 1.0 - k / layers
        r = max(0.5, r_max * (0.3 + 0.7 * frac) * rng.uniform(0.85, 1.1))
        h = min(step * 2.2, z1 - zb)
        cone = geo.frustum([x + rng.normal(0, 0.08 * r), y + rng.normal(0, 0.08 * r), zb], r, 0.0,
                           h, sides, uv_offset=_uv(rng), uv_scale=0.4)
        parts.append((material, cone))
        ch = 0.55 * h  # the lower, wide part of the cone
        obstacles.add(CYLINDER, [x, y, zb + ch / 2.0], [0.72 * r, ch / 2.0], "crown")
    return parts


def redwood(rng: Rng, x: float, y: float, obstacles: ObstacleList, scale: float = 1.0) -> SceneObject:
    """A tall redwood: 22-40 m, thick reddish trunk with flare, narrow layered crown high up."""
    h = rng.uniform(22.0, 40.0) * scale
    r = rng.uniform(0.45, 1.05) * np.sqrt(scale)
    parts = _trunk(rng, x, y, r, h * 0.92, "redwood_bark", obstacles, sides=10, flare=True)
    z0 = h * rng.uniform(0.35, 0.55)
    parts += _cone_layers(rng, x, y, z0, h, rng.uniform(2.5, 4.5), int(rng.integers(4, 8)),
                          "conifer", obstacles)
    return SceneObject("redwood", tuple(parts))


def fir(rng: Rng, x: float, y: float, obstacles: ObstacleList,
        height: tuple[float, float] = (10.0, 24.0),
        crown_base: tuple[float, float] = (3.2, 6.0)) -> SceneObject:
    """A fir/spruce: 10-24 m, slim trunk, conical crown from 3-6 m up (by default)."""
    h = rng.uniform(*height)
    r = rng.uniform(0.22, 0.45) * min(1.0, h / 10.0)
    parts = _trunk(rng, x, y, r, h * 0.9, "bark", obstacles, sides=7)
    z0 = rng.uniform(*crown_base)
    r_max = rng.uniform(1.6, 3.0) * min(1.0, 0.3 + h / 14.0)
    parts += _cone_layers(rng, x, y, z0, h, r_max, int(rng.integers(4, 7)), "conifer", obstacles,
                          sides=8)
    return SceneObject("fir", tuple(parts))


def _crown_blobs(rng: Rng, h: float, style: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre offset (3,), semi-axes (3,)) of the blobs of a broadleaf crown ``h`` m tall."""
    blobs = []
    if style == "columnar":  # poplar / cypress: one tall narrow crown
        rz = min(rng.uniform(3.0, 6.0), (h - 3.5) / 2)
        rx = rng.uniform(1.0, 1.7)
        blobs.append((np.array([0.0, 0.0, h - rz]), np.array([rx, rx * rng.uniform(0.85, 1.0), rz])))
    elif style == "spreading":  # oak-like: a wide, flat crown of a few lobes
        crown_r = rng.uniform(3.5, 5.0)
        for _ in range(int(rng.integers(2, 4))):
            rz = rng.uniform(1.4, 2.2)
            off = rng.normal(0.0, 0.3 * crown_r, 2)
            cz = max(3.5 + rz, h - rz * rng.uniform(1.0, 1.4))
            blobs.append((np.array([off[0], off[1], cz]),
                          np.array([crown_r * rng.uniform(0.7, 1.0), crown_r * rng.uniform(0.7, 1.0), rz])))
    else:  # clustered: 2-4 lumpy blobs
        crown_r = rng.uniform(2.0, 4.0)
        for _ in range(int(rng.integers(2, 5))):
            rz = rng.uniform(1.4, 2.8)
            off = rng.normal(0.0, 0.35 * crown_r, 2)
            cz = max(3.5 + rz, h - rz * rng.uniform(0.9, 1.6))
            blobs.append((np.array([off[0], off[1], cz]),
                          np.array([crown_r * rng.uniform(0.6, 1.0), crown_r * rng.uniform(0.6, 1.0), rz])))
    return blobs


def broadleaf(rng: Rng, x: float, y: float, obstacles: ObstacleList, red: bool = False,
              height: tuple[float, float] = (8.0, 18.0)) -> SceneObject:
    """A deciduous tree: 8-18 m, a clustered, columnar or spreading crown >= 3.5 m up.

    The trunk reaches into the lowest crown blob. ``red`` gives it autumn-red leaves
    (a distractor).
    """
    h = rng.uniform(*height)
    r = rng.uniform(0.18, 0.4)
    style = str(rng.choice(["clustered", "columnar", "spreading"], p=[0.6, 0.15, 0.25]))
    blobs = _crown_blobs(rng, h, style)
    trunk_h = min(c[2] for c, _ in blobs)
    parts = _trunk(rng, x, y, r * (1.3 if style == "spreading" else 1.0), trunk_h, "bark",
                   obstacles, sides=7)
    material = "red_leaves" if red else "leaves"
    for off, radii in blobs:
        c = [x + off[0], y + off[1], off[2]]
        parts.append((material, geo.blob(c, radii, rng, lon=8, lat=5, jitter=0.15,
                                         uv_offset=_uv(rng))))
        obstacles.add(ELLIPSOID, c, radii * 0.92, "crown")
    return SceneObject("broadleaf", tuple(parts))


def shrub(rng: Rng, x: float, y: float, obstacles: ObstacleList, material: str = "leaves",
          max_height: float = 1.2) -> SceneObject:
    """A low shrub of 1-3 blobs, at most ``max_height`` metres tall."""
    parts = []
    for _ in range(int(rng.integers(1, 4))):
        rz = rng.uniform(0.3, max_height / 2.0)
        rx, ry = rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.2)
        off = rng.normal(0.0, 0.4, 2)
        c = [x + off[0], y + off[1], rz * 0.9]
        parts.append((material, geo.blob(c, [rx, ry, rz], rng, lon=7, lat=4, jitter=0.2,
                                         uv_offset=_uv(rng))))
        obstacles.add(ELLIPSOID, c, [rx * 0.9, ry * 0.9, rz * 0.9], "bush")
    return SceneObject("shrub", tuple(parts))


def fern(rng: Rng, x: float, y: float, obstacles: ObstacleList) -> SceneObject:
    """A fern: arching fronds 0.5-1.2 m long, 0.3-0.7 m tall."""
    r = rng.uniform(0.5, 1.2)
    h = rng.uniform(0.3, 0.7)
    part = geo.fan([x, y, 0.0], r, h, rng, fronds=int(rng.integers(5, 9)), uv_offset=_uv(rng))
    obstacles.add(ELLIPSOID, [x, y, h * 0.5], [0.75 * r, 0.75 * r, h * 0.55], "fern")
    return SceneObject("fern", (("leaves", part),))


def rock(rng: Rng, x: float, y: float, obstacles: ObstacleList, red: bool = False) -> SceneObject:
    """A boulder, 0.4-2 m across, partly sunk into the ground; ``red`` = red sandstone."""
    rx = rng.uniform(0.4, 2.0)
    radii = [rx, rx * rng.uniform(0.6, 1.0), rx * rng.uniform(0.4, 0.8)]
    c = [x, y, radii[2] * rng.uniform(0.2, 0.6)]
    rot = geo.rotation_z(rng.uniform(0, 2 * np.pi))
    part = geo.blob(c, radii, rng, lon=7, lat=5, jitter=0.25, uv_offset=_uv(rng), rot=rot)
    obstacles.add(ELLIPSOID, c, np.asarray(radii) * 0.9, "rock", quat=geo.matrix_to_quat(rot))
    return SceneObject("rock", (("red_rock" if red else "rock", part),))


def log(rng: Rng, x: float, y: float, obstacles: ObstacleList, material: str = "bark",
        yaw: float | None = None, max_length: float = 9.0) -> SceneObject:
    """A fallen log lying on the ground, 3-``max_length`` m long, 0.25-0.5 m radius, heading
    ``yaw`` (radians; random when None)."""
    r = rng.uniform(0.25, 0.5)
    length = rng.uniform(3.0, max(3.0, max_length))
    heading = rng.uniform(0, 2 * np.pi) if yaw is None else yaw
    rot = geo.rotation_zy(heading, np.pi / 2)
    axis = rot[:, 2]
    start = np.array([x, y, r]) - axis * length / 2.0
    part = geo.frustum(start, r, r * 0.85, length, 8, rot=rot, uv_offset=_uv(rng), caps=True)
    obstacles.add(CYLINDER, [x, y, r], [r, length / 2.0], "log", quat=geo.matrix_to_quat(rot))
    return SceneObject("log", ((material, part),))


def stump(rng: Rng, x: float, y: float, obstacles: ObstacleList) -> SceneObject:
    """A cut stump, 0.3-1 m tall."""
    r = rng.uniform(0.3, 0.8)
    h = rng.uniform(0.3, 1.0)
    part = geo.frustum([x, y, 0.0], r * 1.1, r, h, 9, uv_offset=_uv(rng), caps=True)
    obstacles.add(CYLINDER, [x, y, h / 2.0], [r * 1.1, h / 2.0], "stump")
    return SceneObject("stump", (("redwood_bark", part),))


def flower_bed(rng: Rng, x: float, y: float, obstacles: ObstacleList, red: bool = True) -> SceneObject:
    """A mulched bed, 1-2 m across, with 5-10 low flower clumps (red ones are distractors)."""
    radius = rng.uniform(1.0, 2.0)
    parts = [("bark", geo.ground_patch([x, y], radius, rng, sides=9, jitter=0.2, height=0.03))]
    material = "red_leaves" if red else "leaves"
    for _ in range(int(rng.integers(5, 11))):
        a, d = rng.uniform(0, 2 * np.pi), radius * np.sqrt(rng.uniform(0.0, 0.6))
        r = rng.uniform(0.15, 0.3)
        c = [x + d * np.cos(a), y + d * np.sin(a), r * 0.8]
        parts.append((material, geo.blob(c, [r, r, r * 0.9], rng, lon=5, lat=3, jitter=0.25,
                                         uv_offset=_uv(rng))))
    obstacles.add(ELLIPSOID, [x, y, 0.25], [radius * 0.8, radius * 0.8, 0.3], "bush")
    return SceneObject("flower_bed", tuple(parts))
