"""Flying a direction under a protocol, and the two blind baselines.

Protocols (:data:`PROTOCOLS`) say what enters a direction-flying pilot's command besides its
direction:

- ``paper``: the yaw faces the task's current marker from the simulator (the authors' oracle);
  the velocity is the flight speed times the direction rotated to the world;
- ``free``: nothing from the simulator enters the command; the yaw follows the commanded
  direction through the ``"velocity"`` yaw rule that collection shares (``--yaw velocity``).

Baselines: :class:`StraightPilot` flies straight at the task's current marker, taken from the
simulator (what needs no vision at all); :class:`ForwardPilot` always flies the heading frame's
forward direction (what a network that ignores its image does).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from causalnav.errors import unknown_name
from causalnav.geometry import bearing
from causalnav.sim.contract import FlightEnv
from causalnav.tasks.commands import DEFAULT_YAW_RATE, direction_to_action

__all__ = ["BASELINE_SPEED", "PROTOCOLS", "PROTOCOL_YAW", "ForwardPilot", "Steering", "StraightPilot",
           "check_protocol"]

PROTOCOLS = ("paper", "free")
#: The yaw rule each protocol flies a direction with.
PROTOCOL_YAW = {"paper": "target", "free": "velocity"}
#: Speed of the blind baselines, m/s: the expert's default cruise speed.
BASELINE_SPEED = 2.0


def check_protocol(protocol: object) -> str:
    """``protocol`` if it is one of :data:`PROTOCOLS`, else ``ConfigError``."""
    if protocol not in PROTOCOLS:
        raise unknown_name("protocol", str(protocol), PROTOCOLS)
    return str(protocol)


class Steering:
    """What every direction-flying pilot shares: a heading-frame direction (3,) -> the env action
    ``(vx, vy, vz m/s world, yaw rad)`` at ``speed`` m/s, per protocol."""

    def __init__(self, protocol: str, speed: float, yaw_rate: float = DEFAULT_YAW_RATE) -> None:
        self.protocol = check_protocol(protocol)
        self.speed = float(speed)
        self.yaw_rate = float(yaw_rate)
        self.dt = 0.05

    def reset(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.dt = 1.0 / float(env.control_rate_hz)

    def steer(self, direction: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return direction_to_action(direction, yaw=float(info["yaw"]), speed=self.speed,
                                   rule=PROTOCOL_YAW[self.protocol], position=info["position"],
                                   marker=info.get("marker"), dt=self.dt, yaw_rate=self.yaw_rate)


class ForwardPilot(Steering):
    """Always ``(1, 0, 0)`` in the heading frame, flown under the protocol."""

    name = "forward"

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        return self.steer(np.array([1.0, 0.0, 0.0]), info)


class StraightPilot:
    """Straight at the task's current marker (``info["marker"]``, from the simulator) at
    ``speed`` m/s, facing it, under either protocol; hovers while the task shows none."""

    name = "straight"

    def __init__(self, speed: float = BASELINE_SPEED) -> None:
        self.speed = float(speed)

    def reset(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        position, yaw = np.asarray(info["position"], dtype=np.float64), float(info["yaw"])
        marker = info.get("marker")
        if marker is None:
            return np.array([0.0, 0.0, 0.0, yaw], dtype=np.float32)
        offset = np.asarray(marker, dtype=np.float64) - position
        distance = float(np.linalg.norm(offset))
        velocity = self.speed * offset / distance if distance > 1e-9 else np.zeros(3)
        faced = bearing(position, marker)
        return np.array([*velocity, yaw if faced is None else faced], dtype=np.float32)
