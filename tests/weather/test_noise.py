"""Sensor noise: signal-dependent noise of the documented size, row banding, stuck pixels."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.weather import SensorNoise, frame_rng, make_weather

GREY = np.full((64, 64, 3), 128, np.uint8)
DEPTH = np.full((64, 64), 5.0, np.float32)


def test_noise_std_matches_the_model() -> None:
    noise = SensorNoise(row_noise=0.0, stuck_pixels=0.0)
    out = noise.apply(GREY, DEPTH, frame_rng(0, 0)).astype(np.float64)
    expected = np.sqrt(noise.read_noise**2 + noise.shot_noise * 128)
    assert out.std() == pytest.approx(expected, rel=0.1)
    assert out.mean() == pytest.approx(128, abs=1.0)


def test_brighter_pixels_are_noisier() -> None:
    noise = SensorNoise(row_noise=0.0, stuck_pixels=0.0)
    dark = noise.apply(np.full((64, 64, 3), 20, np.uint8), DEPTH, frame_rng(0, 0)).std()
    bright = noise.apply(np.full((64, 64, 3), 200, np.uint8), DEPTH, frame_rng(0, 0)).std()
    assert bright > 1.5 * dark


def test_intensity_scales_the_noise() -> None:
    half = make_weather("noise", 0.5).apply(GREY, DEPTH, frame_rng(1, 0)).astype(np.float64)
    full = make_weather("noise", 1.0).apply(GREY, DEPTH, frame_rng(1, 0)).astype(np.float64)
    assert full.std() > 1.6 * half.std()


def test_stuck_pixels_and_row_banding() -> None:
    stuck = SensorNoise(read_noise=0.0, shot_noise=0.0, row_noise=0.0, stuck_pixels=0.01)
    out = stuck.apply(GREY, DEPTH, frame_rng(2, 0))
    extreme = ((out == 0) | (out == 255)).all(axis=2)
    assert 0.005 < extreme.mean() < 0.02
    assert (out[~extreme] == 128).all()
    rows = SensorNoise(read_noise=0.0, shot_noise=0.0, row_noise=4.0, stuck_pixels=0.0)
    banded = rows.apply(GREY, DEPTH, frame_rng(2, 0)).astype(np.float64)
    assert banded.std(axis=(1, 2)).max() == 0  # constant along a row
    assert banded.mean(axis=(1, 2)).std() > 2
