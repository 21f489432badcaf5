"""``LightRain-v0`` and ``HeavyRain-v0``: seeded rain streaks, attenuation, contrast loss, lens drops.

The frame is first attenuated like fog (rain scatters light; ``visibility_m``), darkened and
flattened toward its mean colour (overcast, wet haze), then a layer of motion-blurred drops is
drawn on top. Each drop sits at a random distance from the camera and is hidden where the
scenery is nearer than it. Heavy rain also puts a few water drops on the lens, which show a
blurred, inverted view of the scene behind them. All particles are drawn as whole arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter

from causalnav.weather.base import (
    Weather,
    check_colour,
    check_finite,
    check_fraction,
    check_positive,
    check_range,
    to_uint8,
)
from causalnav.weather.fog import attenuate, extinction
from causalnav.weather.layers import blend_towards, splat
from causalnav.weather.registry import register_weather

#: Image width the particle counts are given for; counts scale linearly with the width so the
#: covered fraction of the image stays the same at every resolution.
REFERENCE_WIDTH = 256


@dataclass(frozen=True)
class Rain(Weather):
    """Rain: streaks + attenuation + contrast loss (+ lens drops). Counts are at intensity 1.

    Attributes:
        streaks: mean number of streaks per frame per 256 px of image width (Poisson).
        streak_length: median streak length as a fraction of the image height.
        slant: horizontal drift of a streak per unit of fall (wind), dx/dy.
        streak_opacity: largest opacity of one streak, 0-1.
        streak_colour: RGB 0-255 of the lit drops.
        drop_depth_m: (near, far) range in metres of the distance of the falling drops.
        visibility_m: visibility distance of the rain's attenuation (see ``Fog``), metres.
        airlight: RGB 0-255 the distance fades to.
        contrast_loss: fraction 0-1 of each pixel replaced by the frame's mean colour.
        darkening: fraction 0-1 of the light lost under the overcast sky.
        lens_drops: mean number of water drops on the lens per frame (Poisson).
    """

    streaks: float = 400.0
    streak_length: float = 0.06
    slant: float = 0.2
    streak_opacity: float = 0.45
    streak_colour: tuple[float, float, float] = (215.0, 218.0, 225.0)
    drop_depth_m: tuple[float, float] = (0.3, 8.0)
    visibility_m: float = 250.0
    airlight: tuple[float, float, float] = (170.0, 172.0, 178.0)
    contrast_loss: float = 0.1
    darkening: float = 0.0
    lens_drops: float = 0.0

    def _validate(self) -> None:
        owner = type(self).__name__
        check_positive(owner, "streaks", self.streaks, allow_zero=True)
        check_positive(owner, "streak_length", self.streak_length)
        check_finite(owner, "slant", self.slant)
        check_fraction(owner, "streak_opacity", self.streak_opacity)
        check_colour(owner, "streak_colour", self.streak_colour)
        check_colour(owner, "airlight", self.airlight)
        check_positive(owner, "visibility_m", self.visibility_m)
        check_fraction(owner, "contrast_loss", self.contrast_loss)
        check_fraction(owner, "darkening", self.darkening)
        check_positive(owner, "lens_drops", self.lens_drops, allow_zero=True)
        near_far = check_range(owner, "drop_depth_m", self.drop_depth_m)
        object.__setattr__(self, "drop_depth_m", near_far)

    def _render(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        k = self.intensity
        img = attenuate(rgb, depth, extinction(self.visibility_m, k), self.airlight)
        img *= np.float32(1.0 - min(1.0, self.darkening * k))
        loss = np.float32(min(1.0, self.contrast_loss * k))
        img += (img.mean(axis=(0, 1), dtype=np.float32) - img) * loss
        blend_towards(img, self.streak_colour, self.streak_layer(depth, rng))
        n_drops = rng.poisson(self.lens_drops * k)
        if n_drops:
            add_lens_drops(img, n_drops, rng)
        return to_uint8(img)

    def streak_layer(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Opacity (H, W) float32 in [0, 1] of this frame's rain streaks over ``depth`` (metres)."""
        h, w = depth.shape
        n = int(rng.poisson(self.streaks * self.intensity * w / REFERENCE_WIDTH))
        length = self.streak_length * h * rng.uniform(0.6, 1.4, n)
        z = rng.uniform(*self.drop_depth_m, n)
        x0 = rng.uniform(-abs(self.slant) * length.max(initial=0.0), w, n)
        y0 = rng.uniform(-length.max(initial=0.0), h, n)
        opacity = self.streak_opacity * rng.uniform(0.5, 1.0, n)
        samples = max(2, int(np.ceil(length.max(initial=1.0))) + 1)
        t = np.linspace(0.0, 1.0, samples)
        fall = t[None, :] * length[:, None]  # (n, S) pixels fallen along each streak
        per_sample = np.minimum(1.0, length / (samples - 1))  # pixel coverage of one sample
        weights = (opacity * per_sample)[:, None] * np.sqrt(np.sin(np.pi * t) + 0.05)[None, :]
        layer = splat(
            x0[:, None] + self.slant * fall, y0[:, None] + fall, weights, depth, z[:, None]
        )
        if w >= 128:  # streaks 2 px wide (soft) at 128 px and up, as at 256 px
            layer[:, 1:] += 0.5 * layer[:, :-1]
        return np.minimum(layer, 1.0, out=layer)


