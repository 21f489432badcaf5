"""Fog: contrast falls with depth as Koschmieder's law says; sky turns to airlight."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.weather import Fog, frame_rng, make_weather


def test_fog_reduces_contrast_more_with_depth(scene) -> None:
    out = make_weather("fog").apply(scene.rgb, scene.depth, frame_rng(0, 0))
    near, mid, far = (scene.retained(out, b) for b in ("near", "mid", "far"))
    assert near > mid > far
    assert near > 0.6 and far < 0.15


def test_retained_contrast_follows_koschmieder(scene) -> None:
    fog = make_weather("fog")
    out = fog.apply(scene.rgb, scene.depth, frame_rng(0, 0))
    for box in ("near", "mid"):
        d = float(np.median(scene.depth[scene.masks[box]]))
        assert scene.retained(out, box) == pytest.approx(np.exp(-fog.beta * d), abs=0.06)


def test_visibility_means_two_percent_contrast() -> None:
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[::2] = 250
    depth = np.full((4, 4), 60.0, np.float32)
    out = Fog(visibility_m=60.0, airlight=(0.0, 0.0, 0.0)).apply(rgb, depth, frame_rng(0, 0))
    assert out[0, 0, 0] == round(250 * 0.02) and out[1, 0, 0] == 0


def test_intensity_scales_beta(scene) -> None:
    light = make_weather("fog", 0.5).apply(scene.rgb, scene.depth, frame_rng(0, 0))
    dense = make_weather("fog", 2.0).apply(scene.rgb, scene.depth, frame_rng(0, 0))
    assert scene.retained(light, "mid") > scene.retained(dense, "mid")
    assert make_weather("fog", 2.0).beta == pytest.approx(4 * make_weather("fog", 0.5).beta)


def test_sky_and_infinite_depth_become_airlight(scene) -> None:
    fog = make_weather("fog")
    out = fog.apply(scene.rgb, scene.depth, frame_rng(0, 0))
    np.testing.assert_array_equal(
        out[scene.sky], np.broadcast_to(fog.airlight, out[scene.sky].shape)
    )
    depth = np.full((2, 2), np.inf, np.float32)
    np.testing.assert_array_equal(
        fog.apply(np.zeros((2, 2, 3), np.uint8), depth, frame_rng(0, 0)),
        np.full((2, 2, 3), [190, 190, 195]),
    )


def test_zero_depth_is_untouched() -> None:
    rgb = np.random.default_rng(0).integers(0, 256, (8, 8, 3), dtype=np.uint8)
    out = make_weather("fog", 5.0).apply(rgb, np.zeros((8, 8), np.float32), frame_rng(0, 0))
    np.testing.assert_array_equal(out, rgb)


def test_fog_uses_no_randomness(scene) -> None:
    a = make_weather("fog").apply(scene.rgb, scene.depth, frame_rng(0, 0))
    b = make_weather("fog").apply(scene.rgb, scene.depth, frame_rng(9, 99))
    np.testing.assert_array_equal(a, b)
