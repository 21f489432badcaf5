"""Quadrotor dynamics and the velocity controller, on the real MuJoCo model."""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.geometry import quaternion_yaw, wrap_angle
from causalnav.sim.controller import VelocityController
from causalnav.sim.drone import DroneConfig
from causalnav.sim.scene import Scene

Place = Callable[..., None]


def fly(scene: Scene, data: mujoco.MjData, command: tuple[float, float, float, float], seconds: float,
        config: DroneConfig | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Hold `command` for `seconds`; return per-control-step velocities (T,3), tilts (T,), yaws (T,), collided."""
    cfg = config or DroneConfig()
    ctl = VelocityController(cfg, scene.drone)
    h = scene.drone
    ctl.reset(quaternion_yaw(data.qpos[h.qpos_adr + 3:h.qpos_adr + 7]))
    vel, tilt, yaw, hit = [], [], [], False
    for _ in range(round(seconds * cfg.control_rate_hz)):
        ctl.set_command(np.array(command[:3]), command[3], quaternion_yaw(data.qpos[h.qpos_adr + 3:h.qpos_adr + 7]))
        for _ in range(cfg.substeps):
            ctl.apply(scene.model, data)
            mujoco.mj_step(scene.model, data)
            hit |= bool(data.ncon and (data.contact.geom[:data.ncon] == h.collision_geom_id).any())
        vel.append(data.qvel[h.qvel_adr:h.qvel_adr + 3].copy())
        tilt.append(math.degrees(math.acos(min(1.0, data.xmat[h.body_id][8]))))
        yaw.append(quaternion_yaw(data.qpos[h.qpos_adr + 3:h.qpos_adr + 7]))
    return np.array(vel), np.array(tilt), np.array(yaw), hit


@pytest.mark.parametrize("command", [(1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.7071, 0.7071, 0.0), (0.0, 0.0, 1.0)])
def test_commanded_1mps_is_tracked_within_10_percent_after_1s(small_scene: Scene, place: Place, command: tuple[float, ...]) -> None:
    data = mujoco.MjData(small_scene.model)
    place(small_scene, data, (-20.0, -20.0, 3.0), yaw=0.3)
    vel, _, _, hit = fly(small_scene, data, (*command, 0.3), 3.0)
    target = np.array(command)
    err = np.linalg.norm(vel[20:] - target, axis=1)  # from t = 1 s on
    assert not hit
    assert err.max() < 0.1, f"velocity error after 1 s up to {err.max():.3f} m/s"
    assert np.linalg.norm(vel[2] - target) > 0.1  # it does take time to get there


def test_hover_holds_position_and_yaw_target_is_reached(small_scene: Scene, place: Place) -> None:
    data = mujoco.MjData(small_scene.model)
    place(small_scene, data, (-20.0, 20.0, 2.0), yaw=0.0)
    _, _, yaw, _ = fly(small_scene, data, (0.0, 0.0, 0.0, 2.0), 3.0)
    assert abs(wrap_angle(yaw[-1] - 2.0)) < 0.03
    # the yaw-rate limit (2.5 rad/s) means 2 rad take at least 0.8 s
    assert abs(wrap_angle(yaw[10] - 2.0)) > 0.5
    h = small_scene.drone
    assert np.allclose(data.qpos[h.qpos_adr:h.qpos_adr + 3], (-20.0, 20.0, 2.0), atol=0.05)


def test_speed_and_tilt_limits_hold_for_an_extreme_command(small_scene: Scene, place: Place) -> None:
    cfg = DroneConfig(max_speed=3.0, max_tilt_deg=20.0)
    data = mujoco.MjData(small_scene.model)
    place(small_scene, data, (-25.0, -25.0, 5.0))
    vel, tilt, _, _ = fly(small_scene, data, (50.0, 50.0, 0.0, 0.0), 4.0, cfg)
    assert np.linalg.norm(vel[-1, :2]) == pytest.approx(3.0, abs=0.1)
    assert np.linalg.norm(vel[:, :2], axis=1).max() < 3.0 * 1.05
    assert tilt.max() < 20.0 + 3.0
    assert tilt.max() > 15.0  # it used the tilt it was allowed


def test_flying_into_a_trunk_is_a_collision(small_scene: Scene, place: Place) -> None:
    data = mujoco.MjData(small_scene.model)
    place(small_scene, data, (0.0, 0.0, 2.0))  # trunk of radius 0.3 m at (6, 0)
    _, _, _, hit = fly(small_scene, data, (2.0, 0.0, 0.0, 0.0), 5.0)
    assert hit
    data2 = mujoco.MjData(small_scene.model)
    place(small_scene, data2, (0.0, 0.0, 2.0))
    _, _, _, hit_side = fly(small_scene, data2, (0.0, -2.0, 0.0, 0.0), 3.0)  # nothing that way
    assert not hit_side


def test_landing_on_the_ground_is_a_collision(small_scene: Scene, place: Place) -> None:
    data = mujoco.MjData(small_scene.model)
    place(small_scene, data, (-20.0, 0.0, 1.0))
    _, _, _, hit = fly(small_scene, data, (0.0, 0.0, -2.0, 0.0), 2.0)
    assert hit


@pytest.mark.parametrize(("field", "value"), [("mass", 0.0), ("max_speed", -1.0), ("max_tilt_deg", 85.0),
                                              ("physics_rate_hz", 333), ("max_thrust_to_weight", 1.0),
                                              ("camera_fovy_deg", 200.0), ("inertia", (1.0, 1.0))])
def test_bad_drone_config_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        DroneConfig(**{field: value})  # type: ignore[arg-type]


def test_substeps_follow_the_physics_rate() -> None:
    assert DroneConfig(physics_rate_hz=500).substeps == 25
    assert DroneConfig(physics_rate_hz=200).substeps == 10