def add_lens_drops(img: np.ndarray, count: int, rng: np.random.Generator) -> None:
    """In place: draw ``count`` water drops on the lens of float32 img (H, W, 3).

    Each drop is a soft disc showing a blurred, inverted, wider view of the scene around it
    (a drop acts as a small fish-eye lens).
    """
    h, w, _ = img.shape
    side = min(h, w)
    cx = rng.uniform(0, w, count)
    cy = rng.uniform(0, h, count)
    r = np.maximum(1.5, rng.uniform(0.025, 0.06, count) * side)
    gx = (np.arange(w, dtype=np.float32)[None, :] - cx[:, None]) / r[:, None]  # (D, W)
    gy = (np.arange(h, dtype=np.float32)[None, :] - cy[:, None]) / r[:, None]  # (D, H)
    d2 = gy[:, :, None] ** 2 + gx[:, None, :] ** 2  # (D, H, W)
    nearest = np.argmin(d2, axis=0)  # (H, W) index of the closest drop
    d2_near = np.take_along_axis(d2, nearest[None], axis=0)[0]
    alpha = np.clip((1.0 - d2_near) * 4.0, 0.0, 1.0).astype(np.float32)
    if not alpha.any():
        return
    rows, cols = np.nonzero(alpha)
    j = nearest[rows, cols]
    src_x = np.clip(np.rint(cx[j] - 2.0 * (cols - cx[j])), 0, w - 1).astype(np.intp)
    src_y = np.clip(np.rint(cy[j] - 2.0 * (rows - cy[j])), 0, h - 1).astype(np.intp)
    blurred = uniform_filter(img, size=(max(3, side // 24), max(3, side // 24), 1))
    inside = np.zeros_like(img)
    inside[rows, cols] = blurred[src_y, src_x] * 1.08 + 6.0
    alpha *= 0.9
    img += (inside - img) * alpha[..., None]


@register_weather("LightRain-v0", aliases=("light-rain",))
@dataclass(frozen=True)
class LightRain(Rain):
    """Light rain: sparse faint streaks, little attenuation, no lens drops."""

    streaks: float = 250.0
    streak_opacity: float = 0.35
    visibility_m: float = 260.0
    contrast_loss: float = 0.1


@register_weather("HeavyRain-v0", aliases=("heavy-rain",))
@dataclass(frozen=True)
class HeavyRain(Rain):
    """Heavy rain: dense bright streaks, strong attenuation and haze, darker sky, lens drops."""

    streaks: float = 900.0
    streak_opacity: float = 0.6
    visibility_m: float = 100.0
    contrast_loss: float = 0.2
    darkening: float = 0.15
    lens_drops: float = 5.0
