"""Hidden primitives as MuJoCo compiles them, merged visuals, and the world's contents."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from causalnav.worlds import CATEGORIES, HIDDEN_GROUP, VISUAL_GROUP, World


def test_hidden_primitives_match_obstacle_arrays(world: World, model: mujoco.MjModel) -> None:
    hidden = np.nonzero(model.geom_group == HIDDEN_GROUP)[0]
    obs = world.obstacles
    assert len(hidden) == len(obs)
    ids = np.array([model.geom(f"world_obstacle_{i}").id for i in range(len(obs))])
    np.testing.assert_array_equal(model.geom_type[ids], obs.type)
    np.testing.assert_allclose(model.geom_pos[ids], obs.pos, atol=1e-9)
    sized = obs.size > 0
    np.testing.assert_allclose(model.geom_size[ids][sized], obs.size[sized], atol=1e-9)
    assert np.all(model.geom_contype[ids] == 1) and np.all(model.geom_conaffinity[ids] == 1)


def test_visuals_are_merged_into_one_noncolliding_mesh_per_material(
    world: World, model: mujoco.MjModel
) -> None:
    vis = np.nonzero(model.geom_group == VISUAL_GROUP)[0]
    assert 4 <= len(vis) <= 20  # a handful of draw calls
    assert np.all(model.geom_type[vis] == mujoco.mjtGeom.mjGEOM_MESH)
    assert np.all(model.geom_contype[vis] == 0) and np.all(model.geom_conaffinity[vis] == 0)
    assert len(set(model.geom_matid[vis].tolist())) == len(vis)
    assert model.nmeshface == world.n_triangles
    assert 5_000 < world.n_triangles < 150_000


def test_unmerged_world_has_one_geom_per_object_part(
    world: World, compile_world: Callable[..., mujoco.MjModel]
) -> None:
    model = compile_world(world, merged=False)
    vis = np.nonzero(model.geom_group == VISUAL_GROUP)[0]
    assert len(vis) == sum(len(o.parts) for o in world.objects)
    assert model.nmeshface == world.n_triangles
    assert np.sum(model.geom_group == HIDDEN_GROUP) == len(world.obstacles)


def test_world_is_varied(world: World) -> None:
    cats = {CATEGORIES[c] for c in world.obstacles.category}
    kinds = {o.kind for o in world.objects}
    if world.spec.kind == "forest":
        assert {"trunk", "crown", "bush", "fern", "rock", "log"} <= cats
        assert {"redwood", "fir", "broadleaf", "shrub"} <= kinds
        assert 25.0 <= world.max_obstacle_height <= 45.0  # tall redwoods for hiking markers
        trunks = world.obstacles.category == CATEGORIES.index("trunk")
        heights = 2 * world.obstacles.size[trunks, 1]
        assert heights.std() > 4.0 and np.ptp(world.obstacles.size[trunks, 0]) > 0.5
    else:
        assert {"house", "roof", "fence", "car", "pole", "mailbox", "trunk"} <= cats
    # red-ish distractors: a material whose texture is mostly red
    mats = {m for o in world.objects for m, _ in o.parts}
    assert mats & {"red_leaves", "red_rock", "red_paint", "red_roof"}
