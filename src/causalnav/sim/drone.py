"""The quadrotor: a MuJoCo free body with one thrust and three body-torque actuators on a site.

`DroneConfig` holds the airframe, the limits and the controller gains; `add_drone` adds the drone to
an `mujoco.MjSpec`; `DroneHandles` finds its ids in the compiled model.

Geom groups (docs/architecture.md): the visual parts are group 2 (`contype=0 conaffinity=0`), the
collision box is group 4 and collides with the ground (group 0) and the hidden primitives (group 3).
The forward camera ``fpv`` looks along the body x axis (image up = body z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from causalnav.errors import ConfigError
from causalnav.sim.contract import CONTROL_RATE_HZ

#: Names of the drone's elements in the compiled model.
DRONE_BODY = "drone"
DRONE_COLLISION_GEOM = "drone_collision"
DRONE_SITE = "drone_thrust"
DRONE_CAMERA = "fpv"
GRAVITY = 9.81
#: Physics rates that divide the 50 ms control step into a whole number of steps.
ALLOWED_PHYSICS_RATES = (100, 200, 250, 400, 500, 1000)


def _camera_quat() -> np.ndarray:
    # MuJoCo cameras look along their -z axis with +y up: x_cam = -y_body, y_cam = +z_body.
    rot = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.ravel())
    return quat


#: Orientation (w, x, y, z) of the forward camera in the body frame: looking along body +x.
CAMERA_QUAT = _camera_quat()


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"DroneConfig.{name}={value!r} must be a positive finite number")


@dataclass(frozen=True)
class DroneConfig:
    """Airframe, limits and velocity-controller gains of the quadrotor (SI units).

    Attributes:
        mass: total mass in kg.
        span: rotor-tip to rotor-tip width in m (the collision box is this wide).
        inertia: principal moments of inertia (Ixx, Iyy, Izz) in kg m^2.
        max_speed: horizontal speed limit in m/s (commands are clipped to it).
        max_vertical_speed: vertical speed limit in m/s.
        max_tilt_deg: largest roll/pitch the controller commands, in degrees.
        max_thrust_to_weight: thrust actuator range as a multiple of the weight.
        physics_rate_hz: physics and controller rate; must divide 20 Hz control steps evenly.
        control_rate_hz: rate of the velocity commands (one env step).
        velocity_gain: outer-loop gain in 1/s (acceleration = gain * velocity error).
        attitude_gain: inner-loop gain on the rotation error, in 1/s^2.
        rate_gain: inner-loop gain on the angular-velocity error, in 1/s.
        max_yaw_rate: yaw-rate limit in rad/s when turning toward the yaw target.
        camera_fovy_deg: vertical field of view of the forward camera in degrees.
        camera_offset: camera position in the body frame, m.
    """

    mass: float = 1.0
    span: float = 0.3
    inertia: tuple[float, float, float] = (0.0082, 0.0082, 0.0149)
    max_speed: float = 5.0
    max_vertical_speed: float = 2.0
    max_tilt_deg: float = 30.0
    max_thrust_to_weight: float = 2.5
    physics_rate_hz: int = 200
    control_rate_hz: int = CONTROL_RATE_HZ
    velocity_gain: float = 4.0
    attitude_gain: float = 250.0
    rate_gain: float = 30.0
    max_yaw_rate: float = 2.5
    camera_fovy_deg: float = 90.0
    camera_offset: tuple[float, float, float] = (0.17, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("mass", "span", "max_speed", "max_vertical_speed", "max_tilt_deg",
                     "velocity_gain", "attitude_gain", "rate_gain", "max_yaw_rate"):
            _positive(name, float(getattr(self, name)))
        if len(self.inertia) != 3:
            raise ConfigError(f"DroneConfig.inertia={self.inertia!r} must be 3 moments (Ixx, Iyy, Izz)")
        for value in self.inertia:
            _positive("inertia", float(value))
        if not 0.0 < self.max_tilt_deg < 80.0:
            raise ConfigError(f"DroneConfig.max_tilt_deg={self.max_tilt_deg!r} must lie in (0, 80) degrees")
        if not self.max_thrust_to_weight > 1.2:
            raise ConfigError(
                f"DroneConfig.max_thrust_to_weight={self.max_thrust_to_weight!r} must exceed 1.2 "
                "(the drone must be able to climb while tilted)"
            )
        if self.physics_rate_hz not in ALLOWED_PHYSICS_RATES:
            raise ConfigError(
                f"DroneConfig.physics_rate_hz={self.physics_rate_hz!r}; allowed: {ALLOWED_PHYSICS_RATES}"
            )
        if self.control_rate_hz <= 0 or self.physics_rate_hz % self.control_rate_hz:
            raise ConfigError(
                f"DroneConfig.control_rate_hz={self.control_rate_hz!r} must be positive and divide "
                f"physics_rate_hz={self.physics_rate_hz}"
            )
        if not 10.0 <= self.camera_fovy_deg <= 150.0:
            raise ConfigError(f"DroneConfig.camera_fovy_deg={self.camera_fovy_deg!r} must lie in [10, 150]")
        if len(self.camera_offset) != 3:
            raise ConfigError(f"DroneConfig.camera_offset={self.camera_offset!r} must be (x, y, z) in m")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return self.physics_rate_hz // self.control_rate_hz

    @property
    def timestep(self) -> float:
        """Physics timestep in s."""
        return 1.0 / self.physics_rate_hz

    @property
    def control_dt(self) -> float:
        """Duration of one control step in s."""
        return 1.0 / self.control_rate_hz


def add_drone(spec: mujoco.MjSpec, config: DroneConfig, pos: tuple[float, float, float] = (0.0, 0.0, 2.0)) -> None:
    """Add the quadrotor body, its camera, site and four actuators to `spec` (a `mujoco.MjSpec`)."""
    body = spec.worldbody.add_body(name=DRONE_BODY, pos=list(pos))
    body.add_freejoint(name="drone_free")
    body.mass = config.mass
    body.inertia = list(config.inertia)
    body.explicitinertial = True
    body.ipos = [0.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    half = config.span / 2.0
    rotor_r = 0.17 * config.span
    arm = (half - rotor_r) / math.sqrt(2.0)
    visual = {"contype": 0, "conaffinity": 0, "group": 2, "mass": 0.0}
    body.add_geom(name="drone_hull", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.25 * half, 0.18 * half, 0.05 * config.span],
                  rgba=[0.15, 0.15, 0.17, 1.0], **visual)
    for sx, sy in ((1, 1), (1, -1)):
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.02 * config.span, 0, 0],
                      fromto=[-sx * arm, -sy * arm, 0.0, sx * arm, sy * arm, 0.0], rgba=[0.2, 0.2, 0.22, 1.0], **visual)
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[rotor_r, 0.004, 0], pos=[sx * arm, sy * arm, 0.02],
                      rgba=[0.7, 0.7, 0.75, 0.6], **visual)
    body.add_geom(name=DRONE_COLLISION_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=[half, half, 0.06],
                  contype=1, conaffinity=1, group=4, mass=0.0, rgba=[1, 0, 0, 0.2])
    body.add_site(name=DRONE_SITE)
    body.add_camera(name=DRONE_CAMERA, pos=list(config.camera_offset), fovy=config.camera_fovy_deg,
                    quat=CAMERA_QUAT.tolist())
    max_thrust = config.max_thrust_to_weight * config.mass * GRAVITY
    torque_limits = (2.0, 2.0, 1.0)
    gears = ([0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 1])
    ranges = ((0.0, max_thrust), *((-lim, lim) for lim in torque_limits))
    for name, gear, ctrlrange in zip(("thrust", "torque_x", "torque_y", "torque_z"), gears, ranges, strict=True):
        act = spec.add_actuator(name=f"drone_{name}", target=DRONE_SITE, trntype=mujoco.mjtTrn.mjTRN_SITE)
        act.gear = [float(g) for g in gear]
        act.ctrllimited = True
        act.ctrlrange = list(ctrlrange)
    spec.option.timestep = config.timestep
    spec.option.gravity = [0.0, 0.0, -GRAVITY]


def camera_settings(config: DroneConfig | None = None) -> dict[str, Any]:
    """The forward camera as stored in every episode: ``fovy_deg``, ``pos`` (3,) m and ``quat``
    (4,) w x y z in the body frame."""
    cfg = config or DroneConfig()
    return {"fovy_deg": float(cfg.camera_fovy_deg), "pos": [float(v) for v in cfg.camera_offset],
            "quat": [float(v) for v in CAMERA_QUAT]}


@dataclass(frozen=True)
class DroneHandles:
    """Ids of the drone's elements in a compiled `mujoco.MjModel`."""

    body_id: int
    collision_geom_id: int
    camera_id: int
    qpos_adr: int
    qvel_adr: int
    actuator_ids: tuple[int, int, int, int]

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> DroneHandles:
        """Look the drone up in `model` (built with `add_drone`)."""
        body = model.body(DRONE_BODY)
        joint = model.jnt_dofadr[body.jntadr[0]]
        acts = tuple(model.actuator(f"drone_{n}").id for n in ("thrust", "torque_x", "torque_y", "torque_z"))
        return cls(
            body_id=int(body.id),
            collision_geom_id=int(model.geom(DRONE_COLLISION_GEOM).id),
            camera_id=int(model.camera(DRONE_CAMERA).id),
            qpos_adr=int(model.jnt_qposadr[body.jntadr[0]]),
            qvel_adr=int(joint),
            actuator_ids=acts,  # type: ignore[arg-type]
        )
