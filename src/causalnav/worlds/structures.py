"""Man-made things of the neighborhood: houses, cars, fences, poles, lamps, mailboxes, hydrants.

Builders work like those in :mod:`causalnav.worlds.plants`: they take a generator, a ground
position and heading, append hidden primitives (group 3) to an :class:`ObstacleList` and
return a :class:`SceneObject` in world frame. ``yaw`` (radians) turns the object's local +x
axis; houses face their local +y (towards the road).
"""

from __future__ import annotations

import numpy as np

from causalnav.worlds import geometry as geo
from causalnav.worlds.obstacles import BOX, CYLINDER, ObstacleList
from causalnav.worlds.world import SceneObject

Rng = np.random.Generator
Part = tuple[str, geo.MeshPart]


def _uv(rng: Rng) -> tuple[float, float]:
    return (float(rng.random()), float(rng.random()))


BANDS = 8  # colour bands in the swatch textures (siding, roof, paint, wood)
BAND_SCALE = 0.004  # texture units per metre across the bands: one object, one colour


def _band_u(rng: Rng) -> tuple[float, float]:
    """Texture offset at the centre of a random colour band along u."""
    return ((int(rng.integers(BANDS)) + 0.5) / BANDS, float(rng.random()))


def _band_v(rng: Rng) -> tuple[float, float]:
    """Texture offset at the centre of a random colour band along v (board textures)."""
    return (float(rng.random()), (int(rng.integers(BANDS)) + 0.5) / BANDS)


SIDING_UV = (BAND_SCALE, 0.25)  # boards 25 cm apart
ROOF_UV = (BAND_SCALE, 0.3)
PAINT_UV = (BAND_SCALE, BAND_SCALE)
BOARD_UV = (0.4, BAND_SCALE)


class _Frame:
    """Local frame at ground point ``(x, y)`` turned by ``yaw``: maps local metres to world."""

    def __init__(self, x: float, y: float, yaw: float) -> None:
        self.rot = geo.rotation_z(yaw)
        self.quat = geo.matrix_to_quat(self.rot)
        self.origin = np.array([x, y, 0.0])

    def p(self, local: list[float] | np.ndarray) -> np.ndarray:
        return self.origin + self.rot @ np.asarray(local, dtype=np.float64)

    def v(self, local: list[float] | np.ndarray) -> np.ndarray:
        return self.rot @ np.asarray(local, dtype=np.float64)

    def box(self, material: str, centre: list[float], half: list[float], uv: tuple[float, float],
            obstacles: ObstacleList | None = None, category: str = "",
            uv_scale: float | tuple[float, float] = 0.5) -> Part:
        part = geo.box(self.p(centre), half, rot=self.rot, uv_offset=uv, uv_scale=uv_scale)
        if obstacles is not None:
            obstacles.add(BOX, self.p(centre), half, category, quat=self.quat)
        return (material, part)

    def quad(self, material: str, centre: list[float], u: list[float], v: list[float],
             uv: tuple[float, float], uv_scale: float | tuple[float, float] = 0.5) -> Part:
        return (material, geo.quad(self.p(centre), self.v(u), self.v(v), uv_offset=uv,
                                   uv_scale=uv_scale))


