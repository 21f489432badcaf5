"""The avoid label on hand-built scenes rendered by MuJoCo: a free corridor gives the target's
direction, a tree on the line a direction that clears it, a wall everywhere a turn to the open
side; the target out of view and no target are said so."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pytest

import causalnav  # noqa: F401  (selects the headless GL backend before mujoco loads)
from causalnav.errors import ConfigError
from causalnav.expert.avoid import (
    CLEAR,
    DETOUR,
    NONE,
    TURN,
    UNSEEN,
    AvoidConfig,
    avoid_label,
    corridor_free,
    depth_points,
)
from causalnav.sim.camera import CameraRenderer
from causalnav.sim.drone import DroneConfig
from causalnav.sim.markers import MarkerConfig
from causalnav.sim.scene import compile_scene

DRONE = np.array([0.0, 0.0, 2.0])
TARGET = np.array([10.0, 0.0, 2.0])


@dataclass
class Scene:
    """Ground, light and visual obstacles: trunks ``(x, y, radius)`` (8 m tall) and boxes
    ``(x, y, half x, half y)`` (4 m tall)."""

    trunks: tuple[tuple[float, float, float], ...] = ()
    boxes: tuple[tuple[float, float, float, float], ...] = field(default=())

    def add_to(self, mjspec: mujoco.MjSpec, merged: bool = True) -> None:
        world = mjspec.worldbody
        world.add_light(type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, 50], dir=[0.3, 0.2, -1.0])
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[60, 60, 0.1], rgba=[0.3, 0.5, 0.2, 1], group=0)
        mjspec.stat.extent = 30.0
        mjspec.stat.center = [0.0, 0.0, 0.0]
        mjspec.visual.map.znear = 0.05 / 30.0
        mjspec.visual.map.zfar = 200.0 / 30.0
        for x, y, r in self.trunks:
            world.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, 4.0, 0], pos=[x, y, 4.0],
                           rgba=[0.45, 0.28, 0.12, 1], group=1, contype=0, conaffinity=0)
        for x, y, hx, hy in self.boxes:
            world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, 2.0], pos=[x, y, 2.0],
                           rgba=[0.6, 0.6, 0.6, 1], group=1, contype=0, conaffinity=0)


def view(scene: Scene, yaw: float = 0.0, size: int = 64) -> dict[str, object]:
    """The drone at :data:`DRONE` facing ``yaw``: its camera's depth, intrinsics and pose."""
    compiled = compile_scene(scene, DroneConfig(), MarkerConfig(n_blazes=0), size)
    data = mujoco.MjData(compiled.model)
    h = compiled.drone
    data.qpos[h.qpos_adr:h.qpos_adr + 3] = DRONE
    data.qpos[h.qpos_adr + 3:h.qpos_adr + 7] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    mujoco.mj_forward(compiled.model, data)
    cam = CameraRenderer(compiled.model, size, h.camera_id)
    try:
        depth = cam.render(data).depth
        pos, rot = cam.pose(data)
        return {"depth": depth, "intrinsics": cam.intrinsics(), "cam_pos": pos, "cam_rot": rot}
    finally:
        cam.close()


def label(frame: dict[str, object], target: np.ndarray = TARGET, yaw: float = 0.0,
          config: AvoidConfig | None = None):
    return avoid_label(frame["depth"], frame["intrinsics"], frame["cam_pos"], frame["cam_rot"],  # type: ignore[arg-type]
                       DRONE, yaw, target, config)


def segment_clearance(direction: np.ndarray, length: float, x: float, y: float, r: float) -> float:
    """Least horizontal distance (m) between the segment from the drone along a heading-frame
    ``direction`` (yaw 0) and the surface of a vertical trunk at (x, y) of radius r."""
    s = np.linspace(0.0, length, 2001)
    pts = DRONE[:2] + np.outer(s, direction[:2])
    return float(np.hypot(pts[:, 0] - x, pts[:, 1] - y).min() - r)


def test_a_free_corridor_gives_the_target_direction() -> None:
    out = label(view(Scene(trunks=((4.0, 3.0, 0.3),))))  # a tree in view, off the line
    assert out.kind == CLEAR
    np.testing.assert_allclose(out.label, [1.0, 0.0, 0.0], atol=1e-6)
    # the same with the target off the camera's axis (12 degrees left and a little up)
    target = DRONE + 8.0 * np.array([math.cos(math.radians(12)), math.sin(math.radians(12)), 0.1])
    off = label(view(Scene()), target=target)
    assert off.kind == CLEAR
    np.testing.assert_allclose(off.label, (target - DRONE) / np.linalg.norm(target - DRONE), atol=1e-6)


