"""Dusk: dim warm light, a dusk sky gradient, low-light sensor noise."""

from __future__ import annotations

import numpy as np

from causalnav.weather import Dusk, frame_rng, make_weather


def test_dusk_is_darker_and_warmer(scene) -> None:
    out = make_weather("dusk").apply(scene.rgb, scene.depth, frame_rng(0, 0)).astype(np.float64)
    ground = ~scene.sky
    clear = scene.rgb.astype(np.float64)
    assert scene.luminance(out)[ground].mean() < 0.7 * scene.luminance(clear)[ground].mean()
    warm = out[ground][:, 0].mean() / out[ground][:, 2].mean()
    assert warm > 1.2 * clear[ground][:, 0].mean() / clear[ground][:, 2].mean()


def test_sky_turns_from_violet_zenith_to_orange_horizon(scene) -> None:
    dusk = Dusk(read_noise=0.0, shot_noise=0.0, sky_blend=1.0)
    out = dusk.apply(scene.rgb, scene.depth, frame_rng(0, 0)).astype(np.float64)
    top = out[0][scene.sky[0]].mean(axis=0)
    np.testing.assert_allclose(top, dusk.sky_zenith, atol=2)
    rows = np.nonzero(scene.sky.any(axis=1))[0]
    low = out[rows[-1]][scene.sky[rows[-1]]].mean(axis=0)
    assert low[0] > low[2] + 40 and top[2] > top[0]


def test_light_table_is_a_monotone_dimming() -> None:
    lut = Dusk().light_lut()
    assert lut.shape == (3, 256)
    assert (np.diff(lut, axis=1) >= 0).all()
    assert (lut[:, 1:] < np.arange(1, 256)).all()
    assert (lut[0] >= lut[2]).all()  # red kept more than blue


def test_noise_depends_on_the_frame_stream() -> None:
    rgb = np.full((32, 32, 3), 128, np.uint8)
    depth = np.full((32, 32), 10.0, np.float32)
    a = make_weather("dusk").apply(rgb, depth, frame_rng(0, 0))
    b = make_weather("dusk").apply(rgb, depth, frame_rng(0, 1))
    quiet = Dusk(read_noise=0.0, shot_noise=0.0).apply(rgb, depth, frame_rng(0, 0))
    assert (a != b).mean() > 0.3
    assert np.unique(quiet).size == 3  # one value per channel: no noise
