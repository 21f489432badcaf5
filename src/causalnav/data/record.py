"""Recording flights: the rollout loop plus :class:`EpisodeRecorder` is how a dataset episode is made.

:func:`record_flight` flies a :class:`~causalnav.expert.shadow.ShadowedFlight` (the expert alone,
with noise, or beside a learner) on one seeded episode of an env through the episode engine
(:func:`causalnav.tasks.engine.fly_episode`) and returns a :class:`FlightResult` whose
``episode`` (an :class:`~causalnav.data.schema.Episode` at the env's control rate, with the
expert's labels) is set when the task succeeded, or for any flown episode with ``keep="any"``
(DAgger keeps the learner's crashes up to the crash). :func:`record_expert_flight` is the
expert's collection flight; :func:`fly_expert_episode` flies it in a fresh env. The same
recorder can be attached to any pilot's flight (without a labeller: no label arrays).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from causalnav.data.schema import (
    BASE_ARRAYS,
    FLOWN_BY,
    LABEL,
    LABEL_ARRAYS,
    LABELLED,
    PILOT_CONFIG,
    PILOT_STATS,
    SHADOW,
    Episode,
)
from causalnav.errors import ConfigError

if TYPE_CHECKING:
    import gymnasium as gym

    from causalnav.expert import ExpertConfig, NoiseConfig, ShadowedFlight
    from causalnav.sim.contract import FlightEnv
    from causalnav.tasks.protocol import Task


@dataclass
class FlightResult:
    """One recorded attempt: ``episode`` is None unless ``reason == "ok"``; ``steps`` control
    steps were flown; ``stats`` holds the pilot's counters (and ``steps``)."""

    episode: Episode | None
    reason: str
    steps: int
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def kept(self) -> bool:
        return self.episode is not None


