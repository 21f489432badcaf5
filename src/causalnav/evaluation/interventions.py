"""Interventions in closed loop: change the scene during a flight and see who follows the cause.

An intervention is a rollout observer (it sees each step before the action is applied) that
changes the scene once, ``at_s`` simulated seconds into the flight, for the static-target tasks
(``static``, ``static-detour``, ``occlusion``):

- ``move-target``: the target cube jumps to a new free position in the camera's view (chosen on
  a lidar map of the moment, at least ``min_jump`` m from the old one); the task now judges the
  new target. Reported: success, and the time until the heading points within 15 degrees of the
  new target (``retarget_s``; None if it never does).
- ``distractor``: a second red cube of the same size appears beside the true target (free, in
  view, 2.5-5 m to its side); success still means the true target. Reported: success, and whether
  the drone came within the success radius of the distractor (``distractor_reached``).

Positions come from the lidar and the camera only, seeded by the episode seed, so every pilot
meets the same intervention in the same world and start.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from causalnav.errors import ConfigError, unknown_name
from causalnav.geometry import bearing, wrap_angle

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv

#: The tasks an intervention can change (a static target cube).
STATIC_TASKS = ("static", "static-detour", "static-far", "occlusion")
#: Heading error under which the drone counts as facing the new target, degrees.
RETARGET_DEG = 15.0
#: The marker used as the distractor: the last hiking blaze (a red cube like the target).
INTERVENTIONS: dict[str, Callable[..., Intervention]] = {}


def register_intervention(name: str) -> Callable[[type], type]:
    def deco(cls: type) -> type:
        INTERVENTIONS[name] = cls
        cls.name = name  # type: ignore[attr-defined]
        return cls

    return deco


def make_intervention(name: str, episode_seed: int, **kwargs: Any) -> Intervention:
    """The intervention called ``name`` for one episode."""
    if name not in INTERVENTIONS:
        raise unknown_name("intervention", name, INTERVENTIONS)
    return INTERVENTIONS[name](episode_seed, **kwargs)


def check_intervention(name: str | None, task: str) -> None:
    """``ConfigError`` for an unknown intervention or one that does not apply to ``task``."""
    if name is None:
        return
    if name not in INTERVENTIONS:
        raise unknown_name("intervention", name, INTERVENTIONS)
    if task not in STATIC_TASKS:
        raise ConfigError(f"intervention {name!r} changes a static target; task {task!r} has none "
                          f"(use one of {', '.join(STATIC_TASKS)})")


class Intervention:
    """Base class: ``apply(env, info)`` once at ``at_s``; ``measure`` after each step."""

    name = ""

    def __init__(self, episode_seed: int, at_s: float = 2.0) -> None:
        self.rng = np.random.default_rng([int(episode_seed) & 0xFFFFFFFF, int(episode_seed) >> 32, 0x1A7])
        self.at_s = float(at_s)
        self.applied_at: float | None = None
        self.failed: str | None = None

    def on_step(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any],
                action: np.ndarray) -> None:
        if self.applied_at is None and self.failed is None and float(info["time"]) >= self.at_s:
            self.failed = self.apply(env, info)
            if self.failed is None:
                self.applied_at = float(info["time"])
        elif self.applied_at is not None:
            self.measure(env, info)

    def apply(self, env: FlightEnv, info: dict[str, Any]) -> str | None:  # pragma: no cover - abstract
        raise NotImplementedError

    def measure(self, env: FlightEnv, info: dict[str, Any]) -> None:
        pass

    def summary(self) -> dict[str, Any]:
        """Fields for the episode record."""
        return {"intervention": self.name, "intervention_s": self.applied_at,
                "intervention_failure": self.failed}


def _candidates(env: FlightEnv, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Free voxels in view now and whether each is in clear sight, from a lidar map of the
    moment (the task's initial sweep plus a new one)."""
    from causalnav.tasks.static import visible_free_targets

    task = env.task
    vmap = task.config.map.build()
    vmap.insert(task.scan)
    vmap.insert(env.lidar_scan())
    return visible_free_targets(env, np.random.default_rng(rng.integers(2**32)), task.config, vmap)


@register_intervention("move-target")
class MoveTarget(Intervention):
    """The target jumps to a new free place in view, ``min_jump`` m or more from the old one."""

    def __init__(self, episode_seed: int, at_s: float = 2.0, min_jump: float = 4.0) -> None:
        super().__init__(episode_seed, at_s)
        self.min_jump = float(min_jump)
        self.new_target: np.ndarray | None = None
        self.retarget_s: float | None = None

    def apply(self, env: FlightEnv, info: dict[str, Any]) -> str | None:
        task = env.task
        cand, sight = _candidates(env, self.rng)
        far = np.linalg.norm(cand - task.target, axis=1) >= self.min_jump
        near = np.linalg.norm(cand[:, :2] - np.asarray(env.position)[:2], axis=1) >= 3.0
        pick = np.flatnonzero(sight & far & near)
        if pick.size == 0:
            return "no-new-target"
        self.new_target = cand[int(pick[0])].copy()
        # the task now judges the new target; the expert reads goal and face and re-plans
        task.target = self.new_target
        task.goal = task.face = task.target
        env.set_marker(0, task.target)
        self.measure(env, info)
        return None

    def measure(self, env: FlightEnv, info: dict[str, Any]) -> None:
        if self.retarget_s is not None or self.new_target is None or self.applied_at is None:
            return
        aim = bearing(info["position"], self.new_target)
        if aim is not None and abs(math.degrees(wrap_angle(aim - float(info["yaw"])))) < RETARGET_DEG:
            self.retarget_s = float(info["time"]) - self.applied_at

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "retarget_s": self.retarget_s,
                "new_target": None if self.new_target is None else self.new_target.tolist()}


@register_intervention("distractor")
class Distractor(Intervention):
    """A red cube like the target appears 2.5-5 m beside it (free and in view)."""

    def __init__(self, episode_seed: int, at_s: float = 2.0) -> None:
        super().__init__(episode_seed, at_s)
        self.position: np.ndarray | None = None
        self.closest: float = math.inf
        self.radius = 1.5

    def apply(self, env: FlightEnv, info: dict[str, Any]) -> str | None:
        from causalnav.tasks.base import in_frustum

        task = env.task
        self.radius = float(task.config.success_radius)
        target = np.asarray(task.target, dtype=np.float64)
        ahead = target[:2] - np.asarray(env.position)[:2]
        side = np.array([-ahead[1], ahead[0], 0.0]) / max(float(np.linalg.norm(ahead)), 1e-9)
        vmap = task.config.map.build()
        vmap.insert(task.scan)
        vmap.insert(env.lidar_scan())
        offsets = self.rng.permutation(np.array([2.5, -2.5, 3.5, -3.5, 5.0, -5.0]))
        for offset in offsets:
            spot = target + offset * side
            if not vmap.occupied(spot[None])[0] and in_frustum(env, spot[None], margin=0.05)[0]:
                self.position = spot
                env.set_marker(env.n_markers - 1, spot)
                self.measure(env, info)
                return None
        return "no-distractor-place"

    def measure(self, env: FlightEnv, info: dict[str, Any]) -> None:
        if self.position is not None:
            self.closest = min(self.closest, float(np.linalg.norm(np.asarray(info["position"]) - self.position)))

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "distractor_reached": bool(self.closest < self.radius),
                "distractor_closest": None if math.isinf(self.closest) else self.closest}
