"""``Forest-v0`` ("RedWood Forest"): redwoods, firs and broadleaf trees with undergrowth.

Layout: trees on a jittered grid (one candidate per ~6 m cell, so trunks keep flyable gaps),
thinned by a few clearings and by a low-frequency noise field; tree species vary by patch.
Undergrowth (shrubs, ferns), rocks, logs and stumps fill the gaps, kept away from trunks.
Distractors: autumn-red broadleaf trees and shrubs, red sandstone rocks, redwood bark.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from causalnav.worlds import geometry as geo
from causalnav.worlds import plants
from causalnav.worlds.obstacles import ObstacleList
from causalnav.worlds.registry import register_world
from causalnav.worlds.spec import WorldSpec
from causalnav.worlds.textures import periodic_noise
from causalnav.worlds.world import MaterialDef, SceneObject, World, random_lighting

FOREST_MATERIALS = (
    MaterialDef("forest_floor", "forest_floor"),
    MaterialDef("moss", "grass"),
    MaterialDef("redwood_bark", "redwood_bark"),
    MaterialDef("bark", "bark"),
    MaterialDef("conifer", "conifer"),
    MaterialDef("leaves", "leaves"),
    MaterialDef("red_leaves", "red_leaves"),
    MaterialDef("rock", "rock", specular=0.1),
    MaterialDef("red_rock", "red_rock", specular=0.1),
)

CELL = 6.0  # metres between tree candidates at density 1
EDGE = 12.0  # metres of trees (no undergrowth) beyond the flyable bounds on every side


def _stream(spec: WorldSpec, name: int) -> np.random.Generator:
    return np.random.default_rng([spec.seed, 1001, name])


def _field(rng: np.random.Generator, half: float, cells: int = 4
           ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A smooth random field over ``[-half, half]^2``: ``f(x, y) -> [0, 1]`` (vectorised)."""
    grid = periodic_noise(rng, 64, cells)

    def f(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        i = np.clip(((x + half) / (2 * half) * 63).astype(int), 0, 63)
        j = np.clip(((y + half) / (2 * half) * 63).astype(int), 0, 63)
        return grid[i, j]

    return f


def _log_pose(pts: np.ndarray, tree: cKDTree | None, x: float, y: float) -> tuple[float | None, float]:
    """Heading across the nearest trunk's direction and a length that stays clear of trunks."""
    if tree is None or len(pts) < 2:
        return None, 9.0
    dist, near = tree.query([x, y], k=2)
    away = pts[near[0]] - [x, y]
    return float(np.arctan2(away[1], away[0]) + np.pi / 2), float(min(9.0, 2 * dist[1] - 2.0))


@register_world("forest", "Forest-v0", "Forest-v1")
def build_forest(spec: WorldSpec) -> World:
    """Generate the forest of ``spec`` (see module docstring)."""
    half = spec.size / 2.0
    obstacles = ObstacleList()
    objects: list[SceneObject] = []

    # clearings: open circles where no tree stands (undergrowth only)
    rng = _stream(spec, 0)
    n_clear = int(rng.integers(4, 8))
    clear_c = rng.uniform(-half * 0.85, half * 0.85, (n_clear, 2))
    clear_r = rng.uniform(6.0, 14.0, n_clear)

    # tree candidates on a jittered grid, continuing EDGE metres beyond the flyable bounds so
    # the forest does not end at the world's edge
    cell = CELL / np.sqrt(spec.density)
    outer = half + EDGE
    n = int(np.floor(2 * outer / cell))
    gx, gy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    base = (np.stack([gx.ravel(), gy.ravel()], 1) + 0.5) * cell - outer
    rng = _stream(spec, 1)
    pts = base + rng.uniform(-0.22, 0.22, base.shape) * cell
    keep = rng.random(len(pts)) < 0.9
    d_clear = np.linalg.norm(pts[:, None, :] - clear_c[None], axis=2)
    keep &= np.all(d_clear > clear_r[None], axis=1)
    sparse = _field(_stream(spec, 2), outer)(pts[:, 0], pts[:, 1])
    keep &= sparse < 0.8  # thin patches
    pts = pts[keep]

    species_field = _field(_stream(spec, 3), outer, cells=4)(pts[:, 0], pts[:, 1])
    rng = _stream(spec, 4)
    roll = rng.random(len(pts))
    trunk_r = np.zeros(len(pts))
    for k, (x, y) in enumerate(pts):
        p_red = 0.25 + 0.45 * species_field[k]  # redwood groves where the field is high
        if roll[k] < p_red:
            obj = plants.redwood(rng, x, y, obstacles)
            trunk_r[k] = 1.4
        elif roll[k] < p_red + 0.3:
            obj = plants.fir(rng, x, y, obstacles)
            trunk_r[k] = 0.5
        else:
            obj = plants.broadleaf(rng, x, y, obstacles, red=rng.random() < 0.15)
            trunk_r[k] = 0.5
        objects.append(obj)

    # undergrowth, rocks, logs, stumps: away from trunks
    tree_tree = cKDTree(pts) if len(pts) else None
    area = spec.size**2 * spec.density
    rng = _stream(spec, 5)

    def free_spots(count: int, gap: float) -> np.ndarray:
        cand = rng.uniform(-half + 1.0, half - 1.0, (count, 2))
        if tree_tree is None:
            return cand
        d, i = tree_tree.query(cand)
        return cand[d > trunk_r[i] + gap]

    for x, y in free_spots(int(area * 0.007), 1.5):
        u = rng.random()
        material = "red_leaves" if u < 0.2 else ("conifer" if u < 0.45 else "leaves")
        objects.append(plants.shrub(rng, x, y, obstacles, material=material))
    for x, y in free_spots(int(area * 0.02), 0.8):
        objects.append(plants.fern(rng, x, y, obstacles))
    for x, y in free_spots(int(area * 0.0008), 2.5):  # young firs, green to the ground
        objects.append(plants.fir(rng, x, y, obstacles, height=(3.5, 7.0), crown_base=(0.6, 1.5)))
    for x, y in free_spots(int(area * 0.005), 2.0):
        objects.append(plants.rock(rng, x, y, obstacles, red=rng.random() < 0.3))
    for x, y in free_spots(int(area * 0.0008), 2.0):
        yaw, length = _log_pose(pts, tree_tree, x, y)
        objects.append(plants.log(rng, x, y, obstacles, yaw=yaw, max_length=length,
                                  material="redwood_bark" if rng.random() < 0.5 else "bark"))
    for x, y in free_spots(int(area * 0.0006), 1.5):
        objects.append(plants.stump(rng, x, y, obstacles))

    # moss and grass patches break up the tiled floor; clearings are grassy
    rng = _stream(spec, 7)
    for _ in range(int(area * 0.003)):
        c = rng.uniform(-outer, outer, 2)
        objects.append(SceneObject("ground", (("moss", geo.ground_patch(
            c, rng.uniform(1.5, 6.0), rng, height=rng.uniform(0.01, 0.02))),)))
    for c, r in zip(clear_c, clear_r, strict=True):
        objects.append(SceneObject("ground", (("moss", geo.ground_patch(
            c, r * 0.9, rng, sides=14, jitter=0.25, height=0.025)),)))

    lighting = random_lighting(_stream(spec, 6), warm=0.55)
    return World(
        spec=spec,
        objects=tuple(objects),
        obstacles=obstacles.build(),
        materials=FOREST_MATERIALS,
        ground_material="forest_floor",
        ground_tile=4.0,
        lighting=lighting,
        bounds=(-half, half, -half, half),
    )
