"""``Fog-v0``: Koschmieder's law, exponential attenuation with depth toward an airlight colour.

Each pixel keeps the fraction ``t = exp(-beta * depth)`` of its own colour and takes ``1 - t``
of the airlight, with ``beta = intensity * 3.912 / visibility_m`` (3.912 = -ln 0.02: at the
visibility distance 2 % of the contrast remains). Sky (huge depth) becomes pure airlight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from causalnav.weather.base import Weather, check_colour, check_positive, to_uint8
from causalnav.weather.registry import register_weather

#: -ln(0.02): the Koschmieder constant linking visibility distance and extinction coefficient.
KOSCHMIEDER = 3.912


def extinction(visibility_m: float, intensity: float = 1.0) -> float:
    """Extinction coefficient beta in 1/m for a visibility distance in metres, scaled by intensity."""
    return intensity * KOSCHMIEDER / visibility_m


def attenuate(
    rgb: np.ndarray, depth: np.ndarray, beta: float, airlight: tuple[float, float, float]
) -> np.ndarray:
    """Koschmieder fog as float32: ``A + (rgb - A) * exp(-beta * depth)``.

    Args:
        rgb: uint8 or float (H, W, 3) in 0-255.
        depth: float32 (H, W) metres, already clamped to finite values.
        beta: extinction coefficient, 1/m.
        airlight: RGB colour in 0-255 the scene fades to.

    Returns:
        float32 (H, W, 3) in 0-255 (a new array).
    """
    a = np.asarray(airlight, dtype=np.float32)
    t = np.exp(depth * np.float32(-beta))[..., None]
    out = rgb.astype(np.float32)
    out -= a
    out *= t
    out += a
    return out


@register_weather("Fog-v0", aliases=("fog",))
@dataclass(frozen=True)
class Fog(Weather):
    """Homogeneous fog.

    Attributes:
        visibility_m: distance in metres at which 2 % of the contrast remains (at intensity 1).
        airlight: RGB colour 0-255 of the fog.
    """

    visibility_m: float = 60.0
    airlight: tuple[float, float, float] = (190.0, 190.0, 195.0)

    def _validate(self) -> None:
        check_positive("Fog", "visibility_m", self.visibility_m)
        check_colour("Fog", "airlight", self.airlight)
        object.__setattr__(self, "airlight", tuple(float(c) for c in self.airlight))

    @property
    def beta(self) -> float:
        """Extinction coefficient in 1/m at this intensity."""
        return extinction(self.visibility_m, self.intensity)

    def _render(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return to_uint8(attenuate(rgb, depth, self.beta, self.airlight))
