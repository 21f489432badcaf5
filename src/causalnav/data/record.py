"""Recording flights: the rollout loop plus :class:`EpisodeRecorder` is how a dataset episode is made.

:func:`fly_expert_episode` flies the expert pilot on one seeded episode through
:func:`causalnav.tasks.rollout` and returns a :class:`FlightResult` whose ``episode`` (an
:class:`~causalnav.data.schema.Episode` at the env's control rate) is set only when the task
succeeded. The same recorder can be attached to any pilot's rollout.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from causalnav.data.schema import ARRAY_NAMES, PILOT_CONFIG, PILOT_STATS, Episode
from causalnav.errors import ConfigError, unknown_name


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
    """

    def __init__(self) -> None:
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in ARRAY_NAMES}

    def on_step(self, env: Any, obs: dict[str, np.ndarray], info: dict[str, Any],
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

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded arrays, leading axis T."""
        return {k: np.stack(v) for k, v in self.rows.items()}


def episode_attrs(env: Any, env_id: str, *, weather: str, weather_intensity: float, seed: int,
                  image_size: int, pilot_config: dict[str, Any], reason: str,
                  stats: dict[str, Any]) -> dict[str, Any]:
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
    }


def make_flight_env(env_id: str, task: Any, *, weather: str = "Clear-v0", weather_intensity: float = 1.0,
                    image_size: int = 128, max_episode_steps: int | None = None) -> Any:
    """``gymnasium.make(env_id, ...)`` for one flight; ``ConfigError`` for an unknown env id."""
    import gymnasium as gym

    import causalnav.sim.registry  # noqa: F401  (registers the env ids with gymnasium)

    if env_id not in gym.registry:
        raise unknown_name("env id", env_id, [k for k in gym.registry if k.startswith("causalnav/")])
    kwargs: dict[str, Any] = {}
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = max_episode_steps
    return gym.make(env_id, weather=weather, intensity=float(weather_intensity),
                    image_size=image_size, task=task, **kwargs)


def fly_expert_episode(
    env_id: str,
    task: Any,
    seed: int,
    *,
    weather: str = "Clear-v0",
    image_size: int = 128,
    expert: Any = None,
    weather_intensity: float = 1.0,
) -> FlightResult:
    """Fly the expert on ``task`` (a registered name or a task object, copied) in a fresh
    ``gymnasium.make(env_id, weather=..., image_size=..., task=...)`` env reset with ``seed``,
    recording every step.

    Deterministic: the same arguments give the same episode, bit for bit. ``expert`` is an
    ``ExpertConfig``, its dict, or None for the defaults; ``weather_intensity`` scales the
    weather (1 = nominal). The expert's ``timeout_s`` limits the flight.
    """
    from causalnav.expert import ExpertConfig, ExpertPilot
    from causalnav.tasks import NavTask, make_task, rollout

    pilot = ExpertPilot(expert)
    cfg: ExpertConfig = pilot.cfg
    task_obj = make_task(task) if isinstance(task, str) else copy.deepcopy(task)
    if not isinstance(task_obj, NavTask):
        raise ConfigError(f"task {task!r} is not one of causalnav's tasks (causalnav.tasks)")
    from causalnav.sim.registry import CONTROL_RATE_HZ

    env = make_flight_env(env_id, task_obj, weather=weather, weather_intensity=weather_intensity,
                          image_size=image_size,
                          max_episode_steps=round(cfg.timeout_s * CONTROL_RATE_HZ))
    try:
        u = env.unwrapped
        recorder = EpisodeRecorder()
        outcome = rollout(env, pilot, seed=int(seed), observers=[recorder])
        if task_obj.failure is not None and outcome.steps == 0:  # the placement failed: no flight
            return FlightResult(None, outcome.reason, 0, {})
        stats = dict(outcome.stats, steps=outcome.steps)
        if not outcome.success:
            return FlightResult(None, outcome.reason, outcome.steps, stats)
        attrs = episode_attrs(u, env_id, weather=weather, weather_intensity=weather_intensity,
                              seed=seed, image_size=image_size, pilot_config=cfg.to_dict(),
                              reason=outcome.reason, stats=stats)
        return FlightResult(Episode(recorder.arrays(), attrs).validate(), outcome.reason,
                            outcome.steps, stats)
    finally:
        env.close()
