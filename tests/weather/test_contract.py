"""Contract tests every registered weather passes, on a real MuJoCo frame."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.weather import (
    WEATHER_NAMES,
    frame_rng,
    make_weather,
    weather_from_dict,
)

ALL = sorted(WEATHER_NAMES)
PERTURBING = [n for n in ALL if n != "Clear-v0"]


@pytest.mark.parametrize("name", ALL)
def test_intensity_zero_is_identity(scene, name: str) -> None:
    out = make_weather(name, intensity=0.0).apply(scene.rgb, scene.depth, frame_rng(1, 0))
    np.testing.assert_array_equal(out, scene.rgb)
    assert out is not scene.rgb and out.flags.writeable


@pytest.mark.parametrize("name", PERTURBING)
def test_intensity_one_changes_the_image(scene, name: str) -> None:
    out = make_weather(name).apply(scene.rgb, scene.depth, frame_rng(1, 0))
    diff = np.abs(out.astype(np.int16) - scene.rgb.astype(np.int16)).max(axis=2)
    changed = (diff > 8).mean()  # blur changes only edges; the others change nearly everything
    assert changed > 0.03, f"{name} barely changes the image ({changed:.1%} of pixels by > 8)"


def test_clear_is_identity_at_any_intensity(scene) -> None:
    for intensity in (0.0, 1.0, 3.0):
        out = make_weather("clear", intensity).apply(scene.rgb, scene.depth, frame_rng(0, 0))
        np.testing.assert_array_equal(out, scene.rgb)


@pytest.mark.parametrize("name", ALL)
def test_inputs_untouched_and_output_is_new_uint8(scene, name: str) -> None:
    rgb, depth = scene.rgb.copy(), scene.depth.copy()  # writable copies: a write would show
    out = make_weather(name).apply(rgb, depth, frame_rng(3, 7))
    np.testing.assert_array_equal(rgb, scene.rgb)
    np.testing.assert_array_equal(depth, scene.depth)
    assert out.dtype == np.uint8 and out.shape == rgb.shape
    assert not np.shares_memory(out, rgb)


@pytest.mark.parametrize("name", ALL)
def test_same_seed_and_step_give_identical_frames(scene, name: str) -> None:
    weather = make_weather(name)
    a = weather.apply(scene.rgb, scene.depth, frame_rng(11, 5))
    # other frames in between, in any order, do not change frame 5
    weather.apply(scene.rgb, scene.depth, frame_rng(11, 9))
    b = weather.apply(scene.rgb, scene.depth, frame_rng(11, 5))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", PERTURBING)
def test_stronger_intensity_changes_more(scene, name: str) -> None:
    weather_lo, weather_hi = make_weather(name, 0.3), make_weather(name, 1.0)
    ref = scene.rgb.astype(np.float32)
    lo = np.abs(weather_lo.apply(scene.rgb, scene.depth, frame_rng(2, 1)) - ref).mean()
    hi = np.abs(weather_hi.apply(scene.rgb, scene.depth, frame_rng(2, 1)) - ref).mean()
    assert hi > lo > 0


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("shape", [(32, 32), (40, 72), (1, 1)])
def test_any_image_size_and_unbounded_depth(name: str, shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 80.0, shape).astype(np.float32)
    depth.flat[0] = np.inf  # sky
    if depth.size > 2:
        depth.flat[1], depth.flat[2] = np.nan, 1e30
    out = make_weather(name).apply(rgb, depth, frame_rng(0, 0))
    assert out.shape == rgb.shape and out.dtype == np.uint8


@pytest.mark.parametrize("name", ALL)
def test_to_dict_round_trip(name: str) -> None:
    import json

    weather = make_weather(name, intensity=0.7)
    d = json.loads(json.dumps(weather.to_dict()))
    assert d["name"] == name and d["intensity"] == 0.7
    assert weather_from_dict(d) == weather


@pytest.mark.parametrize("name", PERTURBING)
def test_float64_depth_gives_the_same_frame(scene, name: str) -> None:
    weather = make_weather(name)
    a = weather.apply(scene.rgb, scene.depth, frame_rng(4, 4))
    b = weather.apply(scene.rgb, scene.depth.astype(np.float64), frame_rng(4, 4))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ALL)
def test_views_give_the_same_frame_as_contiguous_copies(scene, name: str) -> None:
    rgb_view, depth_view = scene.rgb[::-1, ::-1], scene.depth[::-1, ::-1]  # negative strides
    weather = make_weather(name)
    a = weather.apply(rgb_view, depth_view, frame_rng(8, 1))
    b = weather.apply(rgb_view.copy(), depth_view.copy(), frame_rng(8, 1))
    np.testing.assert_array_equal(a, b)