@pytest.mark.parametrize("offset", [0.0, 0.3, -0.3])
def test_a_tree_on_the_line_gives_a_direction_that_clears_it(offset: float) -> None:
    cfg = AvoidConfig()
    tree = (4.0, offset, 0.3)
    out = label(view(Scene(trunks=(tree,))), config=cfg)
    assert out.kind == DETOUR
    assert np.linalg.norm(out.label) == pytest.approx(1.0, abs=1e-6)
    # ground truth: the straight line would hit the trunk, the label's corridor clears it by the
    # drone's half span (a pixel's width of slack: 64 px over 90 degrees at 4 m is 0.1 m)
    assert segment_clearance(np.array([1.0, 0.0, 0.0]), 6.0, *tree) < 0.15  # the drone would hit it
    assert segment_clearance(out.label, cfg.lookahead_m, *tree) > 0.15
    # and it is the free direction closest to the target's: a few degrees past the trunk's edge
    bearing = math.degrees(math.atan2(out.label[1], out.label[0]))
    assert 3.0 < abs(bearing) < 20.0
    if offset:  # the trunk sits on one side of the line: go round the other side
        assert np.sign(bearing) == -np.sign(offset)


def test_a_tree_beyond_the_lookahead_or_behind_the_target_does_not_count() -> None:
    far = label(view(Scene(trunks=((8.0, 0.0, 0.3),))))
    assert far.kind == CLEAR  # 8 m away: beyond D = 6 m
    near_target = label(view(Scene(trunks=((4.0, 0.0, 0.3),))), target=np.array([3.0, 0.0, 2.0]))
    assert near_target.kind == CLEAR  # the corridor ends at the target, 3 m away


def test_a_wall_across_the_view_turns_toward_the_side_with_more_free_depth() -> None:
    # a wall 2 m ahead on the right half, 3.5 m ahead on the left: nothing in view is free
    walls = Scene(boxes=((2.0, -10.0, 0.1, 10.0), (3.5, 10.0, 0.1, 10.0)))
    out = label(view(walls))
    assert out.kind == TURN
    np.testing.assert_array_equal(out.label, [0.0, 1.0, 0.0])  # sideways to the left (+y)
    mirrored = label(view(Scene(boxes=((3.5, -10.0, 0.1, 10.0), (2.0, 10.0, 0.1, 10.0)))))
    assert mirrored.kind == TURN
    np.testing.assert_array_equal(mirrored.label, [0.0, -1.0, 0.0])


def test_a_target_out_of_view_keeps_its_direction_and_no_target_is_nan() -> None:
    frame = view(Scene(trunks=((4.0, 0.0, 0.3),)))
    behind = label(frame, target=np.array([-5.0, 1.0, 2.0]))
    assert behind.kind == UNSEEN
    np.testing.assert_allclose(behind.label, np.array([-5.0, 1.0, 0.0]) / math.hypot(5.0, 1.0), atol=1e-6)
    calls = []
    lazy = avoid_label(lambda: calls.append(1) or frame["depth"], frame["intrinsics"],  # type: ignore[arg-type]
                       frame["cam_pos"], frame["cam_rot"], DRONE, 0.0, np.array([-5.0, 1.0, 2.0]))  # type: ignore[arg-type]
    assert lazy.kind == UNSEEN and not calls  # no depth is rendered for it
    none = label(frame, target=np.full(3, np.nan))
    assert none.kind == NONE and np.isnan(none.label).all()


def test_the_target_cube_itself_is_no_obstacle() -> None:
    # a box the size of the target cube at the target: the corridor up to it stays free
    out = label(view(Scene(boxes=((5.0, 0.0, 0.5, 0.5),))), target=np.array([5.0, 0.0, 2.0]),
                config=AvoidConfig(target_radius_m=1.2))
    assert out.kind == CLEAR


def test_depth_points_lie_on_the_rendered_surfaces() -> None:
    frame = view(Scene(boxes=((3.0, 0.0, 0.05, 10.0),)))  # a wall whose face is at x = 2.95
    pts = depth_points(frame["depth"], frame["intrinsics"], frame["cam_pos"], frame["cam_rot"])  # type: ignore[arg-type]
    wall = pts[(pts[:, 2] > 0.5) & (pts[:, 2] < 3.5)]
    assert len(wall) > 100
    np.testing.assert_allclose(wall[:, 0], 2.95, atol=0.02)
    # a corridor along the wall is free, one into it is not
    rel = pts - DRONE
    free = corridor_free(rel, np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), 2.5, 0.4, 0.2)
    assert free.tolist() == [True, True]
    assert not corridor_free(rel, np.array([[1.0, 0.0, 0.0]]), 4.0, 0.4, 0.2)[0]


def test_bad_settings_say_what_to_use() -> None:
    with pytest.raises(ConfigError, match=r"lookahead_m=0.*positive"):
        AvoidConfig(lookahead_m=0)
    with pytest.raises(ConfigError, match=r"margin_m=-0\.1.*>= 0"):
        AvoidConfig(margin_m=-0.1)
    with pytest.raises(ConfigError, match="elevations"):
        AvoidConfig(elevations_deg=())
    assert AvoidConfig.from_dict(AvoidConfig(margin_m=0.4).to_dict()) == AvoidConfig(margin_m=0.4)
    assert AvoidConfig(margin_m=0.4).half_width_m == pytest.approx(0.55)
