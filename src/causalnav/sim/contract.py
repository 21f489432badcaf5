"""What every causalnav env backend shares (numpy only: the MuJoCo env and AirSim-v0 use it).

- :class:`Frame`: one camera frame, RGB + metric depth (+ segmentation on request);
- :func:`check_action`: the action contract, ``(vx, vy, vz m/s world, yaw rad)``;
- :func:`check_image_size`: a square image side the cameras render.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from causalnav.errors import ConfigError


@dataclass(frozen=True)
class Frame:
    """One camera frame.

    Attributes:
        rgb: uint8 (H, W, 3).
        depth: float32 (H, W), distance along the optical axis in m.
        seg: int32 (H, W) object id per pixel (the target's is the env's ``target_geom_id``; -1
            for the sky or an unknown colour), or None when not asked for.
    """

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray | None = None


def check_action(action: Any) -> np.ndarray:
    """``action`` as float64 (4,) = (vx, vy, vz m/s world, yaw rad), else ``ConfigError``."""
    try:
        act = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"action {action!r} must be 4 numbers (vx, vy, vz m/s, yaw rad)") from err
    if act.shape != (4,):
        raise ConfigError(f"action has shape {act.shape}; allowed: (4,) = (vx, vy, vz m/s, yaw rad)")
    if not np.all(np.isfinite(act)):
        raise ConfigError(f"action {act.tolist()} contains NaN or inf; all 4 entries must be finite")
    return act


def check_image_size(size: object, largest: int | None = None) -> int:
    """``size`` as an int if it is a positive even number of pixels (at most ``largest``), else
    ``ConfigError``."""
    if isinstance(size, bool) or not isinstance(size, int | np.integer) or size <= 0 or size % 2:
        raise ConfigError(f"image_size={size!r} must be a positive even integer number of pixels (e.g. 64, 128, 256)")
    if largest is not None and size > largest:
        raise ConfigError(f"image_size={size!r} is larger than the {largest} px the offscreen buffer allows")
    return int(size)
