"""Layout properties the tasks rely on: room to fly low, crowns up high, red distractors."""

from __future__ import annotations

import numpy as np

from causalnav.worlds import CATEGORIES, World
from causalnav.worlds.textures import make_texture

RED_MATERIALS = {"red_leaves", "red_rock", "red_paint", "red_roof"}


def _cat(world: World, *names: str) -> np.ndarray:
    return np.isin(world.obstacles.category, [CATEGORIES.index(n) for n in names])


def test_there_is_room_to_fly_at_1_to_5_m(world: World) -> None:
    rng = np.random.default_rng(0)
    xmin, xmax, ymin, ymax = world.bounds
    for z in (1.5, 3.0, 5.0):
        pts = np.stack([rng.uniform(xmin, xmax, 4000), rng.uniform(ymin, ymax, 4000),
                        np.full(4000, z)], 1)
        assert (~world.occupied(pts, margin=1.0)).mean() > 0.5, z


def test_undergrowth_stays_low_and_crowns_start_high(world: World) -> None:
    lo, hi = world.obstacles.aabb()
    low = _cat(world, "bush", "fern", "rock", "log", "stump")
    assert low.sum() > 0 or world.spec.kind != "forest"
    assert np.all(hi[low, 2] <= 2.6)
    crowns = _cat(world, "crown")
    # most crown primitives begin above the drone's flight band
    assert np.mean(lo[crowns, 2] > 3.0) > 0.9


def test_red_distractors_are_red_and_present(world: World) -> None:
    counts = {m: 0 for m in RED_MATERIALS}
    for obj in world.objects:
        for mat, _ in obj.parts:
            if mat in counts:
                counts[mat] += 1
    present = {m for m, n in counts.items() if n > 0}
    assert sum(counts.values()) >= 10 and len(present) >= 2
    textures = {m.name: m.texture for m in world.materials}
    for mat in present:
        rgb = make_texture(textures[mat], world.spec.seed, 64).reshape(-1, 3).mean(0)
        assert rgb[0] > 1.5 * rgb[1] and rgb[0] > 1.5 * rgb[2], (mat, rgb)
