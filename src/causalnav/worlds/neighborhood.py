"""``Neighborhood-v0``: suburban streets with houses, yards, fences, cars, poles and street trees.

Layout: parallel streets along x (one every ~56 m) and one cross street along y. Each street
has sidewalks and a grass verge with street trees, lamps and utility poles; houses stand on
lots along both sides, facing the street, with driveways, hedges, shrubs, mailboxes, backyard
trees, sheds and fences on the back lot lines. Cars park along the curbs and in driveways.
A belt of woodland surrounds the flyable area so that views do not end in a void.
Distractors: red cars, red mailboxes, red hydrants, red-tiled roofs, brick, autumn-red trees.
"""

from __future__ import annotations

import numpy as np

from causalnav.worlds import plants, structures
from causalnav.worlds.obstacles import ObstacleList
from causalnav.worlds.registry import register_world
from causalnav.worlds.spec import WorldSpec
from causalnav.worlds.world import MaterialDef, SceneObject, World, random_lighting

NEIGHBORHOOD_MATERIALS = (
    MaterialDef("grass", "grass"),
    MaterialDef("asphalt", "asphalt"),
    MaterialDef("concrete", "concrete"),
    MaterialDef("siding", "siding"),
    MaterialDef("brick", "brick"),
    MaterialDef("roof", "roof"),
    MaterialDef("red_roof", "red_roof"),
    MaterialDef("glass", "glass", specular=0.6, shininess=0.8),
    MaterialDef("wood", "wood"),
    MaterialDef("car_paint", "car_paint", specular=0.5, shininess=0.6),
    MaterialDef("red_paint", "red_paint", specular=0.4, shininess=0.5),
    MaterialDef("rubber", "rubber"),
    MaterialDef("metal", "metal", specular=0.4, shininess=0.5),
    MaterialDef("leaves", "leaves"),
    MaterialDef("red_leaves", "red_leaves"),
    MaterialDef("conifer", "conifer"),
    MaterialDef("bark", "bark"),
)

ROAD_HALF = 3.8  # metres, half the carriageway
VERGE = 1.6  # grass strip between curb and sidewalk
WALK = 1.8  # sidewalk width
STREET_SPACING = 56.0  # metres between parallel streets (2 streets in a 140 m world)


def _stream(spec: WorldSpec, name: int) -> np.random.Generator:
    return np.random.default_rng([spec.seed, 2002, name])