def house(rng: Rng, x: float, y: float, yaw: float, obstacles: ObstacleList,
          width: float, depth: float, garage: int = 0, garage_width: float = 4.0) -> SceneObject:
    """A 1-2 storey house, ``width`` x ``depth`` metres, front (door) facing local +y.

    ``garage`` -1 / +1 attaches a garage ``garage_width`` metres wide on the local -x / +x side
    (0: none).
    """
    f = _Frame(x, y, yaw)
    stories = int(rng.integers(1, 3))
    wall_h = stories * rng.uniform(2.8, 3.3)
    wall = "brick" if rng.random() < 0.3 else "siding"
    roof = "red_roof" if rng.random() < 0.3 else "roof"
    hw, hd = width / 2.0, depth / 2.0
    wall_uv = _band_u(rng) if wall == "siding" else _uv(rng)
    wall_sc = SIDING_UV if wall == "siding" else 0.25
    roof_uv = _band_u(rng)
    parts: list[Part] = [f.box(wall, [0, 0, wall_h / 2], [hw, hd, wall_h / 2], wall_uv,
                               obstacles, "house", uv_scale=wall_sc)]
    # roof
    over = rng.uniform(0.3, 0.6)
    style = rng.choice(["gable", "hip", "flat"], p=[0.55, 0.3, 0.15])
    if style == "flat":
        parts.append(f.box(roof, [0, 0, wall_h + 0.15], [hw + over, hd + over, 0.15], roof_uv,
                           obstacles, "roof", uv_scale=ROOF_UV))
    else:
        rh = rng.uniform(0.35, 0.6) * min(hw, hd) + 0.5
        hip = 0.0 if style == "gable" else rng.uniform(0.4, 0.8)
        ridge_x = hw >= hd  # ridge along the long side
        rot = f.rot if ridge_x else f.rot @ geo.rotation_z(np.pi / 2)
        ax, ay = (hw, hd) if ridge_x else (hd, hw)
        parts.append((roof, geo.gable_roof(f.p([0, 0, wall_h]), ax + over, ay + over, rh, rot=rot,
                                           uv_offset=roof_uv, uv_scale=ROOF_UV, hip=hip)))
        q = geo.matrix_to_quat(rot)
        obstacles.add(BOX, f.p([0, 0, wall_h + rh / 4]), [ax + over, ay + over, rh / 4], "roof", quat=q)
        obstacles.add(BOX, f.p([0, 0, wall_h + 3 * rh / 4]), [ax + over, (ay + over) / 2, rh / 4],
                      "roof", quat=q)
        if rng.random() < 0.4:  # chimney through the roof
            cx = rng.uniform(-0.6, 0.6) * hw
            ch = wall_h + rh + 0.6
            parts.append(f.box("brick", [cx, hd * 0.3, ch / 2], [0.35, 0.35, ch / 2], _uv(rng),
                               obstacles, "house", uv_scale=0.25))
    # windows and door
    door_x = rng.uniform(-0.5, 0.5) * (hw - 1.0)
    for s in range(stories):
        zc = s * wall_h / stories + 1.6
        for face, (half_len, normal) in enumerate(((hw, 1), (hw, -1), (hd, 1), (hd, -1))):
            n_win = max(1, int(2 * half_len / 3.2))
            for k in range(n_win):
                t = (k + 0.5) / n_win * 2 - 1
                along = t * (half_len - 1.0)
                if face == 0 and s == 0 and abs(along - door_x) < 1.4:
                    continue
                # u x v must point out of the wall (back faces are culled)
                if face < 2:
                    c, u = [along, normal * (hd + 0.03), zc], [-0.6 * normal, 0, 0]
                else:
                    c, u = [normal * (hw + 0.03), along, zc], [0, 0.6 * normal, 0]
                parts.append(f.quad("glass", c, u, [0, 0, 0.65], _uv(rng)))
    parts.append(f.quad("wood", [door_x, hd + 0.03, 1.05], [-0.5, 0, 0], [0, 0, 1.05], _band_v(rng),
                        uv_scale=BOARD_UV))
    # attached garage
    if garage != 0:
        gw, gd, gh = garage_width, min(depth, rng.uniform(5.5, 7.0)), rng.uniform(2.6, 3.0)
        gx = garage * (hw + gw / 2)
        gy = hd - gd / 2
        parts.append(f.box(wall, [gx, gy, gh / 2], [gw / 2, gd / 2, gh / 2], wall_uv, obstacles,
                           "house", uv_scale=wall_sc))
        parts.append(f.box(roof, [gx, gy, gh + 0.1], [gw / 2 + 0.2, gd / 2 + 0.2, 0.1], roof_uv,
                           obstacles, "roof", uv_scale=ROOF_UV))
        parts.append(f.quad("metal", [gx, hd + 0.03, 1.1], [0.4 - gw / 2, 0, 0], [0, 0, 1.1],
                            _uv(rng)))
    return SceneObject("house", tuple(parts))


