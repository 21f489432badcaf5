"""`WeatherWrapper`: apply a weather to ``obs["image"]`` of a Gymnasium env, seeded per episode."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from causalnav.errors import ConfigError
from causalnav.weather.base import Weather
from causalnav.weather.registry import make_weather
from causalnav.weather.rng import frame_rng


def _next_episode_seed(base_seed: int, episode: int) -> int:
    """Seed of the ``episode``-th unseeded reset after a reset seeded ``base_seed``."""
    return int(np.random.SeedSequence([base_seed, episode]).generate_state(1, np.uint64)[0] >> 1)


class WeatherWrapper(gym.ObservationWrapper[dict[str, Any], Any, dict[str, Any]]):
    """Replace ``obs["image"]`` (uint8 (H, W, 3)) by the weather applied with ``obs["depth"]`` (metres).

    Frame ``i`` of an episode (``i = 0`` for the observation of ``reset``) uses
    ``frame_rng(episode_seed, i)``, where ``episode_seed`` is the env's own ``info["episode_seed"]``
    when it reports one (the causalnav envs do), else the seed given to ``reset``; then a reset
    without a seed continues deterministically from the last seeded reset (or from fresh entropy
    if there never was one). Depth, state and every other key pass through unchanged.
    ``info["weather"]`` holds ``name``, ``intensity``, ``episode_seed`` and ``step``.

    Args:
        env: an env whose observations are dicts with ``"image"`` and ``"depth"``.
        weather: a `Weather`, or a registered id/alias for `make_weather`.
    """

    def __init__(self, env: gym.Env[dict[str, Any], Any], weather: Weather | str) -> None:
        super().__init__(env)
        if isinstance(weather, str):
            weather = make_weather(weather)
        if not isinstance(weather, Weather):
            raise ConfigError(
                f"weather must be a Weather or a registered name; got {type(weather).__name__}"
            )
        space = env.observation_space
        if not isinstance(space, gym.spaces.Dict) or not {"image", "depth"} <= set(space.spaces):
            raise ConfigError(
                "WeatherWrapper needs an env whose observation space is a Dict with 'image' "
                f"(uint8 (H, W, 3)) and 'depth' (float32 (H, W) metres); got {space}"
            )
        self.weather = weather
        self._base_seed: int | None = None
        self._unseeded_resets = 0
        self._episode_seed: int | None = None
        self._step = 0

    @property
    def episode_seed(self) -> int | None:
        """Seed of the current episode's weather stream (None before the first reset)."""
        return self._episode_seed

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Reset the env, start the episode's weather stream, and return the first frame."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ConfigError(f"seed must be an integer >= 0 or None; got {seed!r}")
            self._base_seed, self._unseeded_resets = int(seed), 0
            episode_seed = int(seed)
        else:
            if self._base_seed is None:
                self._base_seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> 1)
            self._unseeded_resets += 1
            episode_seed = _next_episode_seed(self._base_seed, self._unseeded_resets)
        obs, info = self.env.reset(seed=seed, options=options)
        if info.get("episode_seed") is not None:  # an env that draws its own episode seed leads
            episode_seed = int(info["episode_seed"])
        self._episode_seed, self._step = episode_seed, 0
        return self.observation(obs), {**info, "weather": self._info()}

    def step(self, action: Any) -> tuple[dict[str, Any], SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env and return the next frame under the weather."""
        if self._episode_seed is None:
            raise gym.error.ResetNeeded("call reset() before step() on a WeatherWrapper")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._step += 1
        return (
            self.observation(obs),
            reward,
            terminated,
            truncated,
            {**info, "weather": self._info()},
        )

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        """A new obs dict with ``image`` replaced; the input dict and arrays are not modified."""
        if self._episode_seed is None:
            raise gym.error.ResetNeeded("call reset() before using a WeatherWrapper")
        rng = frame_rng(self._episode_seed, self._step)
        image = self.weather.apply(observation["image"], observation["depth"], rng)
        return {**observation, "image": image}

    def _info(self) -> dict[str, Any]:
        return {
            "name": self.weather.name,
            "intensity": self.weather.intensity,
            "episode_seed": self._episode_seed,
            "step": self._step,
        }
