"""From a heading-frame direction to the env's action, and the yaw rules every pilot shares.

A policy outputs a direction in the drone's heading frame (x forward, y left, z up), the inverse
of the training labels (:mod:`causalnav.data.labels`). :func:`direction_to_action` turns it into
the env's action ``(vx, vy, vz m/s world, yaw rad)``: the flight speed times the unit direction
rotated to the world, and a heading command from a yaw rule:

- ``"target"`` (the paper's): face the task's current marker, a point taken from the simulator;
- ``"velocity"``: turn toward the commanded horizontal velocity by at most ``yaw_rate`` rad/s
  (the heading lags the motion, so a recorded turn shows in the heading-frame labels).

The expert records with the same rules (``ExpertConfig.yaw``), so a network flown with the rule
of its data sees the consequences of its commands that it saw while learning.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from causalnav.errors import ConfigError
from causalnav.geometry import bearing, heading_to_world, wrap_angle

YAW_RULES = ("target", "velocity")
#: Turn rate of the ``"velocity"`` rule, rad/s (the controller's own limit is 2.5 rad/s).
DEFAULT_YAW_RATE = 1.0
#: Below this horizontal speed (m/s) the ``"velocity"`` rule keeps the heading.
MIN_TURN_SPEED = 0.3


def check_yaw_rule(rule: object) -> str:
    """``rule`` if it is one of :data:`YAW_RULES`, else ``ConfigError``."""
    if rule not in YAW_RULES:
        raise ConfigError(f"yaw rule {rule!r} is not one of {', '.join(YAW_RULES)}")
    return str(rule)


def follow_velocity(yaw: float, velocity: ArrayLike, dt: float,
                    max_rate: float = DEFAULT_YAW_RATE, min_speed: float = MIN_TURN_SPEED) -> float:
    """The ``"velocity"`` rule: ``yaw`` (rad) turned toward the heading of the world-frame
    ``velocity (3,)`` m/s by at most ``max_rate * dt`` rad; unchanged when slower than ``min_speed``."""
    v = np.asarray(velocity, dtype=np.float64)
    if float(np.hypot(v[0], v[1])) < min_speed:
        return float(yaw)
    error = wrap_angle(math.atan2(float(v[1]), float(v[0])) - yaw)
    step = max_rate * dt
    return float(wrap_angle(yaw + min(max(error, -step), step)))


def direction_to_action(direction: ArrayLike, *, yaw: float, speed: float, rule: str = "target",
                        position: ArrayLike | None = None, marker: ArrayLike | None = None,
                        dt: float = 0.05, yaw_rate: float = DEFAULT_YAW_RATE) -> NDArray[np.float32]:
    """The env action ``(4,)`` for a heading-frame ``direction (3,)`` at heading ``yaw`` (rad).

    Velocity: ``speed`` (m/s) times the unit direction rotated to the world (a zero direction
    hovers). Heading: the ``rule``; ``"target"`` needs the drone's ``position`` and the
    ``marker`` to face (world m) and keeps ``yaw`` without them; ``"velocity"`` uses ``dt`` (s)
    and ``yaw_rate`` (rad/s).
    """
    check_yaw_rule(rule)
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    norm = float(np.linalg.norm(d))
    if not math.isfinite(norm):
        raise ConfigError(f"direction {d.tolist()} is not finite")
    velocity = speed * heading_to_world(d / norm, yaw) if norm > 1e-9 else np.zeros(3)
    if rule == "target":
        faced = None if position is None or marker is None else bearing(position, marker)
        yaw_command = float(yaw) if faced is None else faced
    else:
        yaw_command = follow_velocity(yaw, velocity, dt, yaw_rate)
    return np.array([*velocity, yaw_command], dtype=np.float32)
