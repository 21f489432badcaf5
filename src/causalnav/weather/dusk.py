"""``Dusk-v0``: low light after sunset: dim warm light, a dusk sky and a noisy sensor.

The scene's light is scaled in linear (gamma-decoded) space by ``exposure`` and tinted
warm; sky pixels (depth at least ``sky_depth_m``) are repainted with a gradient from a dark
violet zenith to an orange horizon; then the sensor adds shot and read noise, which at low
light is what a camera shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from causalnav.errors import ConfigError
from causalnav.weather.base import (
    Weather,
    check_colour,
    check_fraction,
    check_positive,
    to_uint8,
)
from causalnav.weather.registry import register_weather

#: Display gamma used to go between 8-bit values and linear light.
GAMMA = 2.2


@register_weather("Dusk-v0", aliases=("dusk",))
@dataclass(frozen=True)
class Dusk(Weather):
    """Dusk lighting.

    Attributes:
        exposure: scene light relative to daylight in linear units, (0, 1]; at intensity k
            the light is ``exposure ** k``.
        tint: per-channel multipliers (0, 1] of the warm light (RGB); ``tint ** k`` at intensity k.
        sky_zenith, sky_horizon: RGB 0-255 of the dusk sky at the top of the image and at the
            horizon (taken as the middle row of a level camera).
        sky_depth_m: pixels at least this far (metres) are sky. A camera sees the sky at its
            far clipping plane (about 147 m in ``Forest-v0``) or as ``inf``; the little that is
            farther than 100 m and not sky fades into the dusk sky, as it would at dusk.
        sky_blend: fraction 0-1 of a sky pixel replaced by the dusk gradient at intensity 1.
        read_noise: sensor read noise, standard deviation in 8-bit units.
        shot_noise: photon noise variance per 8-bit unit of signal.
    """

    exposure: float = 0.3
    tint: tuple[float, float, float] = (1.0, 0.8, 0.58)
    sky_zenith: tuple[float, float, float] = (40.0, 38.0, 90.0)
    sky_horizon: tuple[float, float, float] = (235.0, 135.0, 75.0)
    sky_depth_m: float = 100.0
    sky_blend: float = 0.85
    read_noise: float = 3.0
    shot_noise: float = 0.6

    def _validate(self) -> None:
        check_positive("Dusk", "exposure", self.exposure)
        check_fraction("Dusk", "exposure", self.exposure)
        tint = np.asarray(self.tint, dtype=object)
        if tint.shape != (3,):
            raise ConfigError(f"Dusk.tint must be three numbers in (0, 1] (RGB); got {self.tint!r}")
        for c in self.tint:
            check_positive("Dusk", "tint", c)
            check_fraction("Dusk", "tint", c)
        check_colour("Dusk", "sky_zenith", self.sky_zenith)
        check_colour("Dusk", "sky_horizon", self.sky_horizon)
        check_positive("Dusk", "sky_depth_m", self.sky_depth_m)
        check_fraction("Dusk", "sky_blend", self.sky_blend)
        check_positive("Dusk", "read_noise", self.read_noise, allow_zero=True)
        check_positive("Dusk", "shot_noise", self.shot_noise, allow_zero=True)

    def light_lut(self) -> np.ndarray:
        """(3, 256) float32: new value of each 8-bit value per channel under the dim warm light."""
        k = self.intensity
        gain = (self.exposure**k) * np.asarray(self.tint, dtype=np.float64) ** k  # (3,)
        linear = (np.arange(256) / 255.0) ** GAMMA
        return (255.0 * (gain[:, None] * linear[None, :]) ** (1.0 / GAMMA)).astype(np.float32)

    def _render(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        h, w, _ = rgb.shape
        k = self.intensity
        lut = self.light_lut()
        img = np.empty((h, w, 3), np.float32)
        for c in range(3):  # three table look-ups
            img[..., c] = lut[c][rgb[..., c]]
        sky = depth >= self.sky_depth_m
        if sky.any():
            v = np.clip(np.arange(h, dtype=np.float32) / max(1.0, 0.5 * (h - 1)), 0.0, 1.0)
            zen = np.asarray(self.sky_zenith, np.float32)
            hor = np.asarray(self.sky_horizon, np.float32)
            gradient = zen + (hor - zen) * v[:, None] ** 1.5  # (H, 3)
            blend = np.float32(min(1.0, self.sky_blend * k)) * sky[..., None]
            img += (gradient[:, None, :] - img) * blend
        std = np.sqrt(self.read_noise**2 + self.shot_noise * img) * np.float32(min(k, 1.0))
        img += rng.standard_normal((h, w, 3), dtype=np.float32) * std
        return to_uint8(img)
