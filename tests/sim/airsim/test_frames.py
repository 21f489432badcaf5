"""The NED <-> z-up conversion (the one place it happens), on hand-worked values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.geometry import quaternion_to_matrix, quaternion_yaw, yaw_quaternion
from causalnav.sim.airsim.frames import (
    FLIP,
    NedFrame,
    camera_mount,
    matrix_to_quaternion,
    ned_euler_quaternion,
    perspective_to_planar,
    planar_to_perspective,
    ray_lengths,
    sensor_points_to_vehicle,
)

RNG = np.random.default_rng(0)


def random_quaternions(n: int) -> np.ndarray:
    q = RNG.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_positions_north_east_down_become_x_forward_y_left_z_up() -> None:
    f = NedFrame(ground_ned_z=5.0, vehicle_origin=(10.0, 20.0, -1.0))
    # 1 m north, 2 m east, 3 m down of the spawn, ground 5 m below it: x=1, y=-2 (east is -y), 2 m up
    np.testing.assert_array_equal(f.to_world([1.0, 2.0, 3.0]), [1.0, -2.0, 2.0])
    np.testing.assert_array_equal(f.to_ned([1.0, -2.0, 2.0]), [1.0, 2.0, 3.0])
    # scene objects live in the global frame: the spawn is at (10, 20, -1) there
    np.testing.assert_array_equal(f.to_global_ned([0.0, 0.0, 5.0]), [10.0, 20.0, -1.0])
    p = RNG.normal(size=(50, 3)) * 30
    np.testing.assert_allclose(f.to_world(f.to_ned(p)), p, atol=1e-12)
    np.testing.assert_array_equal(NedFrame().to_world(NedFrame().to_ned(p)), p)  # ground 0: exact
    np.testing.assert_allclose(f.from_global_ned(f.to_global_ned(p)), p, atol=1e-12)


def test_velocities_rotations_and_yaw() -> None:
    f = NedFrame()
    np.testing.assert_array_equal(f.vector_to_world([1.0, 1.0, -1.0]), [1.0, -1.0, 1.0])  # north-east, climbing
    # heading east in NED (yaw +90 deg) is heading -y (yaw -90 deg) in the world
    q_east = ned_euler_quaternion(0.0, 0.0, 90.0)
    np.testing.assert_allclose(q_east, [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)], atol=1e-15)
    assert quaternion_yaw(f.quaternion_to_world(q_east)) == pytest.approx(-math.pi / 2)
    assert f.yaw_to_ned_deg(-math.pi / 2) == pytest.approx(90.0)
    assert f.yaw_from_ned_deg(90.0) == pytest.approx(-math.pi / 2)
    for yaw in np.linspace(-3.1, 3.1, 13):
        assert f.yaw_from_ned_deg(f.yaw_to_ned_deg(yaw)) == pytest.approx(yaw, abs=1e-12)
        np.testing.assert_allclose(f.quaternion_to_ned(yaw_quaternion(yaw)),
                                   ned_euler_quaternion(0.0, 0.0, f.yaw_to_ned_deg(yaw)), atol=1e-12)
    # any attitude: R_world = C R_ned C, and body axes map the same way as vectors
    for q in random_quaternions(20):
        r_world = quaternion_to_matrix(f.quaternion_to_world(q))
        np.testing.assert_allclose(r_world, FLIP @ quaternion_to_matrix(q) @ FLIP, atol=1e-12)
        body = RNG.normal(size=3)
        np.testing.assert_allclose(r_world @ f.vector_to_world(body), f.vector_to_world(quaternion_to_matrix(q) @ body),
                                   atol=1e-12)
        np.testing.assert_allclose(np.abs(matrix_to_quaternion(quaternion_to_matrix(q))), np.abs(q), atol=1e-12)
    # pitching the nose up (NED pitch +) raises the body x axis in the world
    nose = quaternion_to_matrix(f.quaternion_to_world(ned_euler_quaternion(0.0, 20.0, 0.0)))[:, 0]
    assert nose[2] == pytest.approx(math.sin(math.radians(20.0)))


def test_camera_mount_matches_the_mujoco_drone_camera() -> None:
    from causalnav.sim.drone import CAMERA_QUAT

    pos, q = camera_mount((0.17, 0.0, 0.0), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(pos, [0.17, 0.0, 0.0])
    np.testing.assert_allclose(quaternion_to_matrix(q), quaternion_to_matrix(CAMERA_QUAT), atol=1e-12)
    # a camera tilted 30 degrees up looks up: its -z axis (viewing direction) climbs
    _, q_up = camera_mount((0.0, 0.0, 0.0), (0.0, 30.0, 0.0))
    view = -quaternion_to_matrix(q_up)[:, 2]
    np.testing.assert_allclose(view, [math.cos(math.radians(30)), 0.0, math.sin(math.radians(30))], atol=1e-12)


def test_lidar_points_go_from_the_sensor_frame_to_the_vehicle_frame() -> None:
    # a drone 10 m north facing east (NED yaw 90), lidar 0.1 m above the centre: a point 5 m ahead
    # of the sensor lies 5 m east of the drone
    out = sensor_points_to_vehicle([[5.0, 0.0, 0.0]], (0.0, 0.0, -0.1), (1.0, 0.0, 0.0, 0.0),
                                   (10.0, 0.0, -2.0), ned_euler_quaternion(0.0, 0.0, 90.0))
    np.testing.assert_allclose(out, [[10.0, 5.0, -2.1]], atol=1e-12)


def test_perspective_depth_becomes_depth_along_the_axis() -> None:
    # a 90 degree camera: the corner pixel centre of a 2x2 image lies at (0.5, 0.5) on the z=1 plane
    np.testing.assert_allclose(ray_lengths(2, 90.0), np.full((2, 2), math.sqrt(1.5)))
    planar = (RNG.uniform(0.5, 80.0, size=(32, 32))).astype(np.float32)
    np.testing.assert_array_equal(perspective_to_planar(planar_to_perspective(planar, 90.0), 90.0), planar)
    assert float(ray_lengths(32, 90.0)[16, 16]) == pytest.approx(1.0, abs=2e-3)  # the axis


def test_bad_frames_raise_clear_errors() -> None:
    with pytest.raises(ConfigError, match="vehicle_origin"):
        NedFrame(vehicle_origin=(0.0, float("nan"), 0.0))
    with pytest.raises(ConfigError, match="ground_ned_z"):
        NedFrame(ground_ned_z=float("inf"))
