"""``Clear-v0``: no weather; the image passes through unchanged (as a new array)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from causalnav.weather.base import Weather
from causalnav.weather.registry import register_weather


@register_weather("Clear-v0", aliases=("clear", "none"))
@dataclass(frozen=True)
class Clear(Weather):
    """Identity: returns a copy of the image at every intensity."""

    uses_depth = False

    def _render(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return rgb.copy()