def _segments(lo: float, hi: float, holes: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """``[lo, hi]`` minus the intervals ``centre +- half`` in ``holes``, as ``(a, b)`` pieces."""
    pieces, start = [], lo
    for c, w in sorted(holes):
        if c - w > start:
            pieces.append((start, min(c - w, hi)))
        start = max(start, c + w)
    if start < hi:
        pieces.append((start, hi))
    return pieces


def _street_objects(rng: np.random.Generator, axis: int, offset: float, lo: float, hi: float,
                    obstacles: ObstacleList, density: float, skip: list[tuple[float, float]],
                    yields: bool = False) -> list[SceneObject]:
    """Road surface, sidewalks, verge furniture and parked cars of one street.

    ``axis`` 0: the street runs along x at ``y = offset``; 1: along y at ``x = offset``.
    ``skip`` lists ``(centre, half_width)`` intervals along the street (crossings) kept free;
    a street that ``yields`` has no asphalt of its own inside the crossings.
    """

    def xy(along: float, across: float) -> tuple[float, float]:
        return (along, offset + across) if axis == 0 else (offset + across, along)

    def rect(a0: float, a1: float, c0: float, c1: float, z: float, mat: str) -> SceneObject:
        (x0, y0), (x1, y1) = xy(a0, c0), xy(a1, c1)
        return structures.pavement(min(x0, x1), max(x0, x1), min(y0, y1), max(y0, y1), z, mat,
                                   uv=(float(rng.random()), float(rng.random())))

    yaw_along = 0.0 if axis == 0 else np.pi / 2
    # where the crossing streets' carriageways are: sidewalks stop at their curbs, and a
    # street that yields leaves the intersection's asphalt to the other (no overlapping slabs)
    carriageways = [(c, ROAD_HALF) for c, _ in skip]
    road_holes = carriageways if yields else []
    objs = [rect(a0, a1, -ROAD_HALF, ROAD_HALF, 0.02, "asphalt")
            for a0, a1 in _segments(lo, hi, road_holes)]
    for side in (-1, 1):
        c0 = side * (ROAD_HALF + VERGE)
        walk_z = 0.075 if yields else 0.08  # where sidewalks cross, the other street's is on top
        objs += [rect(a0, a1, c0, c0 + side * WALK, walk_z, "concrete")
                 for a0, a1 in _segments(lo, hi, carriageways)]
    # dashed centre line
    for a in np.arange(lo + 1.0, hi - 3.0, 6.0):
        if not any(abs(a - c) < w for c, w in skip):
            objs.append(rect(a, a + 3.0, -0.08, 0.08, 0.03, "concrete"))

    def free(a: float, margin: float) -> bool:
        return lo + margin < a < hi - margin and not any(abs(a - c) < w + margin for c, w in skip)

    verge = ROAD_HALF + VERGE / 2
    for side in (-1, 1):
        # street trees in the verge
        for a in np.arange(lo + rng.uniform(4, 12), hi, rng.uniform(11, 17) / density):
            if free(a, 3.0):
                x, y = xy(a + rng.uniform(-1, 1), side * verge)
                objs.append(plants.broadleaf(rng, x, y, obstacles, red=rng.random() < 0.1,
                                             height=(7.0, 13.0)))
        # lamps on one side, utility poles on the other
        for a in np.arange(lo + rng.uniform(5, 15), hi, rng.uniform(24, 32)):
            if free(a, 4.0):
                x, y = xy(a + 4.0, side * (ROAD_HALF + 0.4))
                yaw = yaw_along - side * np.pi / 2  # arm over the road
                if side > 0:
                    objs.append(structures.street_lamp(rng, x, y, yaw, obstacles))
                else:
                    objs.append(structures.utility_pole(rng, x, y, yaw_along, obstacles))
        # parked cars along the curb
        a = lo + rng.uniform(3, 10)
        while a < hi:
            length = 6.0
            if free(a, 4.0) and rng.random() < 0.35 * density:
                x, y = xy(a, side * (ROAD_HALF - 1.2))
                heading = yaw_along + (0.0 if side < 0 else np.pi)
                objs.append(structures.car(rng, x, y, heading + rng.normal(0, 0.03), obstacles,
                                           red=rng.random() < 0.2))
            a += length + rng.uniform(0.5, 8.0)
        # a hydrant or two
        for a in rng.uniform(lo, hi, 2):
            if free(a, 3.0) and rng.random() < 0.6:
                x, y = xy(a, side * (ROAD_HALF + 0.5))
                objs.append(structures.hydrant(rng, x, y, obstacles))
    return objs


def _lots(rng: np.random.Generator, offset: float, side: int, lo: float, hi: float,
          depth: float, obstacles: ObstacleList, density: float,
          skip: list[tuple[float, float]]) -> list[SceneObject]:
    """Houses and yards on one side (``side`` = +-1) of the street along x at ``y = offset``."""
    objs: list[SceneObject] = []
    front = offset + side * (ROAD_HALF + VERGE + WALK)  # lot line at the sidewalk
    back = front + side * depth
    x = lo + rng.uniform(0, 4)
    while x < hi - 12:
        lot_w = max(13.0, rng.uniform(15.0, 22.0) / np.sqrt(density))
        x0, x1 = x, min(x + lot_w, hi)
        x = x1
        if any(abs(c - x0) < w + 1 or abs(c - x1) < w + 1 or x0 < c < x1 for c, w in skip):
            continue
        if x1 - x0 < 12:
            continue
        cx = (x0 + x1) / 2
        hw = min(rng.uniform(8.0, 13.0), x1 - x0 - 5.0) / 2
        hd = rng.uniform(7.0, 10.0) / 2
        setback = rng.uniform(5.0, 9.0)
        hx = cx + rng.uniform(-1, 1) * max(0.0, (x1 - x0) / 2 - hw - 3.5)
        hy = front + side * (setback + hd)
        yaw = 0.0 if side < 0 else np.pi  # local +y (the door) faces the street
        # an attached garage where the lot leaves room for it (world side gs), the driveway to it
        gs = 1 if rng.random() < 0.5 else -1
        room = (x1 - (hx + hw)) if gs > 0 else ((hx - hw) - x0)
        gw = min(rng.uniform(3.2, 6.0), room - 1.5)
        has_garage = rng.random() < 0.6 and gw >= 3.2
        local_side = (gs if yaw == 0.0 else -gs) if has_garage else 0
        objs.append(structures.house(rng, hx, hy, yaw + rng.normal(0, 0.02), obstacles, 2 * hw,
                                     2 * hd, garage=local_side, garage_width=gw))
        # driveway and walk
        dx = hx + gs * (hw + (gw / 2 if has_garage else 1.8))
        y_a, y_b = sorted((front, hy - side * hd))
        objs.append(structures.pavement(dx - 1.5, dx + 1.5, y_a, y_b, 0.04, "concrete"))
        # a car parked in some driveways, bins beside it
        drive_len = abs(y_b - y_a)
        if rng.random() < 0.4 and drive_len > 6.5:
            cy = (hy - side * hd) - side * rng.uniform(2.8, max(2.9, drive_len - 3.0))
            objs.append(structures.car(rng, dx, cy, np.pi / 2 + rng.normal(0, 0.05), obstacles,
                                       red=rng.random() < 0.2))
        if rng.random() < 0.5:
            objs.append(structures.bins(rng, dx + 2.0, hy - side * (hd + 0.8), obstacles))
        # mailbox at the lot front
        objs.append(structures.mailbox(rng, dx + 2.2, front + side * 0.6, yaw, obstacles,
                                       red=rng.random() < 0.35))
        # shrubs / hedge in front of the house
        if rng.random() < 0.5:
            objs.append(structures.hedge(rng, hx, hy - side * (hd + 1.2), 0.0, 2 * hw * 0.8,
                                         obstacles, "red_leaves" if rng.random() < 0.2 else "leaves"))
        else:
            for sx in rng.uniform(-hw, hw, int(rng.integers(2, 5))):
                objs.append(plants.shrub(rng, hx + sx, hy - side * (hd + 1.3), obstacles,
                                         material="red_leaves" if rng.random() < 0.25 else "leaves"))
        # flower beds in some front yards
        for _ in range(int(rng.integers(0, 3))):
            fx = hx + rng.uniform(-hw, hw)
            fy = front + side * rng.uniform(2.0, max(2.1, setback - 2.5))
            if abs(fx - dx) > 3.5:
                objs.append(plants.flower_bed(rng, fx, fy, obstacles, red=rng.random() < 0.5))
        # a garden shed in some backyards
        yard = depth - setback - 2 * hd
        shed_at = (np.inf, np.inf)
        if rng.random() < 0.4 and yard > 7.0:
            sx = rng.uniform(x0 + 3, x1 - 3)
            sy = back - side * rng.uniform(2.2, 3.0)
            objs.append(structures.shed(rng, sx, sy, yaw + np.pi, obstacles))
            shed_at = (sx, sy)
        # backyard trees
        for _ in range(int(rng.integers(0, 3))):
            tx = rng.uniform(x0 + 3, x1 - 3)
            ty = hy + side * (hd + rng.uniform(4.0, max(4.5, depth - setback - 2 * hd - 3)))
            if abs(ty - back) < 2.5 or np.hypot(tx - shed_at[0], ty - shed_at[1]) < 3.5:
                continue
            if rng.random() < 0.4:
                objs.append(plants.fir(rng, tx, ty, obstacles))
            else:
                objs.append(plants.broadleaf(rng, tx, ty, obstacles, red=rng.random() < 0.15))
        # fences: back line and one side line
        fh = rng.uniform(1.0, 1.8)
        objs.append(structures.fence(rng, np.array([x0, back]), np.array([x1, back]), obstacles, fh))
        side_x = x1 - 0.5
        y_start = hy + side * hd
        if abs(back - y_start) > 3:
            objs.append(structures.fence(rng, np.array([side_x, y_start]), np.array([side_x, back]),
                                         obstacles, fh))
    return objs


def _tree_line(rng: np.random.Generator, half: float, obstacles: ObstacleList) -> list[SceneObject]:
    """A belt of woodland just outside the flyable bounds, so the view does not end in a void."""
    objs: list[SceneObject] = []
    for row_lo, row_hi in ((3.0, 7.0), (9.0, 14.0)):
        for side in range(4):
            along = np.arange(-half - row_hi, half + row_hi, 9.0) + rng.uniform(-3.0, 3.0)
            for a in along:
                off = half + rng.uniform(row_lo, row_hi)
                x, y = [(a, off), (a, -off), (off, a), (-off, a)][side]
                if rng.random() < 0.4:
                    objs.append(plants.fir(rng, x, y, obstacles))
                else:
                    objs.append(plants.broadleaf(rng, x, y, obstacles, red=rng.random() < 0.1))
    return objs


@register_world("neighborhood", "Neighborhood-v0", "Neighborhood-v1")
def build_neighborhood(spec: WorldSpec) -> World:
    """Generate the neighborhood of ``spec`` (see module docstring)."""
    half = spec.size / 2.0
    obstacles = ObstacleList()
    objects: list[SceneObject] = []
    rng = _stream(spec, 0)
    n_streets = max(2, round(spec.size / STREET_SPACING))
    spacing = spec.size / n_streets
    street_y = (np.arange(n_streets) + 0.5) * spacing - half + rng.uniform(-3, 3, n_streets)
    cross_x = float(rng.uniform(-0.3, 0.3) * half)
    cross_half = ROAD_HALF + VERGE + WALK
    lot_depth = spacing / 2 - cross_half - 0.5

    rng = _stream(spec, 1)
    skip_x = [(cross_x, cross_half)]
    for y in street_y:
        objects += _street_objects(rng, 0, float(y), -half, half, obstacles, spec.density, skip_x)
    skip_y = [(float(y), cross_half) for y in street_y]
    objects += _street_objects(rng, 1, cross_x, -half, half, obstacles, spec.density, skip_y,
                               yields=True)

    rng = _stream(spec, 2)
    for y in street_y:
        for side in (-1, 1):
            objects += _lots(rng, float(y), side, -half, half, lot_depth, obstacles,
                             spec.density, skip_x)

    objects += _tree_line(_stream(spec, 4), half, obstacles)
    lighting = random_lighting(_stream(spec, 3), warm=0.4)
    return World(
        spec=spec,
        objects=tuple(objects),
        obstacles=obstacles.build(),
        materials=NEIGHBORHOOD_MATERIALS,
        ground_material="grass",
        ground_tile=5.0,
        lighting=lighting,
        bounds=(-half, half, -half, half),
    )