def car(rng: Rng, x: float, y: float, yaw: float, obstacles: ObstacleList,
        red: bool = False) -> SceneObject:
    """A parked car (sedan/SUV/van), nose along local +x; ``red`` paints it red (a distractor)."""
    f = _Frame(x, y, yaw)
    paint = "red_paint" if red else "car_paint"
    length, width = rng.uniform(3.8, 5.0), rng.uniform(1.7, 1.95)
    body_top = rng.uniform(0.95, 1.2)
    cab_len = length * rng.uniform(0.45, 0.7)
    cab_top = body_top + rng.uniform(0.45, 0.75)
    hl, hw = length / 2, width / 2
    uv = _band_u(rng)
    cab_x = rng.uniform(-0.15, 0.05) * length
    parts: list[Part] = [
        f.box(paint, [0, 0, (body_top + 0.3) / 2], [hl, hw, (body_top - 0.3) / 2], uv,
              uv_scale=PAINT_UV),
        f.box("glass", [cab_x, 0, (body_top + cab_top) / 2], [cab_len / 2, hw * 0.9,
              (cab_top - body_top) / 2], _uv(rng)),
        f.box(paint, [cab_x, 0, cab_top + 0.03], [cab_len / 2 + 0.02, hw * 0.92, 0.03], uv,
              uv_scale=PAINT_UV),
    ]
    wheel_rot = f.rot @ geo.rotation_zy(np.pi / 2, np.pi / 2)  # axis along local y
    for sx in (-1, 1):
        for sy in (-1, 1):
            centre = f.p([sx * (hl - 0.75), sy * (hw - 0.11) - 0.11, 0.33])
            parts.append(("rubber", geo.frustum(centre, 0.33, 0.33, 0.22, 8, rot=wheel_rot,
                                                caps=True)))
    obstacles.add(BOX, f.p([0, 0, cab_top / 2 + 0.03]), [hl, hw, cab_top / 2 + 0.03], "car",
                  quat=f.quat)
    return SceneObject("car", tuple(parts))


def fence(rng: Rng, start: np.ndarray, end: np.ndarray, obstacles: ObstacleList,
          height: float, material: str = "wood") -> SceneObject:
    """A board fence from ``start`` to ``end`` (ground points ``(2,)``), posts every <= 2.5 m."""
    vec = np.asarray(end, dtype=np.float64) - np.asarray(start, dtype=np.float64)
    length = float(np.linalg.norm(vec))
    yaw = float(np.arctan2(vec[1], vec[0]))
    f = _Frame(float(start[0]), float(start[1]), yaw)
    n = max(1, int(np.ceil(length / 2.5)))
    seg = length / n
    uv = _band_v(rng)
    parts: list[Part] = []
    for k in range(n):
        cx = (k + 0.5) * seg
        parts.append(f.box(material, [cx, 0, height / 2], [seg / 2, 0.03, height / 2], uv,
                           uv_scale=BOARD_UV))
        obstacles.add(BOX, f.p([cx, 0, height / 2 + 0.05]), [seg / 2 + 0.06, 0.06, height / 2 + 0.05],
                      "fence", quat=f.quat)
    for k in range(n + 1):
        parts.append(f.box(material, [k * seg, 0, height / 2 + 0.05], [0.06, 0.06, height / 2 + 0.05],
                           uv, uv_scale=BOARD_UV))
    return SceneObject("fence", tuple(parts))


def utility_pole(rng: Rng, x: float, y: float, yaw: float, obstacles: ObstacleList) -> SceneObject:
    """A wooden utility pole, 8-10 m, with a crossbar across local x."""
    f = _Frame(x, y, yaw)
    h = rng.uniform(8.0, 10.0)
    parts: list[Part] = [("bark", geo.frustum([x, y, 0.0], 0.16, 0.12, h, 7, uv_offset=_uv(rng)))]
    obstacles.add(CYLINDER, [x, y, h / 2], [0.16, h / 2], "pole")
    parts.append(f.box("bark", [0, 0, h - 0.6], [1.1, 0.07, 0.07], _uv(rng), obstacles, "pole"))
    return SceneObject("pole", tuple(parts))


def street_lamp(rng: Rng, x: float, y: float, yaw: float, obstacles: ObstacleList) -> SceneObject:
    """A metal street lamp, 5-6.5 m, its arm reaching along local +x."""
    f = _Frame(x, y, yaw)
    h = rng.uniform(5.0, 6.5)
    parts: list[Part] = [("metal", geo.frustum([x, y, 0.0], 0.11, 0.07, h, 6, uv_offset=_uv(rng)))]
    obstacles.add(CYLINDER, [x, y, h / 2], [0.11, h / 2], "pole")
    parts.append(f.box("metal", [0.75, 0, h], [0.8, 0.05, 0.05], _uv(rng), obstacles, "pole"))
    parts.append(f.box("concrete", [1.45, 0, h - 0.1], [0.25, 0.14, 0.08], _uv(rng)))
    return SceneObject("lamp", tuple(parts))


def mailbox(rng: Rng, x: float, y: float, yaw: float, obstacles: ObstacleList,
            red: bool = False) -> SceneObject:
    """A mailbox on a post, ~1.2 m; ``red`` boxes are distractors."""
    f = _Frame(x, y, yaw)
    parts: list[Part] = [
        f.box("wood", [0, 0, 0.5], [0.05, 0.05, 0.5], _band_v(rng), uv_scale=BOARD_UV),
        f.box("red_paint" if red else "metal", [0, 0, 1.12], [0.26, 0.13, 0.13], _band_u(rng),
              uv_scale=PAINT_UV),
    ]
    obstacles.add(BOX, f.p([0, 0, 0.63]), [0.26, 0.13, 0.63], "mailbox", quat=f.quat)
    return SceneObject("mailbox", tuple(parts))


