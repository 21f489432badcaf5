"""`weather_sheet`: one frame under several weathers, tiled into one image (for a quick look)."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from causalnav.weather.registry import WEATHER_NAMES, make_weather
from causalnav.weather.rng import frame_rng


def weather_sheet(
    rgb: np.ndarray,
    depth: np.ndarray,
    names: Iterable[str] | None = None,
    *,
    intensity: float = 1.0,
    episode_seed: int = 0,
    step: int = 0,
    columns: int | None = None,
    gap: int = 2,
) -> tuple[np.ndarray, list[str]]:
    """Tile ``rgb`` (H, W, 3) uint8 under each weather into a grid.

    Args:
        rgb, depth: one frame, uint8 (H, W, 3) and float (H, W) metres.
        names: weather ids/aliases, in order; default: every registered weather.
        intensity: intensity of every weather.
        episode_seed, step: the frame's random stream (see `frame_rng`).
        columns: tiles per row; default ``ceil(sqrt(n))``.
        gap: white pixels between tiles.

    Returns:
        ``(sheet uint8 (rows*(H+gap)-gap, cols*(W+gap)-gap, 3), names)`` with tiles in
        row-major order of ``names``.
    """
    chosen = list(WEATHER_NAMES) if names is None else list(names)
    tiles = [
        make_weather(n, intensity).apply(rgb, depth, frame_rng(episode_seed, step)) for n in chosen
    ]
    h, w, _ = rgb.shape
    cols = columns or math.ceil(math.sqrt(len(tiles)))
    rows = math.ceil(len(tiles) / cols)
    sheet = np.full((rows * (h + gap) - gap, cols * (w + gap) - gap, 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        sheet[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = tile
    return sheet, chosen
