"""What the camera sees: a rich, non-uniform image, no hidden primitives, merged == unmerged."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from causalnav.worlds import HIDDEN_GROUP, World

SIZE = 64


def _render(model: mujoco.MjModel, world: World, seed: int, *, segmentation: bool = False,
            show_hidden: bool = False) -> np.ndarray:
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    data.mocap_pos[0] = world.sample_free_position(rng, (1.5, 3.0), 1.5)
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.array([0.0, 0.0, rng.uniform(0, 2 * np.pi)]), "xyz")
    data.mocap_quat[0] = quat
    mujoco.mj_forward(model, data)
    opt = mujoco.MjvOption()
    opt.geomgroup[HIDDEN_GROUP] = int(show_hidden)
    with mujoco.Renderer(model, SIZE, SIZE) as renderer:
        if segmentation:
            renderer.enable_segmentation_rendering()
        renderer.update_scene(data, "fpv", opt)
        return renderer.render().copy()


def test_render_is_rich_not_blank(world: World, model: mujoco.MjModel) -> None:
    for seed in range(3):
        img = _render(model, world, seed)
        assert img.shape == (SIZE, SIZE, 3)
        assert img.std() > 20.0
        colours = np.unique((img // 32).reshape(-1, 3), axis=0)
        assert len(colours) >= 12
        sky, ground = img[: SIZE // 8].mean(), img[-SIZE // 8 :].mean()
        assert abs(sky - ground) > 5.0 or img[: SIZE // 2].std() > 20.0


def test_hidden_primitives_are_not_drawn(world: World, model: mujoco.MjModel) -> None:
    seg = _render(model, world, 0, segmentation=True)
    ids = np.unique(seg[..., 0])
    ids = ids[ids >= 0]
    groups = set(model.geom_group[ids].tolist())
    assert HIDDEN_GROUP not in groups
    assert {0, 1} <= groups  # ground and visual meshes are what the camera sees
    seg_hidden = _render(model, world, 0, segmentation=True, show_hidden=True)
    ids_h = seg_hidden[..., 0][seg_hidden[..., 0] >= 0]
    assert HIDDEN_GROUP in set(model.geom_group[ids_h].tolist())  # the switch is what hides them


def test_merged_and_per_object_worlds_look_the_same(
    world: World, model: mujoco.MjModel, compile_world: Callable[..., mujoco.MjModel]
) -> None:
    unmerged = compile_world(world, merged=False)
    a = _render(model, world, 1).astype(float)
    b = _render(unmerged, world, 1).astype(float)
    assert np.mean(np.abs(a - b)) < 2.0
