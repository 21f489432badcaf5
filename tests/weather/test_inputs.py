"""Bad frames and streams: clear `ConfigError`s that say what is expected."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.weather import WEATHER_NAMES, frame_rng, make_weather

RGB = np.zeros((8, 8, 3), np.uint8)
DEPTH = np.ones((8, 8), np.float32)


@pytest.mark.parametrize("name", sorted(WEATHER_NAMES))
@pytest.mark.parametrize(
    ("rgb", "depth", "message"),
    [
        (RGB.astype(np.float32), DEPTH, "dtype uint8.*got dtype float32"),
        (RGB[..., 0], DEPTH, r"shape \(H, W, 3\).*got shape \(8, 8\)"),
        (np.zeros((8, 8, 4), np.uint8), DEPTH, r"got shape \(8, 8, 4\)"),
        (np.zeros((3, 8, 8), np.uint8), DEPTH, r"got shape \(3, 8, 8\)"),
        (RGB.tolist(), DEPTH, "numpy uint8 array.*got list"),
        (RGB, DEPTH[:4], r"image's shape \(H, W\) = \(8, 8\); got shape \(4, 8\)"),
        (RGB, DEPTH.astype(np.int32), "depth must be a float32 array.*int32"),
        (RGB, None, "depth must be a float32 array.*NoneType"),
    ],
)
def test_bad_frame_raises_config_error(name: str, rgb: object, depth: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        make_weather(name).apply(rgb, depth, frame_rng(0, 0))  # type: ignore[arg-type]


def test_bad_rng_says_how_to_get_one() -> None:
    with pytest.raises(ConfigError, match=r"frame_rng\(episode_seed, step\).*got int"):
        make_weather("fog").apply(RGB, DEPTH, 3)  # type: ignore[arg-type]


def test_checks_apply_even_at_intensity_zero() -> None:
    with pytest.raises(ConfigError, match="depth"):
        make_weather("fog", 0.0).apply(RGB, DEPTH[:, :2], frame_rng(0, 0))


@pytest.mark.parametrize(("seed", "step"), [(-1, 0), (0, -3), (1.5, 0), (True, 0), ("3", 1)])
def test_frame_rng_rejects_bad_indices(seed: object, step: object) -> None:
    with pytest.raises(ConfigError, match="must be an integer >= 0"):
        frame_rng(seed, step)  # type: ignore[arg-type]


def test_frame_rng_streams() -> None:
    a = frame_rng(5, 2).random(4)
    np.testing.assert_array_equal(a, frame_rng(np.int64(5), np.uint32(2)).random(4))
    assert not np.array_equal(a, frame_rng(5, 3).random(4))
    assert not np.array_equal(a, frame_rng(6, 2).random(4))
    # not the plain stream of the seed, so weather draws never alias other users of the seed
    assert not np.array_equal(a, np.random.default_rng([5, 2]).random(4))
