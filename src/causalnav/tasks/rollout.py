"""One rollout loop for every pilot: the expert that records data, a trained network, a baseline.

A :class:`Pilot` is reset with the env's first observation, then maps each ``(obs, info)`` to an
action ``(vx, vy, vz m/s world, yaw rad)``; it may give up by raising :class:`PilotAbort`.
:func:`rollout` flies one episode of an env made with a task and returns an :class:`Outcome`
whose ``reason`` is one of the shared :data:`REASONS`. Observers (the dataset recorder, a video
writer, an intervention) see every ``(obs, info, action)`` before the action is applied.

What a pilot is handed: the unwrapped env at ``reset`` (for its sensors: camera, lidar, the
task's guidance), then the observations and ``info``. The outcome's minimum clearance is
measured on the world's ground truth after the flight, for reports only; it is never handed to
a pilot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from causalnav.errors import ConfigError
from causalnav.planning.planner import TARGET_OCCUPIED, UNREACHABLE

if TYPE_CHECKING:
    import gymnasium as gym

    from causalnav.sim.contract import FlightEnv

#: the task was completed
SUCCESS = "ok"
#: the drone touched the ground or an obstacle
COLLISION = "collision"
#: the time limit passed first
TIMEOUT = "timeout"
#: the expert's fixed route (chase) got blocked by an obstacle it saw later
PATH_OCCUPIED = "path-occupied"
#: the task offered the expert no goal to plan to
NO_GOAL = "no-goal"
#: placement failures of the tasks: no valid scenario in this world and start
NO_TARGET, NO_OCCLUDED_TARGET, NO_PATH, NO_BLAZES = "no-target", "no-occluded-target", "no-path", "no-blazes"
#: placement failure of ``static-detour``: no target in view with an obstacle on the straight path
NO_DETOUR_TARGET = "no-detour-target"

LOOP_REASONS = (SUCCESS, COLLISION, TIMEOUT)
#: reasons a pilot gives up (:class:`PilotAbort`); the planner's are the expert's
PILOT_ABORTS = (TARGET_OCCUPIED, UNREACHABLE, PATH_OCCUPIED, NO_GOAL)
PLACEMENT_FAILURES = (NO_TARGET, NO_OCCLUDED_TARGET, NO_PATH, NO_BLAZES, NO_DETOUR_TARGET)
#: Every reason an :class:`Outcome` can carry.
REASONS: tuple[str, ...] = LOOP_REASONS + PILOT_ABORTS + PLACEMENT_FAILURES


class PilotAbort(Exception):
    """Raised by :meth:`Pilot.act` to end the episode; ``reason`` is one of :data:`PILOT_ABORTS`."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@runtime_checkable
class Pilot(Protocol):
    """Anything that flies: ``name`` is stored with every outcome."""

    name: str

    def reset(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """Start an episode; ``env`` is the unwrapped env (sensors and the task's guidance)."""

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        """The action ``(4,)`` for this control step, or raise :class:`PilotAbort`."""


class Observer(Protocol):
    """Sees each step before its action is applied (``obs`` and ``info`` are what the pilot saw)."""

    def on_step(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any],
                action: np.ndarray) -> None: ...


@dataclass(frozen=True)
class Outcome:
    """How one episode ended.

    Attributes:
        pilot: the pilot's name.
        reason: one of :data:`REASONS` (``"ok"`` = success).
        steps: control steps flown.
        sim_time: simulated seconds flown.
        path_length: length of the flown path, m.
        min_clearance: smallest distance of the drone's centre to an obstacle or the ground,
            measured on the world's ground truth after the flight, m; None where the env has no
            ground truth.
        final_distance: distance to the task's goal at the end, m (None when not known).
        task: the task's last ``info`` entries (phase, occlusion kind, ...).
        stats: the pilot's own counters, when it keeps any (``pilot.stats``).
    """

    pilot: str
    reason: str
    steps: int
    sim_time: float
    path_length: float
    min_clearance: float | None
    final_distance: float | None
    task: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.reason == SUCCESS

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return asdict(self)


TASK_INFO_KEYS = ("task", "phase", "success", "task_failure", "distance")


def rollout(env: gym.Env[dict[str, Any], Any], pilot: Pilot, *, seed: int, options: dict[str, Any] | None = None,
            observers: Sequence[Observer] = (), max_steps: int | None = None) -> Outcome:
    """Fly one episode of ``env`` (a Gymnasium env made with a task) with ``pilot``.

    ``env.reset(seed=seed, options=options)`` starts it; the episode ends at a collision, the
    task's success or failure, the pilot's :class:`PilotAbort`, the env's termination or
    truncation (its time limit), or after ``max_steps`` steps when given (both: ``"timeout"``).
    A task whose placement failed ends it before the first step (``steps == 0``).
    """
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1):
        raise ConfigError(f"max_steps={max_steps!r}; give a positive number of control steps or None")
    obs, info = env.reset(seed=int(seed), options=options)
    u = env.unwrapped
    task = getattr(u, "task", None)
    positions = [np.asarray(info["position"], dtype=np.float64)]
    failure = getattr(task, "failure", None)
    if failure is not None:
        return _outcome(u, pilot, str(failure), 0, info, positions)
    pilot.reset(u, obs, info)
    reason = TIMEOUT
    steps = 0
    while max_steps is None or steps < max_steps:
        try:
            action = np.asarray(pilot.act(obs, info), dtype=np.float64)
        except PilotAbort as abort:
            reason = abort.reason
            break
        for observer in observers:
            observer.on_step(u, obs, info, action)
        obs, _, terminated, truncated, info = env.step(action.astype(np.float32))
        steps += 1
        positions.append(np.asarray(info["position"], dtype=np.float64))
        if info["collision"]:
            reason = COLLISION
            break
        if info.get("success"):
            reason = SUCCESS
            break
        if info.get("task_failure") is not None:
            reason = str(info["task_failure"])
            break
        if terminated or truncated:
            reason = TIMEOUT
            break
    return _outcome(u, pilot, reason, steps, info, positions)


def _outcome(env: FlightEnv, pilot: Pilot, reason: str, steps: int, info: dict[str, Any],
             positions: list[np.ndarray]) -> Outcome:
    path = np.asarray(positions)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0
    clearance = None
    world = getattr(env, "world", None)
    if world is not None and hasattr(world, "clearance"):
        clearance = float(np.min(world.clearance(path)))
    distance = info.get("distance")
    rate = float(env.control_rate_hz)
    stats = dict(getattr(pilot, "stats", {}) or {})
    task = {k: v for k, v in info.items() if k in TASK_INFO_KEYS or k not in _ENV_INFO_KEYS}
    return Outcome(
        pilot=str(getattr(pilot, "name", type(pilot).__name__)), reason=reason, steps=steps,
        sim_time=steps / rate, path_length=length, min_clearance=clearance,
        final_distance=None if distance is None or not math.isfinite(distance) else float(distance),
        task={k: _plain(v) for k, v in task.items()}, stats={k: _plain(v) for k, v in stats.items()},
    )


#: ``info`` entries the env itself writes (the rest comes from the task).
_ENV_INFO_KEYS = frozenset({"position", "quaternion", "velocity", "yaw", "collision", "step", "time",
                            "world_seed", "episode_seed", "target", "marker"})


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
