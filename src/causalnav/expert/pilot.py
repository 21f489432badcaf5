"""The expert pilot: plans on its own lidar map and flies the task's scenario.

It is a :class:`~causalnav.tasks.rollout.Pilot`. At reset it builds its voxel map (with the
task's map settings) from a first lidar sweep; each control step a new sweep goes into the map;
the planner re-plans every ``replan_every`` steps (at once when the goal changes or the path
ahead turns out blocked); pure pursuit turns the spline into a world-frame velocity command; the
yaw faces the task's current marker. The chase task's path is fixed (the paper's protocol): it is
followed, never re-planned, and the run is aborted when a lidar voxel lands on it.

It reads the env's sensors (position, heading, lidar, camera intrinsics) and the task's guidance
(goal, what to face, route), never the world's ground truth. It gives up with
:class:`~causalnav.tasks.rollout.PilotAbort` and one of ``"target-occupied"``, ``"unreachable"``,
``"no-goal"`` or ``"path-occupied"`` (chase).

Each step it also keeps what it *wants* to fly (:attr:`ExpertPilot.wanted`: the pure-pursuit
velocity before the acceleration limit, None when it hovers or gives up): the expert label of
the state (:mod:`causalnav.expert.shadow` runs it beside any other pilot as a labeller). Its
acceleration limit works from the command the pilot in control chose at the previous step
(:meth:`ExpertPilot.executed`; its own while it flies alone, injected noise left out).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError, check_fields
from causalnav.geometry import bearing
from causalnav.planning.planner import (
    TARGET_OCCUPIED,
    UNREACHABLE,
    PlannerConfig,
    Visibility,
    plan_path,
)
from causalnav.planning.pursuit import PurePursuit, PursuitConfig
from causalnav.planning.voxel_map import MapConfig, VoxelMap
from causalnav.tasks.commands import DEFAULT_YAW_RATE, check_yaw_rule, follow_velocity
from causalnav.tasks.rollout import NO_GOAL, PATH_OCCUPIED, PilotAbort

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv


@dataclass(frozen=True)
class ExpertConfig:
    """Settings of the expert pilot (stored with every episode).

    Attributes:
        speed: cruise speed, m/s.
        lookahead_time: pure-pursuit look-ahead = ``max(min_lookahead, speed * lookahead_time)``, s.
        min_lookahead: shortest look-ahead, m.
        replan_every: control steps between re-plans (20 Hz; 10 = twice a second).
        timeout_s: simulated seconds before the run is aborted as ``"timeout"``.
        max_plan_failures: consecutive failed re-plans (while following the last good path, or
            hovering when it is blocked) before the run is aborted as ``"unreachable"``; a
            failed plan is retried with twice the margin and three times the expansions first.
        check_ahead: metres of the current path ahead of the drone checked against the map each
            step (a blocked path triggers an immediate re-plan).
        frustum_margin_deg: the planner keeps the target this many degrees inside the camera's
            vertical field of view (static task).
        switch_margin: a re-planned path replaces the current one (still free, same goal)
            only when it is shorter by more than this fraction (hysteresis against dithering).
        max_accel: the commanded velocity changes by at most this much per second, m/s^2
            (smoother flight and labels; None: no limit). Hovering when blocked is immediate.
        yaw: the heading rule while recording (:mod:`causalnav.tasks.commands`): ``"target"``
            faces the task's marker (the paper's); ``"velocity"`` turns toward the commanded
            motion at ``yaw_rate``, so the target drifts in view and the labels carry the turns.
        yaw_rate: turn rate of the ``"velocity"`` rule, rad/s.
        planner: search settings.
    """

    speed: float = 2.0
    lookahead_time: float = 1.0
    min_lookahead: float = 1.5
    replan_every: int = 10
    timeout_s: float = 60.0
    max_plan_failures: int = 6
    check_ahead: float = 6.0
    frustum_margin_deg: float = 10.0
    switch_margin: float = 0.15
    max_accel: float | None = 3.0
    yaw: str = "target"
    yaw_rate: float = DEFAULT_YAW_RATE
    planner: PlannerConfig = field(default_factory=PlannerConfig)

    def __post_init__(self) -> None:
        check_yaw_rule(self.yaw)
        for name in ("speed", "lookahead_time", "min_lookahead", "timeout_s", "check_ahead", "yaw_rate"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"ExpertConfig.{name}={value!r} must be a positive number")
        for name in ("replan_every", "max_plan_failures"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"ExpertConfig.{name}={value!r} must be an integer >= 1")
        if self.max_accel is not None and not self.max_accel > 0:
            raise ConfigError(f"ExpertConfig.max_accel={self.max_accel!r} must be > 0 m/s^2 or None")
        if not self.switch_margin >= 0:
            raise ConfigError(f"ExpertConfig.switch_margin={self.switch_margin!r} must be >= 0")
        if not 0 <= self.frustum_margin_deg < 45:
            raise ConfigError(f"ExpertConfig.frustum_margin_deg={self.frustum_margin_deg!r} must be in [0, 45)")

    def pursuit(self, speed: float | None = None, lookahead: float | None = None) -> PursuitConfig:
        """The pure-pursuit settings at this speed (``lookahead`` fixes the distance, m)."""
        v = self.speed if speed is None else speed
        if lookahead is not None:
            return PursuitConfig(speed=v, lookahead_time=1e-9, min_lookahead=lookahead,
                                 min_speed=min(0.5, v))
        return PursuitConfig(speed=v, lookahead_time=self.lookahead_time,
                             min_lookahead=self.min_lookahead, min_speed=min(0.5, v))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able settings (the planner nested as a dict)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ExpertConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ConfigError`` naming them."""
        check_fields(cls, d)
        kwargs = dict(d)
        if isinstance(kwargs.get("planner"), dict):
            check_fields(PlannerConfig, kwargs["planner"])
            kwargs["planner"] = PlannerConfig(**kwargs["planner"])
        return cls(**kwargs)


