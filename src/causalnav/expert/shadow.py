"""The expert beside any pilot: it labels every state, and flies when the rule gives it control.

:class:`ShadowedFlight` is the one pilot that records data. Each control step the expert (an
:class:`~causalnav.expert.pilot.ExpertPilot`) scans, plans from the drone's actual state on the
map it has built along the *flown* path, and says what it wants to fly; then the executed
command is chosen:

- alone (no learner): the expert's command; with :class:`NoiseConfig` noise, the expert's
  command plus seeded, time-correlated noise (DART: the noisy command flies, the clean label is
  stored);
- beside a learner (DAgger): the expert's command in a share ``beta`` of the control periods
  (``hold_s`` seconds each, drawn from a seeded stream), the learner's otherwise; a state the
  expert cannot label (no path from inside an inflated obstacle, no goal, target occupied) is
  flown by the learner and marked unlabelled, and the flight goes on until the task ends it.

After each step the expert is told the command the pilot in control chose (its acceleration
limit works from it, not from a command of its own that never flew; injected noise is a
disturbance outside it). :attr:`ShadowedFlight.last` holds the step's
label (:class:`StepLabel`): the unit direction the expert wants, in the heading frame of the
state, who flew (``0`` expert, ``1`` learner, ``2`` noise: the codes of
:data:`causalnav.data.schema.FLOWN_BY_NAMES`), and whether the expert could label it.

Alone and without noise it flies exactly as the bare expert does (same records, bit for bit).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.data.schema import FLOWN_BY_EXPERT, FLOWN_BY_LEARNER, FLOWN_BY_NAMES, FLOWN_BY_NOISE
from causalnav.errors import ConfigError
from causalnav.expert.avoid import AvoidConfig, avoid_label
from causalnav.expert.pilot import ExpertConfig, ExpertPilot
from causalnav.geometry import world_to_heading
from causalnav.tasks.rollout import Pilot, PilotAbort

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv

__all__ = ["NoiseConfig", "ShadowedFlight", "StepLabel", "expert_label"]

#: ``flown_by`` codes and their names: the episode schema's (one list, :mod:`causalnav.data.schema`).
EXPERT, LEARNER, NOISE = FLOWN_BY_EXPERT, FLOWN_BY_LEARNER, FLOWN_BY_NOISE
WHO = tuple(FLOWN_BY_NAMES[code] for code in sorted(FLOWN_BY_NAMES))  # WHO[code] is its name
#: Seed streams of an episode's own generators (beside the env's and the task's).
MIX_STREAM, NOISE_STREAM = 71, 72
#: Wanted velocities slower than this (m/s) carry no direction: unlabelled.
MIN_LABEL_SPEED = 1e-6


@dataclass(frozen=True)
class NoiseConfig:
    """Noise injected into the expert's executed command (DART).

    Attributes:
        sigma: standard deviation of each horizontal velocity component's noise, m/s (0: none).
            Vertical motion is left clean: vertical noise mostly flies into the ground or the
            canopy, and the tasks' turning states are horizontal.
        hold_s: the noise is piecewise constant: a new draw every ``hold_s`` seconds (time-
            correlated, so the drone actually drifts off the expert's path before it recovers).
    """

    sigma: float = 0.0
    hold_s: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.sigma, int | float) and math.isfinite(self.sigma) and self.sigma >= 0):
            raise ConfigError(f"noise sigma={self.sigma!r}; use a noise level >= 0 m/s (0: none)")
        if not (isinstance(self.hold_s, int | float) and math.isfinite(self.hold_s) and self.hold_s > 0):
            raise ConfigError(f"noise hold={self.hold_s!r}; use a positive number of seconds, e.g. 0.5")

    @property
    def active(self) -> bool:
        return self.sigma > 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class StepLabel:
    """One step's label: ``label (3,)`` float32 unit heading-frame direction (NaN when not
    labelled), ``labelled``, and ``flown_by`` (0 expert, 1 learner, 2 noise); with
    ``ShadowedFlight(avoid=...)`` also the state's avoid label ``avoid (3,)`` float32 and its
    kind code ``avoid_kind`` (:mod:`causalnav.expert.avoid`; None without)."""

    label: NDArray[np.float32]
    labelled: bool
    flown_by: int
    avoid: NDArray[np.float32] | None = None
    avoid_kind: int | None = None


def expert_label(wanted: NDArray[np.float64] | None, yaw: float) -> NDArray[np.float32]:
    """The unit direction of the world-frame velocity ``wanted`` in the heading frame at
    ``yaw`` (float32 (3,)); NaN when there is none or it is (nearly) zero."""
    if wanted is None:
        return np.full(3, np.nan, dtype=np.float32)
    local = world_to_heading(np.asarray(wanted, dtype=np.float64)[None], np.array([float(yaw)]))[0]
    norm = float(np.linalg.norm(local))
    if not norm > MIN_LABEL_SPEED:
        return np.full(3, np.nan, dtype=np.float32)
    return (local / norm).astype(np.float32)


def _periodic_draws(rng: np.random.Generator, step: int, period: int, cache: dict[int, Any],
                    draw: Any) -> Any:
    """The draw of the period holding ``step`` (periods of ``period`` steps, drawn in order)."""
    k = step // period
    while len(cache) <= k:
        cache[len(cache)] = draw(rng)
    return cache[k]


class ShadowedFlight:
    """The expert labelling every step beside an optional ``learner`` (see the module docstring).

    Args:
        expert: the expert's settings (an ``ExpertConfig``, its dict, or None: the defaults).
        learner: a :class:`~causalnav.tasks.rollout.Pilot` flying under the expert's shadow, or
            None (the expert alone).
        beta: with a learner, the share of control periods the expert's command is executed
            in (1: the expert always, 0: the learner always).
        hold_s: length of a control period, s.
        noise: noise on the expert's executed command (None: none).
        seed: the episode seed; the mixing and the noise draw from their own streams of it.
        avoid: also label every state with the avoid label of these settings, from the
            camera's depth of the state (``obs["depth"]``; rendered when the env's camera is
            off) and the task's target (None: no avoid label).
    """

    def __init__(self, expert: ExpertConfig | dict[str, Any] | None = None, learner: Pilot | None = None,
                 *, beta: float = 1.0, hold_s: float = 1.0, noise: NoiseConfig | None = None,
                 seed: int = 0, avoid: AvoidConfig | None = None) -> None:
        if not (isinstance(beta, int | float) and 0.0 <= beta <= 1.0):
            raise ConfigError(f"beta={beta!r}; use a share of control in [0, 1]")
        if not (isinstance(hold_s, int | float) and math.isfinite(hold_s) and hold_s > 0):
            raise ConfigError(f"hold_s={hold_s!r}; use a positive number of seconds")
        self.expert = ExpertPilot(expert)
        self.learner = learner
        self.beta, self.hold_s = float(beta), float(hold_s)
        self.noise = noise if noise is not None and noise.active else None
        self.seed = int(seed)
        self.avoid = avoid
        self.name = "expert" if learner is None else f"{learner.name}+expert"
        self.last: StepLabel | None = None
        self.counts = dict.fromkeys((*WHO, "unlabelled"), 0)

    @property
    def cfg(self) -> ExpertConfig:
        return self.expert.cfg

    @property
    def stats(self) -> dict[str, int]:
        """The expert's counters (plans, failures, ...), plus who flew how many steps when a
        learner or noise takes part."""
        if self.learner is None and self.noise is None:
            return dict(self.expert.stats)
        return {**self.expert.stats, **{f"steps_{k}": v for k, v in self.counts.items()}}

    def reset(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.expert.reset(env, obs, info)
        self._env = env
        if self.learner is not None:
            self.learner.reset(env, obs, info)
        self.rate = float(env.control_rate_hz)
        self._mix_rng = np.random.default_rng([self.seed, MIX_STREAM])
        self._noise_rng = np.random.default_rng([self.seed, NOISE_STREAM])
        self._mix: dict[int, float] = {}
        self._noise: dict[int, NDArray[np.float64]] = {}
        self.last = None
        self.counts = dict.fromkeys(self.counts, 0)

    def _period(self, seconds: float) -> int:
        return max(1, round(seconds * self.rate))

    def expert_in_control(self, step: int) -> bool:
        """Whether the rule gives the expert this step (with a learner)."""
        u = _periodic_draws(self._mix_rng, step, self._period(self.hold_s), self._mix,
                            lambda rng: float(rng.random()))
        return bool(u < self.beta)

    def noise_at(self, step: int) -> NDArray[np.float64]:
        """The velocity noise ``(3,)`` m/s added at ``step`` (zeros without noise)."""
        if self.noise is None:
            return np.zeros(3)
        sigma = self.noise.sigma
        return np.asarray(_periodic_draws(
            self._noise_rng, step, self._period(self.noise.hold_s), self._noise,
            lambda rng: np.array([*rng.normal(0.0, sigma, size=2), 0.0])))

    def _avoid(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> tuple[NDArray[np.float32], int]:
        """The avoid label of the current state, from its frame's depth and the task's target."""
        env = self._env
        task = env.task
        face = getattr(task, "face", None)
        target = np.full(3, np.nan) if face is None else np.asarray(face, np.float64)
        depth = obs.get("depth")

        def frame_depth() -> NDArray[np.float32]:  # the camera-off env observes zeros: render it
            return np.asarray(depth) if depth is not None and np.any(depth) else env.render_frame().depth

        cam_pos, cam_rot = env.camera_pose()
        size = getattr(getattr(task, "config", None), "target_size", None)
        out = avoid_label(frame_depth, env.camera.intrinsics(), cam_pos, cam_rot,
                          np.asarray(info["position"], np.float64), float(info["yaw"]), target,
                          self.avoid, target_size=size)
        return out.label, out.kind

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        step = int(info["step"])
        expert_action, abort = self.expert.command(step)
        label = expert_label(self.expert.wanted, float(info["yaw"]))
        labelled = bool(np.isfinite(label).all())
        if self.learner is None:
            if abort is not None:
                raise PilotAbort(abort)
            assert expert_action is not None
            action, who = np.asarray(expert_action, dtype=np.float64), EXPERT
        else:
            learner_action = np.asarray(self.learner.act(obs, info), dtype=np.float64)
            expert_turn = self.expert_in_control(step)
            if expert_turn and expert_action is not None:
                action, who = np.asarray(expert_action, dtype=np.float64), EXPERT
            else:
                action, who = learner_action, LEARNER
        # the acceleration limit works from the command the pilot in control chose: the
        # learner's, or the expert's own clean one (noise is a disturbance it does not command;
        # a base that held the noise would pile one step's noise onto the next)
        self.expert.executed(action)
        if self.noise is not None and who == EXPERT:
            action = action.copy()
            action[:3] += self.noise_at(step)
            who = NOISE
        avoid, kind = self._avoid(obs, info) if self.avoid is not None else (None, None)
        self.last = StepLabel(label, labelled, who, avoid, kind)
        self.counts[WHO[who]] += 1
        self.counts["unlabelled"] += int(not labelled)
        return action
