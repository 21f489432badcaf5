"""Fixtures of the sim tests: a small hand-made world (ground + a few trunks) compiled with the drone."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

import causalnav  # noqa: F401  (selects the headless GL backend before mujoco loads)
from causalnav.sim.drone import DroneConfig
from causalnav.sim.markers import MarkerConfig
from causalnav.sim.scene import Scene, compile_scene

#: (x, y, radius, half height) of the trunks of the small world, m.
TRUNKS = ((6.0, 0.0, 0.3, 4.0), (0.0, 7.0, 0.4, 5.0), (-5.0, -5.0, 0.5, 3.0), (12.0, 3.0, 0.6, 6.0))


@dataclass
class SmallWorld:
    """Ground plane (group 0) and trunks: a visual cylinder (group 1) and a hidden one (group 3) each."""

    trunks: tuple[tuple[float, float, float, float], ...] = TRUNKS

    def add_to(self, mjspec: mujoco.MjSpec, merged: bool = True) -> None:
        mjspec.worldbody.add_light(type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, 50], dir=[0.3, 0.2, -1.0])
        mjspec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[60, 60, 0.1], rgba=[0.3, 0.5, 0.2, 1],
                                  group=0)
        mjspec.stat.extent = 30.0
        mjspec.stat.center = [0.0, 0.0, 0.0]
        mjspec.visual.map.znear = 0.05 / 30.0
        mjspec.visual.map.zfar = 200.0 / 30.0
        for x, y, r, hh in self.trunks:
            mjspec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, hh, 0], pos=[x, y, hh],
                                      rgba=[0.45, 0.28, 0.12, 1], group=1, contype=0, conaffinity=0)
            mjspec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, hh, 0], pos=[x, y, hh], group=3,
                                      contype=1, conaffinity=1)


@pytest.fixture(scope="module")
def small_scene() -> Scene:
    return compile_scene(SmallWorld(), DroneConfig(), MarkerConfig(n_blazes=2), 64)


def place_drone(scene: Scene, data: mujoco.MjData, pos: tuple[float, float, float], yaw: float = 0.0) -> None:
    """Put the drone at rest at `pos` (m) with heading `yaw` (rad) and recompute kinematics."""
    h = scene.drone
    mujoco.mj_resetData(scene.model, data)
    data.qpos[h.qpos_adr:h.qpos_adr + 3] = pos
    data.qpos[h.qpos_adr + 3:h.qpos_adr + 7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
    mujoco.mj_forward(scene.model, data)


@pytest.fixture
def place() -> object:
    """The `place_drone` helper, as a fixture (test modules cannot import conftest)."""
    return place_drone
