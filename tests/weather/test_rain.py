"""Rain: seeded streaks that change every frame, hide behind near scenery, and spare the scene."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.weather import HeavyRain, LightRain, frame_rng, make_weather


def test_different_step_gives_different_rain(scene) -> None:
    rain = make_weather("heavy-rain")
    a = rain.apply(scene.rgb, scene.depth, frame_rng(3, 0))
    b = rain.apply(scene.rgb, scene.depth, frame_rng(3, 1))
    c = rain.apply(scene.rgb, scene.depth, frame_rng(4, 0))
    assert (a != b).any(axis=2).mean() > 0.05
    assert (a != c).any(axis=2).mean() > 0.05
    np.testing.assert_array_equal(a, rain.apply(scene.rgb, scene.depth, frame_rng(3, 0)))


def test_heavy_rain_has_more_streaks_than_light() -> None:
    depth = np.full((64, 64), 100.0, np.float32)
    light = np.mean([LightRain().streak_layer(depth, frame_rng(0, i)).mean() for i in range(5)])
    heavy = np.mean([HeavyRain().streak_layer(depth, frame_rng(0, i)).mean() for i in range(5)])
    assert heavy > 2.5 * light > 0


def test_streaks_are_elongated_downward() -> None:
    layer = HeavyRain().streak_layer(np.full((128, 128), 100.0, np.float32), frame_rng(1, 0))
    centred = layer - layer.mean()

    def corr(a: np.ndarray, b: np.ndarray) -> float:
        return float((a * b).mean() / (centred**2).mean())

    vertical = corr(centred[2:, :], centred[:-2, :])  # streaks are 2 px wide at 128 px
    horizontal = corr(centred[:, 2:], centred[:, :-2])
    assert vertical > 0.4 > 0.1 > horizontal


def test_streak_coverage_does_not_depend_on_resolution() -> None:
    def coverage(size: int) -> float:
        depth = np.full((size, size), 100.0, np.float32)
        return float(
            np.mean([HeavyRain().streak_layer(depth, frame_rng(2, i)).mean() for i in range(4)])
        )

    small, large = coverage(64), coverage(256)
    assert 0.6 < small / large < 1.6


def test_streaks_hide_behind_scenery_nearer_than_the_drops(scene) -> None:
    rgb = scene.rgb
    wall = np.full(scene.depth.shape, 0.25, np.float32)  # nearer than every drop (0.3 m+)
    with_streaks = LightRain().apply(rgb, wall, frame_rng(5, 5))
    without = LightRain(streaks=0.0).apply(rgb, wall, frame_rng(5, 5))
    np.testing.assert_array_equal(with_streaks, without)
    far = np.full(scene.depth.shape, 0.25, np.float32)
    far[:, 32:] = 50.0  # right half open: streaks only there
    layer = LightRain().streak_layer(far, frame_rng(5, 5))
    assert layer[:, :31].max() == 0 and layer[:, 33:].sum() > 0


def test_heavy_rain_does_not_obliterate_the_scene(scene) -> None:
    out = make_weather("heavy-rain").apply(scene.rgb, scene.depth, frame_rng(0, 3))
    corr = np.corrcoef(scene.luminance(out).ravel(), scene.luminance(scene.rgb).ravel())[0, 1]
    assert corr > 0.5
    assert scene.retained(out, "near") > 0.4


def test_lens_drops_blur_where_they_sit(scene) -> None:
    rgb, depth = scene.rgb, scene.depth
    with_drops = HeavyRain(lens_drops=30.0).apply(rgb, depth, frame_rng(0, 0))
    without = HeavyRain(lens_drops=0.0).apply(rgb, depth, frame_rng(0, 0))
    assert (with_drops != without).any(axis=2).mean() > 0.05


@pytest.mark.parametrize("name", ["light-rain", "heavy-rain"])
def test_rain_darkens_no_more_than_overcast(scene, name: str) -> None:
    out = make_weather(name).apply(scene.rgb, scene.depth, frame_rng(0, 0))
    assert 0.6 < scene.luminance(out).mean() / scene.luminance(scene.rgb).mean() < 1.3
