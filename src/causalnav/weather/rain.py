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
from causalnav.weather.fog import extinction
from causalnav.weather.layers import blend_sparse, splat
from causalnav.weather.registry import register_weather

#: Image width the particle counts are given for; counts scale linearly with the width so the
#: covered fraction of the image stays the same at every resolution.
REFERENCE_WIDTH = 256


@dataclass(frozen=True)
class Rain(Weather):
    """Rain: streaks + attenuation + contrast loss (+ lens drops).

    Intensity ``k`` multiplies the streak and lens-drop counts, the extinction coefficient,
    the darkening and the contrast loss (the last two capped at 1); counts are at ``k = 1``.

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
        img = self.haze(rgb, depth)
        blend_sparse(img, self.streak_colour, self.streak_layer(depth, rng))
        n_drops = int(rng.poisson(self.lens_drops * self.intensity))
        if n_drops:
            add_lens_drops(img, n_drops, rng)
        return to_uint8(img)

    def haze(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Attenuation, darkening and contrast loss, fused into one pass: float32 (H, W, 3).

        ``x = dark * (A + (rgb - A) * t)`` then ``(1 - c) * x + c * mean(x)``, with the frame
        mean estimated on every 4th pixel in each direction.
        """
        k = self.intensity
        a = np.asarray(self.airlight, np.float32)
        t = np.exp(depth * np.float32(-extinction(self.visibility_m, k)))  # (H, W)
        dark = np.float32(1.0 - min(1.0, self.darkening * k))
        loss = np.float32(min(1.0, self.contrast_loss * k))
        sub = (rgb[::4, ::4] - a) * t[::4, ::4, None]
        mean = dark * (a + sub.reshape(-1, 3).mean(axis=0, dtype=np.float32))
        t *= dark * (1 - loss)
        img = np.subtract(rgb, a, dtype=np.float32)
        img *= t[..., None]
        img += dark * (1 - loss) * a + loss * mean
        return img

    def streak_layer(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Opacity (H, W) float32 in [0, 1] of this frame's rain streaks over ``depth`` (metres)."""
        h, w = depth.shape
        n = int(rng.poisson(self.streaks * self.intensity * w / REFERENCE_WIDTH))
        length = self.streak_length * h * rng.uniform(0.6, 1.4, n)
        z = rng.uniform(*self.drop_depth_m, n)
        drift = self.slant * length.max(initial=0.0)  # widest sideways travel of a streak
        x0 = rng.uniform(min(0.0, -drift), w + max(0.0, -drift), n)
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
    (a drop acts as a small fish-eye lens). All drops are drawn as one (D, K, K) stack.
    """
    h, w, _ = img.shape
    side = min(h, w)
    cx = rng.uniform(0, w, count)[:, None, None]
    cy = rng.uniform(0, h, count)[:, None, None]
    r = np.maximum(1.5, rng.uniform(0.025, 0.06, count) * side)[:, None, None]
    half = int(np.ceil(r.max()))
    off = np.arange(-half, half + 1, dtype=np.float64)
    px = np.floor(cx) + off[None, None, :]  # (D, 1, K) pixel columns of each drop's window
    py = np.floor(cy) + off[None, :, None]  # (D, K, 1)
    d2 = ((px - cx) ** 2 + (py - cy) ** 2) / r**2  # (D, K, K)
    alpha = np.clip((1.0 - d2) * 4.0, 0.0, 1.0) * 0.9
    src_x = np.clip(np.rint(cx - 2.0 * (px - cx)), 0, w - 1).astype(np.intp)
    src_y = np.clip(np.rint(cy - 2.0 * (py - cy)), 0, h - 1).astype(np.intp)
    view = img[src_y, src_x]  # (D, K, K, 3) inverted, 2x wider view behind each drop
    blur = max(3, side // 24)
    view = uniform_filter(view, size=(1, blur, blur, 1), mode="nearest") * 1.08 + 6.0
    shape = alpha.shape
    px, py = np.broadcast_to(px, shape), np.broadcast_to(py, shape)
    keep = (alpha > 0) & (px >= 0) & (px < w) & (py >= 0) & (py < h)
    ys, xs = py[keep].astype(np.intp), px[keep].astype(np.intp)
    a = alpha[keep][:, None].astype(np.float32)
    img[ys, xs] += (view[keep] - img[ys, xs]) * a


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
