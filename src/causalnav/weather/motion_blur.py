"""``MotionBlur-v0``: blur of a camera flying forward during its exposure, plus camera shake.

Flying forward a distance ``s = speed_mps * exposure_s`` moves a point at depth ``Z`` from
image position ``p`` (relative to the image centre) to ``p * Z / (Z - s)``: near things smear
radially, far things and the sky stay sharp. No focal length is needed. A random camera shake
(drawn from the frame's stream) adds a straight smear of up to ``shake_px``. The frame is the
average of ``samples`` look-ups along each pixel's path, a pure function of the
frame and its random stream.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from causalnav.errors import ConfigError
from causalnav.weather.base import Weather, check_positive, to_uint8
from causalnav.weather.registry import register_weather

#: Golden-ratio step that spreads the samples' vertical rounding offsets evenly over [0, 1).
GOLDEN = 0.6180339887498949

#: Image width ``shake_px`` is given for; the shake scales linearly with the width.
REFERENCE_WIDTH = 256


@register_weather("MotionBlur-v0", aliases=("motion-blur", "blur"))
@dataclass(frozen=True)
class MotionBlur(Weather):
    """Forward-motion and shake blur.

    Attributes:
        speed_mps: forward speed of the camera in m/s (at intensity 1).
        exposure_s: exposure time in seconds.
        shake_px: largest length of the shake smear, in pixels of a 256 px wide image.
        samples: look-ups averaged along each pixel's path (>= 2).
    """

    speed_mps: float = 6.0
    exposure_s: float = 0.04
    shake_px: float = 6.0
    samples: int = 8

    def _validate(self) -> None:
        check_positive("MotionBlur", "speed_mps", self.speed_mps, allow_zero=True)
        check_positive("MotionBlur", "exposure_s", self.exposure_s)
        check_positive("MotionBlur", "shake_px", self.shake_px, allow_zero=True)
        if isinstance(self.samples, bool) or not isinstance(self.samples, (int, np.integer)):
            raise ConfigError(f"MotionBlur.samples must be an integer >= 2; got {self.samples!r}")
        if self.samples < 2:
            raise ConfigError(f"MotionBlur.samples must be an integer >= 2; got {self.samples!r}")

    def _render(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        h, w, _ = rgb.shape
        k = self.intensity
        travel = self.speed_mps * self.exposure_s * k  # metres flown during the exposure
        zoom = (travel / np.maximum(depth - travel, travel)) if travel > 0 else np.zeros_like(depth)
        length = rng.uniform(0.0, self.shake_px * k * w / REFERENCE_WIDTH)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        shake_x, shake_y = length * np.cos(angle), length * np.sin(angle)
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        dx = np.arange(w, dtype=np.float32)[None, :] - np.float32(cx)  # (1, W) from the centre
        dy = np.arange(h, dtype=np.float32)[:, None] - np.float32(cy)  # (H, 1)
        path_x = (dx * zoom.astype(np.float32) + np.float32(shake_x)).astype(np.float32)
        path_y = (dy * zoom.astype(np.float32) + np.float32(shake_y)).astype(np.float32)
        base_x, base_y = dx + np.float32(cx), dy + np.float32(cy)
        pixels = rgb.reshape(-1, 3)
        acc = np.zeros((h * w, 3), np.float32)
        for i, f in enumerate(np.linspace(-0.5, 0.5, self.samples, dtype=np.float32)):
            # Stratified rounding: sample i rounds at offset u (x) and v (y) in [0, 1), spread
            # over the samples, so their average interpolates sub-pixel shifts like bilinear
            # look-ups at the cost of nearest ones; with no motion every look-up is the pixel.
            u = np.float32((i + 0.5) / self.samples)
            v = np.float32(((i + 0.5) * GOLDEN) % 1.0)
            xs = np.clip(np.floor(base_x + f * path_x + u), 0, w - 1).astype(np.intp)
            ys = np.clip(np.floor(base_y + f * path_y + v), 0, h - 1).astype(np.intp)
            acc += np.take(pixels, (ys * w + xs).ravel(), axis=0)
        acc /= np.float32(self.samples)
        return to_uint8(acc.reshape(h, w, 3))
