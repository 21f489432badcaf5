"""Frames and the camera model shared by every stage (numpy only; no stage imports needed).

Conventions: the world frame is z up (MuJoCo's); quaternions are ``(w, x, y, z)`` and rotate body
into world; yaw is the heading of the body x axis about world z, in rad. The *heading frame* of a
yaw is the world frame turned by that yaw about z: x forward, y left, z up (roll and pitch
ignored); the training labels and every policy output live in it.

The camera follows MuJoCo: it looks along its local -z axis, +x is image right and +y image up;
pixels are ``(u, v)`` = (column, row) with the principal point at the image centre and square
pixels.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_angle(angle: Any) -> Any:
    """``angle`` (rad, float or array) wrapped to ``[-pi, pi)``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def quaternion_yaw(quaternion: ArrayLike) -> Any:
    """Yaw (rad, ``(-pi, pi]``) of body->world quaternions ``(..., 4)`` (w x y z): a float for
    one quaternion ``(4,)``, an array ``(...)`` otherwise."""
    q = np.asarray(quaternion, dtype=np.float64)
    if q.ndim == 1:  # scalar math: the controller calls this 200 times a second
        w, x, y, z = (float(v) for v in q)
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quaternion(yaw: float) -> NDArray[np.float64]:
    """Quaternion ``(4,)`` (w, x, y, z) of a rotation by ``yaw`` rad about the world z axis."""
    return np.array([math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)])


def quaternion_to_matrix(quaternion: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (w x y z)."""
    w, x, y, z = np.moveaxis(np.asarray(quaternion, dtype=np.float64), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def world_to_heading(vectors: ArrayLike, yaw: ArrayLike) -> NDArray[np.float64]:
    """World-frame ``vectors (..., 3)`` in the heading frames of ``yaw`` (rad, broadcast to ``(...)``)."""
    v = np.asarray(vectors, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([c * x + s * y, -s * x + c * y, z], axis=-1)


def heading_to_world(vectors: ArrayLike, yaw: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`world_to_heading`: heading-frame ``(..., 3)`` -> world frame."""
    v = np.asarray(vectors, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([c * x - s * y, s * x + c * y, z], axis=-1)


def bearing(origin: ArrayLike, point: ArrayLike) -> float | None:
    """Yaw (rad) that faces ``point (3,)`` from ``origin (3,)`` horizontally; None closer than 0.3 m."""
    d = np.asarray(point, dtype=np.float64)[:2] - np.asarray(origin, dtype=np.float64)[:2]
    if float(np.hypot(*d)) < 0.3:
        return None
    return math.atan2(float(d[1]), float(d[0]))


# ---------------------------------------------------------------------------------- camera
def camera_intrinsics(size: int, fovy_deg: float) -> NDArray[np.float64]:
    """Pinhole matrix K ``(3, 3)`` in px of a square ``size`` px image with vertical field of view
    ``fovy_deg`` degrees (square pixels, principal point at the centre)."""
    f = 0.5 * size / math.tan(0.5 * math.radians(float(fovy_deg)))
    c = 0.5 * size
    return np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])


def half_fov(size: int, intrinsics: NDArray[np.float64]) -> float:
    """Half the field of view (rad) of a square image of ``size`` px with matrix ``intrinsics``."""
    return math.atan(0.5 * size / float(intrinsics[0, 0]))


def project(points: ArrayLike, cam_pos: ArrayLike, cam_rot: ArrayLike,
            intrinsics: NDArray[np.float64], min_depth: float = 0.0) -> NDArray[np.float64]:
    """Pixel coordinates ``(N, 2)`` (column u, row v) of world ``points (N, 3)`` seen by a camera
    at ``cam_pos (3,)`` with orientation ``cam_rot (3, 3)`` (columns: camera x right, y up,
    z backward, in the world frame); NaN for points not more than ``min_depth`` m in front."""
    local = (np.asarray(points, np.float64).reshape(-1, 3) - np.asarray(cam_pos, np.float64)) @ np.asarray(cam_rot)
    forward = -local[:, 2]
    k = intrinsics
    with np.errstate(divide="ignore", invalid="ignore"):
        u = k[0, 2] + k[0, 0] * local[:, 0] / forward
        v = k[1, 2] - k[1, 1] * local[:, 1] / forward
    uv = np.stack([u, v], axis=1)
    uv[~(forward > min_depth)] = np.nan
    return uv


def camera_pose(position: ArrayLike, quaternion: ArrayLike, offset: ArrayLike,
                camera_quat: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World pose ``(cam_pos (3,), cam_rot (3, 3))`` of a camera mounted at ``offset (3,)`` m with
    orientation ``camera_quat (4,)`` in the body frame of a drone at ``position`` / ``quaternion``."""
    body = quaternion_to_matrix(quaternion)
    return (np.asarray(position, np.float64) + body @ np.asarray(offset, np.float64),
            body @ quaternion_to_matrix(camera_quat))