def hydrant(rng: Rng, x: float, y: float, obstacles: ObstacleList) -> SceneObject:
    """A red fire hydrant, 0.8 m (a distractor)."""
    parts: list[Part] = [
        ("red_paint", geo.frustum([x, y, 0.0], 0.16, 0.14, 0.65, 8, uv_offset=_band_u(rng),
                                  uv_scale=PAINT_UV, caps=True)),
        ("red_paint", geo.frustum([x, y, 0.65], 0.16, 0.05, 0.15, 8, uv_offset=_band_u(rng),
                                  uv_scale=PAINT_UV)),
    ]
    obstacles.add(CYLINDER, [x, y, 0.4], [0.17, 0.4], "hydrant")
    return SceneObject("hydrant", tuple(parts))


def hedge(rng: Rng, x: float, y: float, yaw: float, length: float, obstacles: ObstacleList,
          material: str = "leaves") -> SceneObject:
    """A trimmed hedge, ``length`` m along local x, 0.7-1.3 m tall."""
    f = _Frame(x, y, yaw)
    h = rng.uniform(0.7, 1.3)
    w = rng.uniform(0.35, 0.6)
    part = f.box(material, [0, 0, h / 2], [length / 2, w, h / 2], _uv(rng), obstacles, "hedge",
                 uv_scale=0.35)
    return SceneObject("hedge", (part,))


def pavement(x0: float, x1: float, y0: float, y1: float, z: float, material: str,
             uv: tuple[float, float] = (0.0, 0.0), uv_scale: float = 0.25) -> SceneObject:
    """A flat slab (road, sidewalk, driveway) over ``[x0, x1] x [y0, y1]``, top at ``z`` metres.

    Slabs are lower than the drone ever flies and get no hidden primitive.
    """
    part = geo.box([(x0 + x1) / 2, (y0 + y1) / 2, z / 2], [(x1 - x0) / 2, (y1 - y0) / 2, z / 2],
                   uv_offset=uv, uv_scale=uv_scale)
    return SceneObject("pavement", ((material, part),))


def shed(rng: Rng, x: float, y: float, yaw: float, obstacles: ObstacleList) -> SceneObject:
    """A garden shed, 2-3.5 m on a side, 2-2.5 m to the eaves, with a small gable roof."""
    f = _Frame(x, y, yaw)
    hw, hd, h = rng.uniform(1.0, 1.75), rng.uniform(1.0, 1.5), rng.uniform(2.0, 2.5)
    wall = "wood" if rng.random() < 0.6 else "siding"
    uv, sc = (_band_v(rng), BOARD_UV) if wall == "wood" else (_band_u(rng), SIDING_UV)
    parts: list[Part] = [f.box(wall, [0, 0, h / 2], [hw, hd, h / 2], uv, obstacles, "house",
                               uv_scale=sc)]
    rh = rng.uniform(0.5, 0.9)
    roof = "red_roof" if rng.random() < 0.25 else "roof"
    parts.append((roof, geo.gable_roof(f.p([0, 0, h]), hw + 0.2, hd + 0.2, rh, rot=f.rot,
                                       uv_offset=_band_u(rng), uv_scale=ROOF_UV)))
    obstacles.add(BOX, f.p([0, 0, h + rh / 2]), [hw + 0.2, hd + 0.2, rh / 2], "roof", quat=f.quat)
    parts.append(f.quad("wood", [0, hd + 0.02, 0.95], [-0.45, 0, 0], [0, 0, 0.95], _band_v(rng),
                        uv_scale=BOARD_UV))
    return SceneObject("shed", tuple(parts))


def bins(rng: Rng, x: float, y: float, obstacles: ObstacleList) -> SceneObject:
    """One to three wheelie bins (1.1 m) in a row along x."""
    parts: list[Part] = []
    for k in range(int(rng.integers(1, 4))):
        bx = x + 0.7 * k
        parts.append(("car_paint", geo.frustum([bx, y, 0.0], 0.3, 0.34, 1.0, 8,
                                               uv_offset=_band_u(rng), uv_scale=PAINT_UV, caps=True)))
        obstacles.add(CYLINDER, [bx, y, 0.55], [0.35, 0.55], "bin")
    return SceneObject("bins", tuple(parts))
