"""Gymnasium ids of the causalnav envs; `import causalnav` registers them.

``gymnasium.make("causalnav/Forest-v0", weather="Clear-v0", image_size=128, task=None)`` gives
`TimeLimit(600 steps = 30 s)` around `WeatherWrapper` around `CausalNavEnv(world="forest")`.
Importing this module imports gymnasium but neither mujoco nor the env (entry points are strings).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

#: The control (and recording) rate of every causalnav env, Hz: one ``env.step`` is 50 ms.
CONTROL_RATE_HZ = 20
#: Episode length of the registered envs: 30 s (the authors' configs) = 600 control steps.
MAX_EPISODE_STEPS = 30 * CONTROL_RATE_HZ
#: Registered env id -> world kind.
ENV_WORLDS: dict[str, str] = {
    "causalnav/Forest-v0": "forest",
    "causalnav/Neighborhood-v0": "neighborhood",
}
ENV_IDS: tuple[str, ...] = tuple(ENV_WORLDS)


def make_env(world: str, weather: Any = "Clear-v0", intensity: float = 1.0, **kwargs: Any) -> gym.Env:
    """`CausalNavEnv(world, **kwargs)` wrapped in `WeatherWrapper(make_weather(weather, intensity))`.

    `weather` is a registered weather id or alias, or a `Weather` object (then `intensity` is unused).
    """
    from causalnav.sim.env import CausalNavEnv
    from causalnav.weather import make_weather
    from causalnav.weather.wrapper import WeatherWrapper

    weather_obj = make_weather(weather, intensity) if isinstance(weather, str) else weather
    env = CausalNavEnv(world=world, **kwargs)
    return WeatherWrapper(env, weather_obj)


def make_forest(**kwargs: Any) -> gym.Env:
    """Entry point of ``causalnav/Forest-v0``."""
    return make_env("forest", **kwargs)


def make_neighborhood(**kwargs: Any) -> gym.Env:
    """Entry point of ``causalnav/Neighborhood-v0``."""
    return make_env("neighborhood", **kwargs)


def register_envs() -> None:
    """Register the causalnav ids with gymnasium (idempotent)."""
    for env_id, entry in (("causalnav/Forest-v0", "make_forest"), ("causalnav/Neighborhood-v0", "make_neighborhood")):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"causalnav.sim.registry:{entry}",
                         max_episode_steps=MAX_EPISODE_STEPS)


register_envs()
