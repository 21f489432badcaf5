"""The one place where AirSim's NED frames meet causalnav's z-up world (numpy only).

Cosys-AirSim speaks metres in north-east-down (NED) frames and front-right-down (FRD) bodies:

- *vehicle frame*: vehicle poses, kinematics and (through the vehicle pose) lidar points; its
  origin is the vehicle's spawn point, axes aligned with the simulator's global NED frame;
- *global frame*: scene objects (``simSpawnObject``, ``simSetObjectPose``); its origin is the
  PlayerStart, and the vehicle spawns at ``vehicle_origin`` in it (the vehicle's ``X, Y, Z`` in
  the settings file).

causalnav's world is x forward (north), y left (west), z up with z = 0 on the ground, bodies are
front-left-up (FLU), quaternions ``(w, x, y, z)`` rotate body into world. The conversion is the
rotation by pi about x, ``C = diag(1, -1, -1)``, plus the ground offset ``g`` (the NED z of the
ground below the vehicle's spawn, positive when the ground is below it)::

    world = C @ p_vehicle + (0, 0, g)        p_vehicle = C @ (world - (0, 0, g))
    p_global = p_vehicle + vehicle_origin
    v_world = C @ v_ned,  w_body_flu = C @ w_body_frd,  R_world = C @ R_ned @ C
    q_world = (w, x, -y, -z) of q_ned = (w, x, y, z),  yaw_world = -yaw_ned

Every map between the two (positions, vectors, rotations, yaw in degrees for ``YawMode``, depth
images) is here, so nothing else in the backend knows which way NED points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from causalnav.errors import ConfigError
from causalnav.geometry import quaternion_to_matrix, wrap_angle

#: The rotation between NED/FRD and causalnav's z-up/FLU axes (its own inverse).
FLIP = np.diag([1.0, -1.0, -1.0])
#: MuJoCo's camera axes (x right, y up, z backward) in the camera's FLU body axes.
MUJOCO_CAMERA_AXES = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _vec3(name: str, value: ArrayLike) -> NDArray[np.float64]:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"{name}={value!r} must be 3 finite numbers (m)")
    return v


@dataclass(frozen=True)
class NedFrame:
    """Converts between the simulator's NED frames and causalnav's world frame.

    Attributes:
        ground_ned_z: NED z (m, down positive) of the ground below the vehicle's spawn; world z = 0
            there.
        vehicle_origin: the vehicle's spawn point (3,) in the global NED frame, m.
    """

    ground_ned_z: float = 0.0
    vehicle_origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _origin: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not math.isfinite(float(self.ground_ned_z)):
            raise ConfigError(f"ground_ned_z={self.ground_ned_z!r} must be a finite NED z in m")
        object.__setattr__(self, "ground_ned_z", float(self.ground_ned_z))
        origin = _vec3("vehicle_origin", self.vehicle_origin)
        object.__setattr__(self, "vehicle_origin", tuple(float(v) for v in origin))
        object.__setattr__(self, "_origin", origin)

    # ----------------------------------------------------------------- positions
    def to_world(self, p_ned: ArrayLike) -> NDArray[np.float64]:
        """Vehicle-frame NED points ``(..., 3)`` m -> world points ``(..., 3)`` m."""
        p = np.asarray(p_ned, dtype=np.float64)
        return np.stack([p[..., 0], -p[..., 1], self.ground_ned_z - p[..., 2]], axis=-1)

    def to_ned(self, p_world: ArrayLike) -> NDArray[np.float64]:
        """World points ``(..., 3)`` m -> vehicle-frame NED points ``(..., 3)`` m (inverse of
        :meth:`to_world`)."""
        p = np.asarray(p_world, dtype=np.float64)
        return np.stack([p[..., 0], -p[..., 1], self.ground_ned_z - p[..., 2]], axis=-1)

    def to_global_ned(self, p_world: ArrayLike) -> NDArray[np.float64]:
        """World points ``(..., 3)`` m -> global NED points (scene objects) ``(..., 3)`` m."""
        return self.to_ned(p_world) + self._origin

    def from_global_ned(self, p_global: ArrayLike) -> NDArray[np.float64]:
        """Global NED points ``(..., 3)`` m -> world points ``(..., 3)`` m."""
        return self.to_world(np.asarray(p_global, dtype=np.float64) - self._origin)

    # ----------------------------------------------------------------- vectors and rotations
    @staticmethod
    def vector_to_world(v_ned: ArrayLike) -> NDArray[np.float64]:
        """Free vectors ``(..., 3)`` (velocities, m/s; FRD body rates, rad/s) -> world/FLU."""
        v = np.asarray(v_ned, dtype=np.float64)
        return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)

    vector_to_ned = vector_to_world  # C is its own inverse

    @staticmethod
    def quaternion_to_world(q_ned: ArrayLike) -> NDArray[np.float64]:
        """Body->NED quaternions ``(..., 4)`` (w x y z) -> body->world quaternions (w x y z)."""
        q = np.asarray(q_ned, dtype=np.float64)
        return np.stack([q[..., 0], q[..., 1], -q[..., 2], -q[..., 3]], axis=-1)

    quaternion_to_ned = quaternion_to_world  # conjugation by C is its own inverse

    @staticmethod
    def yaw_to_ned_deg(yaw: float) -> float:
        """World heading (rad) -> the NED yaw in degrees that ``YawMode(is_rate=False)`` takes."""
        return math.degrees(-float(wrap_angle(float(yaw))))

    @staticmethod
    def yaw_from_ned_deg(yaw_deg: float) -> float:
        """NED yaw in degrees -> world heading (rad, ``[-pi, pi)``)."""
        return float(wrap_angle(-math.radians(float(yaw_deg))))


def ned_euler_quaternion(roll_deg: float, pitch_deg: float, yaw_deg: float) -> NDArray[np.float64]:
    """Quaternion ``(4,)`` (w x y z, NED) of AirSim's roll/pitch/yaw in degrees (settings file
    convention: rotate by yaw about z, then pitch about y, then roll about x)."""
    r, p, y = (0.5 * math.radians(float(a)) for a in (roll_deg, pitch_deg, yaw_deg))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([cy * cr * cp + sy * sr * sp, cy * sr * cp - sy * cr * sp,
                     cy * cr * sp + sy * sr * cp, sy * cr * cp - cy * sr * sp])


def matrix_to_quaternion(rot: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion ``(4,)`` (w x y z, w >= 0) of a rotation matrix ``(3, 3)``."""
    m = np.asarray(rot, dtype=np.float64)
    trace = float(np.trace(m))
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-300))
        q = np.empty(4)
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def camera_mount(offset_ned: ArrayLike, rpy_deg: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A camera mounted at ``offset_ned`` (3,) m (FRD body) with settings angles ``rpy_deg``
    (roll, pitch, yaw in degrees) as causalnav stores it: ``(pos (3,) FLU body m, quat (4,) w x y
    z)`` of MuJoCo's camera axes (x right, y up, z backward) in the FLU body."""
    q_ned = ned_euler_quaternion(*np.asarray(rpy_deg, dtype=np.float64))
    rot_flu = FLIP @ quaternion_to_matrix(q_ned) @ FLIP
    return NedFrame.vector_to_world(offset_ned), matrix_to_quaternion(rot_flu @ MUJOCO_CAMERA_AXES)


def sensor_points_to_vehicle(points: ArrayLike, sensor_pos: ArrayLike, sensor_quat: ArrayLike,
                             vehicle_pos: ArrayLike, vehicle_quat: ArrayLike) -> NDArray[np.float64]:
    """Lidar points ``(N, 3)`` in the sensor's FRD frame -> vehicle-frame NED points ``(N, 3)``.

    ``sensor_pos``/``sensor_quat``: the lidar's pose in the FRD body (``LidarData.pose``);
    ``vehicle_pos``/``vehicle_quat``: the vehicle's NED pose when the sweep was read.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    body = p @ quaternion_to_matrix(sensor_quat).T + np.asarray(sensor_pos, dtype=np.float64)
    return body @ quaternion_to_matrix(vehicle_quat).T + np.asarray(vehicle_pos, dtype=np.float64)


def ray_lengths(size: int, fov_deg: float) -> NDArray[np.float64]:
    """Per-pixel ``(size, size)`` ratio of the distance along a pixel's ray to the distance along
    the optical axis, for a square pinhole camera with field of view ``fov_deg`` (pixel centres)."""
    f = 0.5 * size / math.tan(0.5 * math.radians(float(fov_deg)))
    c = (np.arange(size, dtype=np.float64) + 0.5 - 0.5 * size) / f
    return np.sqrt(1.0 + c[None, :] ** 2 + c[:, None] ** 2)


def perspective_to_planar(depth: ArrayLike, fov_deg: float) -> NDArray[np.float32]:
    """AirSim's ``DepthPerspective`` (distance along each pixel's ray, m) -> causalnav's depth
    (distance along the optical axis, m), float32 ``(H, W)`` for a square image."""
    d = np.asarray(depth, dtype=np.float64)
    return (d / ray_lengths(d.shape[0], fov_deg)).astype(np.float32)


def planar_to_perspective(depth: ArrayLike, fov_deg: float) -> NDArray[np.float64]:
    """Inverse of :func:`perspective_to_planar`, float64 ``(H, W)`` (kept in float64, a float32
    depth survives the round trip bit for bit)."""
    d = np.asarray(depth, dtype=np.float64)
    return d * ray_lengths(d.shape[0], fov_deg)