class ExpertPilot:
    """The expert as a :class:`~causalnav.tasks.rollout.Pilot` (``name = "expert"``).

    ``stats`` counts plans, failed plans, A* expansions and hovering steps of the episode.
    """

    name = "expert"

    def __init__(self, config: ExpertConfig | dict[str, Any] | None = None) -> None:
        if isinstance(config, dict):
            config = ExpertConfig.from_dict(config)
        if config is not None and not isinstance(config, ExpertConfig):
            raise ConfigError(f"expert={config!r} must be an ExpertConfig or its dict")
        self.cfg = config or ExpertConfig()
        self.stats: dict[str, int] = {}

    def reset(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """Build the map from a first sweep and take the task's guidance (``env.task``)."""
        task = getattr(env, "task", None)
        if task is None or not hasattr(task, "goal"):
            raise ConfigError("the expert flies a task with guidance (goal, face, route): make the env "
                              "with task='static', 'occlusion', 'chase' or 'hiking'")
        config = self.cfg
        self.env = env
        self.task = task
        self.rate = float(env.control_rate_hz)
        self.vmap: VoxelMap = getattr(task.config, "map", MapConfig()).build()
        self.vmap.insert(env.lidar_scan())
        fovy = math.degrees(2.0 * math.atan(0.5 * env.camera.size / env.camera.intrinsics()[0, 0]))
        self.visibility = Visibility(vfov_deg=max(5.0, fovy - 2 * config.frustum_margin_deg))
        lookahead = getattr(task.config, "lookahead", None) if task.route is not None else None
        self.pursuit = PurePursuit(config.pursuit(lookahead=lookahead))
        self.last_plan = -(10**9)
        self.plan_failures = 0
        self.goal: NDArray[np.float64] | None = None
        self._path_goal: NDArray[np.float64] | None = None
        self.last_command = np.zeros(3)
        self.wanted: NDArray[np.float64] | None = None
        self.stats = {"plans": 0, "plan_failures": 0, "expansions": 0, "hover_steps": 0}
        p = config.planner
        self._wide = dataclasses.replace(p, margin=2 * p.margin, max_expansions=3 * p.max_expansions)
        if task.route is not None:
            self.pursuit.set_path(task.route, env.position)

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        """The command ``(vx, vy, vz, yaw)`` for this step; raises ``PilotAbort`` to give up."""
        action, abort = self.command(int(info["step"]))
        if abort is not None:
            raise PilotAbort(abort)
        assert action is not None
        return action

    def _plan(self, pos: NDArray[np.float64], step: int) -> str | None:
        """Re-plan to the task's goal; return an abort reason or None."""
        goal = self.task.goal
        if goal is None:  # the task offers no goal in this state (a shadowed learner's)
            return NO_GOAL
        radius = self.task.goal_radius
        self.last_plan = step
        self.goal = np.array(goal, dtype=np.float64)
        self.stats["plans"] += 1
        res = None
        if self.task.keep_visible:
            res = plan_path(self.vmap, pos, goal, self.cfg.planner, visibility=self.visibility,
                            goal_radius=radius)
        if res is None or (res.path is None and res.reason != TARGET_OCCUPIED):
            res = plan_path(self.vmap, pos, goal, self.cfg.planner, goal_radius=radius)
        if res.path is None and res.reason != TARGET_OCCUPIED:  # a wider, longer search
            self.stats["expansions"] += res.expansions
            res = plan_path(self.vmap, pos, goal, self._wide, goal_radius=radius)
        self.stats["expansions"] += res.expansions
        if res.path is not None:
            if not self._keep_current(pos, res.path.length, goal):
                self.pursuit.set_path(res.path, pos)
            self.plan_failures = 0
            return None
        self.plan_failures += 1
        self.stats["plan_failures"] += 1
        if res.reason == TARGET_OCCUPIED or self.pursuit.path is None:
            return res.reason
        return res.reason if self.plan_failures >= self.cfg.max_plan_failures else None

    def _keep_current(self, pos: NDArray[np.float64], new_length: float, goal: NDArray[np.float64]) -> bool:
        """Hysteresis against dithering between routes: keep following the current path when
        it still ends at this goal, its remainder is free in the map, and the new path is not
        shorter by more than ``switch_margin``."""
        path = self.pursuit.path
        if path is None or self._path_goal is None or not np.array_equal(self._path_goal, goal):
            self._path_goal = np.array(goal, dtype=np.float64)
            return False
        remaining = self.pursuit.remaining() + float(
            np.linalg.norm(path.at(self.pursuit.progress) - pos))
        if remaining > new_length * (1.0 + self.cfg.switch_margin):
            return False
        rest = path.samples[path.s >= self.pursuit.progress]
        rest = rest[np.linalg.norm(rest - pos, axis=1) > 1.0]
        end = self.vmap.voxel_index(path.end[None])
        rest = rest[~np.all(self.vmap.voxel_index(rest) == end, axis=1)]
        return not bool(rest.shape[0]) or not bool(self.vmap.occupied(rest).any())

    def _ahead_blocked(self, pos: NDArray[np.float64], inflation: int | None) -> bool:
        """Whether the path ahead (``check_ahead`` m; a fixed route: to its end) now crosses an
        occupied voxel, ignoring the first metre around the drone and the goal's voxel."""
        path = self.pursuit.path
        if path is None:
            return False
        s0 = self.pursuit.progress
        sel = path.s >= s0
        if self.task.route is None:
            sel &= path.s <= s0 + self.cfg.check_ahead
        pts = path.samples[sel]
        pts = pts[np.linalg.norm(pts - pos, axis=1) > 1.0]
        end = self.vmap.voxel_index(path.end[None])
        pts = pts[~np.all(self.vmap.voxel_index(pts) == end, axis=1)]
        return bool(pts.shape[0]) and bool(self.vmap.occupied(pts, inflation).any())

    def command(self, step: int) -> tuple[NDArray[np.float64] | None, str | None]:
        """Scan, (re)plan and pursue: the action ``(4,)`` for this step, or an abort reason.

        A blocked path triggers a re-plan (at most every ``replan_every // 2`` steps); while no
        new path is found the drone hovers, facing the marker."""
        env, task = self.env, self.task
        self.wanted = None
        pos = np.asarray(env.position, dtype=np.float64)
        if step > 0:
            self.vmap.insert(env.lidar_scan())
        hover = False
        if task.route is not None:
            if step % self.cfg.replan_every == 0 and self._ahead_blocked(pos, inflation=0):
                return None, PATH_OCCUPIED
        else:
            goal_moved = self.goal is None or task.goal is None or not np.array_equal(self.goal, task.goal)
            since = step - self.last_plan
            blocked = self._ahead_blocked(pos, inflation=None)
            if goal_moved or since >= self.cfg.replan_every or (
                blocked and since >= max(1, self.cfg.replan_every // 2)
            ):
                reason = self._plan(pos, step)
                if reason is not None:
                    return None, reason
                blocked = self.plan_failures > 0 and blocked
            hover = blocked and self.plan_failures > 0
        if hover:
            self.stats["hover_steps"] += 1
            self.last_command = np.zeros(3)  # stop at once (safety), not rate-limited
            return np.array([0.0, 0.0, 0.0, self._yaw(pos, self.last_command)]), None
        if self.pursuit.path is None:  # a shadowed learner's state it found no path from yet
            return None, UNREACHABLE
        _, vel = self.pursuit.step(pos)
        self.wanted = np.asarray(vel, dtype=np.float64).copy()
        vel = self._limit_accel(vel)
        return np.array([vel[0], vel[1], vel[2], self._yaw(pos, vel)], dtype=np.float64), None

    def executed(self, action: np.ndarray) -> None:
        """The command ``(4,)`` the pilot in control chose this step (another pilot's, or this
        one's without the injected noise): the next step's acceleration limit works from it.
        Flying alone, the expert's own command is the chosen one and this changes nothing."""
        self.last_command = np.asarray(action, dtype=np.float64)[:3].copy()

    def _yaw(self, pos: NDArray[np.float64], velocity: NDArray[np.float64]) -> float:
        """The heading command of the yaw rule: ``"target"`` faces the task's marker (keeps the
        heading when there is none or it is right above); ``"velocity"`` turns toward the
        commanded ``velocity``."""
        if self.cfg.yaw == "velocity":
            return follow_velocity(float(self.env.yaw), velocity, 1.0 / self.rate, self.cfg.yaw_rate)
        face = self.task.face
        yaw = None if face is None else bearing(pos, face)
        return float(self.env.yaw) if yaw is None else yaw

    def _limit_accel(self, vel: NDArray[np.float64]) -> NDArray[np.float64]:
        """Change the commanded velocity by at most ``max_accel * 50 ms`` per step."""
        if self.cfg.max_accel is not None:
            dv = vel - self.last_command
            lim = self.cfg.max_accel / self.rate
            n = float(np.linalg.norm(dv))
            if n > lim:
                vel = self.last_command + dv * (lim / n)
        self.last_command = np.asarray(vel, dtype=np.float64).copy()
        return vel
