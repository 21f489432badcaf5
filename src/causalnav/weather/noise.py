"""``SensorNoise-v0``: a cheap camera's noise: shot + read noise, row banding, stuck pixels.

Noise std per pixel is ``intensity * sqrt(read_noise**2 + shot_noise * value)`` (8-bit units,
independent per channel), each row gets a random offset (rolling readout banding), and a
fraction of the pixels is stuck at black or white (salt and pepper).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from causalnav.weather.base import Weather, check_fraction, check_positive, to_uint8
from causalnav.weather.registry import register_weather


@register_weather("SensorNoise-v0", aliases=("noise", "sensor-noise"))
@dataclass(frozen=True)
class SensorNoise(Weather):
    """Sensor noise.

    Attributes:
        read_noise: read noise standard deviation, 8-bit units.
        shot_noise: photon noise variance per 8-bit unit of signal.
        row_noise: standard deviation of the per-row offset, 8-bit units.
        stuck_pixels: fraction 0-1 of pixels stuck at 0 or 255 (all channels) at intensity 1.
    """

    read_noise: float = 6.0
    shot_noise: float = 1.2
    row_noise: float = 2.5
    stuck_pixels: float = 0.002

    uses_depth = False

    def _validate(self) -> None:
        check_positive("SensorNoise", "read_noise", self.read_noise, allow_zero=True)
        check_positive("SensorNoise", "shot_noise", self.shot_noise, allow_zero=True)
        check_positive("SensorNoise", "row_noise", self.row_noise, allow_zero=True)
        check_fraction("SensorNoise", "stuck_pixels", self.stuck_pixels)

    def _render(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        h, w, _ = rgb.shape
        k = np.float32(self.intensity)
        img = rgb.astype(np.float32)
        std = np.sqrt(np.float32(self.read_noise**2) + np.float32(self.shot_noise) * img)
        std *= k
        img += rng.standard_normal((h, w, 3), dtype=np.float32) * std
        img += (rng.standard_normal(h, dtype=np.float32) * (self.row_noise * k))[:, None, None]
        n_stuck = int(rng.binomial(h * w, min(1.0, self.stuck_pixels * self.intensity)))
        if n_stuck:
            where = rng.choice(h * w, size=n_stuck, replace=False)
            img.reshape(h * w, 3)[where] = (255.0 * rng.integers(0, 2, n_stuck))[:, None]
        return to_uint8(img)
