"""Snow: flakes on depth planes, hidden behind nearer scenery; a white haze lifts the shadows."""

from __future__ import annotations

import numpy as np

from causalnav.weather import Snow, frame_rng, make_weather


def test_flakes_hide_behind_scenery_nearer_than_their_plane(scene) -> None:
    wall = np.full(scene.depth.shape, 0.5, np.float32)  # nearer than the nearest plane (1 m)
    a = Snow().apply(scene.rgb, wall, frame_rng(1, 2))
    b = Snow(flakes=0.0).apply(scene.rgb, wall, frame_rng(1, 2))
    np.testing.assert_array_equal(a, b)
    half = np.full(scene.depth.shape, 0.5, np.float32)
    half[:, 32:] = 3.0  # right half: only the 1 m and 2.5 m planes are in front
    only_far = Snow(layer_depths_m=(6.0,)).flake_layer(half, frame_rng(1, 2))
    assert only_far.max() == 0
    near = Snow(layer_depths_m=(1.0,)).flake_layer(half, frame_rng(1, 2))
    assert near[:, :28].max() == 0 and near[:, 34:].max() > 0.3


def test_near_flakes_are_larger_than_far_ones() -> None:
    depth = np.full((128, 128), 100.0, np.float32)

    def covered(z: float) -> int:  # same expected number of flakes on a single plane at z
        layer = Snow(flakes=30.0, layer_depths_m=(z,)).flake_layer(depth, frame_rng(0, 0))
        return int((layer > 0.1).sum())

    assert covered(1.0) > 3 * covered(6.0) > 0


def test_snow_whitens_and_changes_every_frame(scene) -> None:
    snow = make_weather("snow")
    a = snow.apply(scene.rgb, scene.depth, frame_rng(0, 0))
    b = snow.apply(scene.rgb, scene.depth, frame_rng(0, 1))
    lum, clear = scene.luminance(a), scene.luminance(scene.rgb)
    assert lum.mean() > clear.mean() + 10
    assert np.percentile(lum, 5) > np.percentile(clear, 5)  # shadows lifted
    assert (a != b).any(axis=2).mean() > 0.01
    assert scene.retained(a, "near") > 0.5  # the scene stays visible
