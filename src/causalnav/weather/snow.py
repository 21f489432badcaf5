"""``Snow-v0``: falling flakes in depth layers, white haze and lifted shadows.

Flakes live on a few planes at fixed distances from the camera: near planes hold few large,
soft flakes, far planes many small ones. A flake is hidden where the scenery is nearer than
its plane. Behind the flakes the scene fades toward white (``visibility_m``) and its dark
parts are lifted (``whitening``), as in a snowfall's diffuse light.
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
from causalnav.weather.fog import attenuate, extinction
from causalnav.weather.layers import blend_sparse, stamp
from causalnav.weather.registry import register_weather

#: Smallest blur radius (pixels) a flake is drawn with; smaller flakes are drawn fainter.
MIN_SIGMA_PX = 0.5


@register_weather("Snow-v0", aliases=("snow",))
@dataclass(frozen=True)
class Snow(Weather):
    """Snowfall.

    Attributes:
        flakes: mean number of flakes per frame at intensity 1 (Poisson), shared among the
            layers in proportion to their distance (farther planes see a larger volume).
        layer_depths_m: distances in metres of the flake planes.
        flake_size: flake radius at 1 m as a fraction of the image height (radius ~ 1/distance).
        flake_opacity: opacity 0-1 of a flake's centre.
        flake_colour: RGB 0-255 of the flakes.
        fall_stretch: vertical elongation of a flake by its fall during the exposure (>= 1).
        visibility_m: visibility distance of the white haze, metres.
        airlight: RGB 0-255 of the haze.
        whitening: fraction 0-1 by which dark parts are lifted toward white.
    """

    flakes: float = 420.0
    layer_depths_m: tuple[float, ...] = (1.0, 2.5, 6.0)
    flake_size: float = 0.016
    flake_opacity: float = 0.9
    flake_colour: tuple[float, float, float] = (245.0, 246.0, 250.0)
    fall_stretch: float = 1.6
    visibility_m: float = 150.0
    airlight: tuple[float, float, float] = (218.0, 221.0, 228.0)
    whitening: float = 0.12

    def _validate(self) -> None:
        check_positive("Snow", "flakes", self.flakes, allow_zero=True)
        depths = self.layer_depths_m
        if not isinstance(depths, tuple) or not depths:
            raise ConfigError(f"Snow.layer_depths_m must be a tuple of distances; got {depths!r}")
        for z in depths:
            check_positive("Snow", "layer_depths_m", z)
        object.__setattr__(self, "layer_depths_m", tuple(float(z) for z in depths))
        check_positive("Snow", "flake_size", self.flake_size)
        check_fraction("Snow", "flake_opacity", self.flake_opacity)
        check_colour("Snow", "flake_colour", self.flake_colour)
        check_positive("Snow", "fall_stretch", self.fall_stretch)
        if self.fall_stretch < 1:
            raise ConfigError(f"Snow.fall_stretch must be >= 1; got {self.fall_stretch!r}")
        check_positive("Snow", "visibility_m", self.visibility_m)
        check_colour("Snow", "airlight", self.airlight)
        check_fraction("Snow", "whitening", self.whitening)

    def _render(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        k = self.intensity
        img = attenuate(rgb, depth, extinction(self.visibility_m, k), self.airlight)
        img += (np.float32(255.0) - img) * np.float32(min(1.0, self.whitening * k))
        blend_sparse(img, self.flake_colour, self.flake_layer(depth, rng))
        return to_uint8(img)

    def flake_layer(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Opacity (H, W) float32 in [0, 1] of this frame's flakes over ``depth`` (metres)."""
        h, w = depth.shape
        depths = np.asarray(self.layer_depths_m)
        counts = rng.poisson(self.flakes * self.intensity * depths / depths.sum())
        alpha = np.zeros((h, w), np.float32)
        for z, n in zip(depths, counts, strict=True):  # a few planes, each drawn as one array
            if n == 0:
                continue
            xs, ys = rng.uniform(0, w, n), rng.uniform(0, h, n)
            alpha += stamp(xs, ys, self.flake_sprite(h, float(z)), depth, float(z))
        return np.minimum(alpha, 1.0, out=alpha)

    def flake_sprite(self, height: int, z: float) -> np.ndarray:
        """Opacity (kh, kw) float32 of one flake at ``z`` metres in an image ``height`` px tall.

        A Gaussian of radius ``flake_size * height / z`` stretched vertically by the fall;
        flakes below half a pixel keep a half-pixel blur and fade with their area instead.
        """
        sigma = self.flake_size * height / z / 1.5
        peak = self.flake_opacity * min(1.0, (sigma / MIN_SIGMA_PX) ** 2)
        sigma = max(sigma, MIN_SIGMA_PX)
        sx, sy = sigma, sigma * self.fall_stretch
        ox = np.arange(-int(np.ceil(3 * sx)), int(np.ceil(3 * sx)) + 1)
        oy = np.arange(-int(np.ceil(3 * sy)), int(np.ceil(3 * sy)) + 1)
        g = np.exp(-0.5 * ((oy[:, None] / sy) ** 2 + (ox[None, :] / sx) ** 2))
        return (peak * g).astype(np.float32)
