"""Geometric velocity controller for the quadrotor (Lee, Leok and McClamroch 2010, velocity form).

Runs at the physics rate. The outer loop turns the world-frame velocity error into a desired
acceleration (horizontal part limited by the tilt limit), the thrust is its projection on the body z
axis, and the inner loop drives the body toward the rotation that points z along that acceleration
with the body x axis toward the heading target. Written with Python floats: at 3-vectors this is
several times faster than numpy, and it runs 10-25 times per control step.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from causalnav.geometry import wrap_angle
from causalnav.sim.drone import GRAVITY, DroneConfig, DroneHandles


class VelocityController:
    """Maps a command (world velocity m/s, yaw rad) and the drone state to actuator controls.

    `apply(data)` writes `data.ctrl` for the drone's 4 actuators (thrust N, body torques N m).
    """

    def __init__(self, config: DroneConfig, handles: DroneHandles) -> None:
        self.config = config
        self.handles = handles
        self._ixx, self._iyy, self._izz = (float(v) for v in config.inertia)
        self._max_horizontal_acc = GRAVITY * math.tan(math.radians(config.max_tilt_deg))
        self._max_thrust = config.max_thrust_to_weight * config.mass * GRAVITY
        self._yaw_step = config.max_yaw_rate * config.control_dt
        self.command = (0.0, 0.0, 0.0)
        self.yaw_target = 0.0
        self._yaw_setpoint = 0.0

    def reset(self, yaw: float) -> None:
        """Hover at heading `yaw` (rad)."""
        self.command = (0.0, 0.0, 0.0)
        self.yaw_target = yaw
        self._yaw_setpoint = yaw

    def set_command(self, velocity: np.ndarray, yaw: float, current_yaw: float) -> None:
        """Set the world-frame velocity (3,) in m/s (clipped to the limits) and the heading target (rad).

        The heading set point moves toward the target by at most `max_yaw_rate * control_dt`.
        """
        cfg = self.config
        vx, vy, vz = (float(v) for v in velocity)
        speed = math.hypot(vx, vy)
        if speed > cfg.max_speed:
            vx, vy = vx * cfg.max_speed / speed, vy * cfg.max_speed / speed
        vz = min(max(vz, -cfg.max_vertical_speed), cfg.max_vertical_speed)
        self.command = (vx, vy, vz)
        self.yaw_target = float(yaw)
        err = wrap_angle(self.yaw_target - current_yaw)
        self._yaw_setpoint = current_yaw + min(max(err, -self._yaw_step), self._yaw_step)

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Compute and write the controls for the current state of `data` (one physics step)."""
        h = self.handles
        cfg = self.config
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = data.xmat[h.body_id].tolist()
        qv = data.qvel[h.qvel_adr:h.qvel_adr + 6].tolist()
        vx, vy, vz, wx, wy, wz = qv  # world linear velocity, body angular velocity
        cvx, cvy, cvz = self.command
        k = cfg.velocity_gain
        ax, ay = k * (cvx - vx), k * (cvy - vy)
        az = k * (cvz - vz) + GRAVITY
        horiz = math.hypot(ax, ay)
        if horiz > self._max_horizontal_acc:
            ax, ay = ax * self._max_horizontal_acc / horiz, ay * self._max_horizontal_acc / horiz
        az = max(az, 0.2 * GRAVITY)
        thrust = cfg.mass * (ax * r02 + ay * r12 + az * r22)
        # desired rotation: z along the acceleration, x toward the heading set point
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        zx, zy, zz = ax / norm, ay / norm, az / norm
        cx, cy = math.cos(self._yaw_setpoint), math.sin(self._yaw_setpoint)
        # y_d = z_d x x_c with x_c = (cx, cy, 0)
        yx, yy, yz = -zz * cy, zz * cx, zx * cy - zy * cx
        n = math.sqrt(yx * yx + yy * yy + yz * yz)
        yx, yy, yz = yx / n, yy / n, yz / n
        # x_d = y_d x z_d
        xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx
        # e_R = 0.5 vee(Rd^T R - R^T Rd); M = Rd^T R, columns of R are body axes in world
        m01 = xx * r01 + xy * r11 + xz * r21
        m02 = xx * r02 + xy * r12 + xz * r22
        m10 = yx * r00 + yy * r10 + yz * r20
        m12 = yx * r02 + yy * r12 + yz * r22
        m20 = zx * r00 + zy * r10 + zz * r20
        m21 = zx * r01 + zy * r11 + zz * r21
        ex, ey, ez = 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)
        ka, kr = cfg.attitude_gain, cfg.rate_gain
        # gyroscopic term w x I w keeps the rotation dynamics exact
        tx = self._ixx * (-ka * ex - kr * wx) + (self._izz - self._iyy) * wy * wz
        ty = self._iyy * (-ka * ey - kr * wy) + (self._ixx - self._izz) * wx * wz
        tz = self._izz * (-ka * ez - kr * wz) + (self._iyy - self._ixx) * wx * wy
        a0, a1, a2, a3 = h.actuator_ids
        ctrl = data.ctrl
        ctrl[a0] = min(max(thrust, 0.0), self._max_thrust)
        ctrl[a1] = tx
        ctrl[a2] = ty
        ctrl[a3] = tz
