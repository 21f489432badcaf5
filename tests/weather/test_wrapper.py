"""WeatherWrapper on a tiny real Gymnasium env: deterministic per reset seed, depth untouched."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from causalnav.errors import ConfigError
from causalnav.weather import WeatherWrapper, frame_rng, make_weather

SIZE = 16


class TinyCameraEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """A camera env in the shape of causalnav's: image uint8 (H, W, 3), depth metres, state (13,).

    Each frame is drawn from the env's own ``np_random``, so frames depend on the reset seed.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self) -> None:
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8),
                "depth": spaces.Box(0.0, np.inf, (SIZE, SIZE), np.float32),
                "state": spaces.Box(-np.inf, np.inf, (13,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self._t = 0

    def _obs(self) -> dict[str, np.ndarray]:
        depth = self.np_random.uniform(1.0, 60.0, (SIZE, SIZE)).astype(np.float32)
        depth[:3] = np.inf  # sky rows
        return {
            "image": self.np_random.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8),
            "depth": depth,
            "state": np.full(13, self._t, np.float32),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self._t = 0
        return self._obs(), {"step": 0}

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._t += 1
        return self._obs(), 0.0, self._t >= 8, False, {"step": self._t}


def rollout(env: gym.Env, seed: int | None, steps: int = 4) -> list[dict[str, np.ndarray]]:
    obs, _ = env.reset(seed=seed)
    frames = [obs]
    for _ in range(steps):
        obs, *_ = env.step(np.zeros(4, np.float32))
        frames.append(obs)
    return frames


def test_frames_are_the_weather_of_the_raw_frames_with_the_step_stream() -> None:
    weather = make_weather("heavy-rain")
    raw = rollout(TinyCameraEnv(), seed=21)
    wrapped = rollout(WeatherWrapper(TinyCameraEnv(), weather), seed=21)
    for i, (r, w) in enumerate(zip(raw, wrapped, strict=True)):
        np.testing.assert_array_equal(
            w["image"], weather.apply(r["image"], r["depth"], frame_rng(21, i))
        )
        np.testing.assert_array_equal(w["depth"], r["depth"])
        np.testing.assert_array_equal(w["state"], r["state"])


def test_deterministic_per_reset_seed() -> None:
    a = rollout(WeatherWrapper(TinyCameraEnv(), "heavy-rain"), seed=5)
    b = rollout(WeatherWrapper(TinyCameraEnv(), "heavy-rain"), seed=5)
    c = rollout(WeatherWrapper(TinyCameraEnv(), "heavy-rain"), seed=6)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x["image"], y["image"])
    assert any((x["image"] != z["image"]).any() for x, z in zip(a, c, strict=True))


def test_same_raw_frames_different_seeds_give_different_rain() -> None:
    class FixedFrames(TinyCameraEnv):  # frames that do not depend on the seed
        def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
            return super().reset(seed=0, options=options)

    a, _ = WeatherWrapper(FixedFrames(), "heavy-rain").reset(seed=1)
    b, _ = WeatherWrapper(FixedFrames(), "heavy-rain").reset(seed=2)
    np.testing.assert_array_equal(a["depth"], b["depth"])
    assert (a["image"] != b["image"]).any()


def test_info_records_the_weather_and_the_frame_index() -> None:
    env = WeatherWrapper(TinyCameraEnv(), make_weather("fog", 0.5))
    _, info = env.reset(seed=3)
    assert info["weather"] == {"name": "Fog-v0", "intensity": 0.5, "episode_seed": 3, "step": 0}
    assert info["step"] == 0  # the env's own info is kept
    for i in range(1, 3):
        *_, info = env.step(np.zeros(4, np.float32))
        assert info["weather"]["step"] == i and info["step"] == i
    assert env.episode_seed == 3


def test_unseeded_resets_continue_deterministically() -> None:
    def seeds() -> list[int]:
        env = WeatherWrapper(TinyCameraEnv(), "light-rain")
        out = [env.reset(seed=9)[1]["weather"]["episode_seed"]]
        out += [env.reset()[1]["weather"]["episode_seed"] for _ in range(3)]
        return out

    first, second = seeds(), seeds()
    assert first == second and first[0] == 9 and len(set(first)) == 4


def test_raw_observation_is_not_modified() -> None:
    env = TinyCameraEnv()
    wrapper = WeatherWrapper(env, "snow")
    wrapper.reset(seed=0)
    raw = env._obs()
    before = {k: v.copy() for k, v in raw.items()}
    out = wrapper.observation(raw)
    for k in raw:
        np.testing.assert_array_equal(raw[k], before[k])
    assert out["depth"] is raw["depth"] and out["image"] is not raw["image"]


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped version")
@pytest.mark.filterwarnings("ignore:.*observation space m.* value is .*infinity")
def test_passes_gymnasium_env_checker() -> None:
    check_env(WeatherWrapper(TinyCameraEnv(), "heavy-rain"), skip_render_check=True)


def test_errors() -> None:
    with pytest.raises(ConfigError, match="unknown weather 'acid-rain'"):
        WeatherWrapper(TinyCameraEnv(), "acid-rain")
    with pytest.raises(ConfigError, match=r"Dict with 'image'.*'depth'"):
        WeatherWrapper(gym.make("CartPole-v1"), "fog")
    with pytest.raises(ConfigError, match="must be a Weather"):
        WeatherWrapper(TinyCameraEnv(), 3)  # type: ignore[arg-type]
    with pytest.raises(gym.error.ResetNeeded):
        WeatherWrapper(TinyCameraEnv(), "fog").step(np.zeros(4, np.float32))
    with pytest.raises(ConfigError, match="seed must be an integer >= 0"):
        WeatherWrapper(TinyCameraEnv(), "fog").reset(seed=-1)
