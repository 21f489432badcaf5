"""`frame_rng`: the random stream of one frame, from the episode seed and the step index."""

from __future__ import annotations

import numpy as np

from causalnav.errors import ConfigError

#: Sub-stream tag of the weather ("WEAT" in ASCII), so weather draws never collide with
#: other streams derived from the same episode seed.
WEATHER_STREAM = 0x57454154


def _check_index(what: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ConfigError(f"{what} must be an integer >= 0; got {value!r}")
    return int(value)


def frame_rng(episode_seed: int, step: int) -> np.random.Generator:
    """Return the generator for frame ``step`` of the episode seeded ``episode_seed``.

    ``step`` counts frames from 0 (the observation returned by ``reset``), so frame ``i`` of a
    recorded episode can be re-rendered under any weather, in any order, with the same result.
    """
    seed = _check_index("episode_seed", episode_seed)
    index = _check_index("step", step)
    return np.random.default_rng([seed, WEATHER_STREAM, index])