class EpisodeRecorder:
    """A rollout observer: one record per control step of what the pilot saw and commanded.

    ``on_step`` is called before the action is applied, so record ``i`` holds the image, pose and
    simulator state the pilot acted on and the command it gave (see :mod:`causalnav.data.schema`).
    With a ``labeller`` (a :class:`~causalnav.expert.shadow.ShadowedFlight`, the pilot flying),
    each record also gets the step's expert label, who flew and whether it is labelled.
    """

    def __init__(self, labeller: ShadowedFlight | None = None) -> None:
        self.labeller = labeller
        names = BASE_ARRAYS + (LABEL_ARRAYS if labeller is not None else ())
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in names}

    def on_step(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any],
                action: np.ndarray) -> None:
        r = self.rows
        task = env.task
        state = env.sim_state()
        face = task.face if getattr(task, "face", None) is not None else np.full(3, np.nan)
        r["image"].append(np.asarray(obs["image"], dtype=np.uint8).copy())
        r["position"].append(np.asarray(info["position"], dtype=np.float64))
        r["quaternion"].append(np.asarray(info["quaternion"], dtype=np.float64))
        r["velocity"].append(np.asarray(info["velocity"], dtype=np.float64))
        r["command"].append(np.asarray(action, dtype=np.float32))
        r["target"].append(np.asarray(face, dtype=np.float64).copy())
        r["markers"].append(np.asarray(env.marker_positions(), dtype=np.float64))
        r["phase"].append(np.int16(getattr(task, "phase", 0)))
        r["collision"].append(np.bool_(info["collision"]))
        for key in ("qpos", "qvel", "mocap_pos"):
            r[key].append(np.asarray(state[key], dtype=np.float64))
        if self.labeller is not None:
            step = self.labeller.last
            assert step is not None, "the labeller must be the pilot that flew this step"
            r[LABEL].append(np.asarray(step.label, dtype=np.float32))
            r[FLOWN_BY].append(np.int8(step.flown_by))
            r[LABELLED].append(np.bool_(step.labelled))

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded arrays, leading axis T."""
        return {k: np.stack(v) for k, v in self.rows.items()}


def episode_attrs(env: FlightEnv, env_id: str, *, weather: str, weather_intensity: float, seed: int,
                  image_size: int, pilot_config: dict[str, Any], reason: str,
                  stats: dict[str, Any], shadow: dict[str, Any] | None = None) -> dict[str, Any]:
    """The attributes every recorded episode carries (env, world, task, weather, seeds, camera,
    control rate, the pilot's settings, code version)."""
    import causalnav

    task = env.task
    return {
        "env_id": env_id,
        "task": task.name,
        "weather": weather,
        "weather_intensity": float(weather_intensity),
        "episode_seed": int(seed),
        "world_seed": None if env.world_seed is None else int(env.world_seed),  # None: no procedural world
        "world": env.world_info(),
        "image_size": int(image_size),
        "control_rate_hz": float(env.control_rate_hz),
        "task_config": task.to_dict()["config"],
        PILOT_CONFIG: pilot_config,
        "camera": env.camera_settings(),
        "code_version": causalnav.code_version(),
        "reason": reason,
        PILOT_STATS: stats,
        **({} if shadow is None else {SHADOW: shadow}),
    }


def expert_steps(expert: ExpertConfig) -> int:
    """Control steps of an expert flight: its ``timeout_s`` at the control rate."""
    from causalnav.sim.contract import CONTROL_RATE_HZ

    return round(expert.timeout_s * CONTROL_RATE_HZ)


def shadow_attrs(pilot: ShadowedFlight) -> dict[str, Any] | None:
    """What an episode stores of a shadowed flight's rule (None for the bare expert: its
    episodes keep the attributes they had)."""
    if pilot.learner is None and pilot.noise is None:
        return None
    return {"learner": None if pilot.learner is None else pilot.learner.name,
            "beta": pilot.beta if pilot.learner is not None else 1.0,
            "hold_s": pilot.hold_s, "noise": None if pilot.noise is None else pilot.noise.to_dict()}


def record_flight(env: gym.Env[dict[str, Any], Any], env_id: str, seed: int, pilot: ShadowedFlight, *,
                  weather: str = "Clear-v0", image_size: int = 128, weather_intensity: float = 1.0,
                  keep: str = "success", max_steps: int | None = None) -> FlightResult:
    """Fly ``pilot`` on ``env`` (made with ``env_id``, its task, weather and image size; reused
    across episodes) reset with ``seed``, recording every step with its expert label
    (:func:`causalnav.tasks.engine.fly_episode` with an :class:`EpisodeRecorder`).

    ``keep="success"``: the episode only when the task succeeded; ``"any"``: every flown
    episode of at least one record (a crash is kept up to the crash)."""
    from causalnav.tasks.engine import fly_episode

    if keep not in ("success", "any"):
        raise ConfigError(f"keep={keep!r}; use 'success' or 'any'")
    flight = fly_episode(env, pilot, int(seed), observers=[EpisodeRecorder(pilot)], max_steps=max_steps)
    outcome, (recorder,) = flight.outcome, flight.observers
    if not flight.placed:  # the placement failed: no flight
        return FlightResult(None, outcome.reason, 0, {})
    stats = dict(outcome.stats, steps=outcome.steps)
    if not (outcome.success or (keep == "any" and outcome.steps > 0)):
        return FlightResult(None, outcome.reason, outcome.steps, stats)
    attrs = episode_attrs(env.unwrapped, env_id, weather=weather, weather_intensity=weather_intensity,
                          seed=seed, image_size=image_size, pilot_config=pilot.cfg.to_dict(),
                          reason=outcome.reason, stats=stats, shadow=shadow_attrs(pilot))
    return FlightResult(Episode(recorder.arrays(), attrs).validate(), outcome.reason, outcome.steps, stats)


def record_expert_flight(env: gym.Env[dict[str, Any], Any], env_id: str, seed: int, *,
                         expert: ExpertConfig, weather: str = "Clear-v0",
                         image_size: int = 128, weather_intensity: float = 1.0,
                         noise: NoiseConfig | None = None) -> FlightResult:
    """Fly a fresh expert with ``expert`` settings (and ``noise`` on its executed command) on
    ``env`` reset with ``seed``, recording every step; the episode only when it succeeded
    (:func:`record_flight`)."""
    from causalnav.expert import ShadowedFlight

    pilot = ShadowedFlight(expert, noise=noise, seed=int(seed))
    return record_flight(env, env_id, seed, pilot, weather=weather, image_size=image_size,
                         weather_intensity=weather_intensity)


def fly_expert_episode(
    env_id: str,
    task: str | Task,
    seed: int,
    *,
    weather: str = "Clear-v0",
    image_size: int = 128,
    expert: ExpertConfig | dict[str, Any] | None = None,
    weather_intensity: float = 1.0,
    noise: NoiseConfig | None = None,
) -> FlightResult:
    """Fly the expert on ``task`` (a registered name or a task object, copied) in a fresh
    ``make_env(env_id, task=..., weather=..., image_size=...)`` env reset with ``seed``,
    recording every step (:func:`record_expert_flight`).

    Deterministic: the same arguments give the same episode, bit for bit, whether the env is
    fresh (here) or reused (collection). ``expert`` is an ``ExpertConfig``, its dict, or None for
    the defaults; ``weather_intensity`` scales the weather (1 = nominal). The expert's
    ``timeout_s`` limits the flight.
    """
    from causalnav.expert import ExpertPilot
    from causalnav.sim import make_env
    from causalnav.tasks import NavTask, make_task

    cfg = ExpertPilot(expert).cfg
    task_obj = make_task(task) if isinstance(task, str) else copy.deepcopy(task)
    if not isinstance(task_obj, NavTask):
        raise ConfigError(f"task {task!r} is not one of causalnav's tasks (causalnav.tasks)")
    env = make_env(env_id, task=task_obj, weather=weather, intensity=weather_intensity,
                   image_size=image_size, max_steps=expert_steps(cfg))
    try:
        return record_expert_flight(env, env_id, seed, expert=cfg, weather=weather,
                                    image_size=image_size, weather_intensity=weather_intensity,
                                    noise=noise)
    finally:
        env.close()
