"""The `Weather` base class: a frozen, validated perturbation of one camera frame.

A weather is a pure function of one frame: ``apply(rgb (H, W, 3) uint8, depth (H, W) float metres,
rng) -> new rgb (H, W, 3) uint8``. It never writes into its inputs and never sees the lidar, so
the same recorded frame can be re-rendered under any weather, in any order, with the same result
(the random stream for a frame comes from :func:`causalnav.weather.frame_rng`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from causalnav.errors import ConfigError

#: Depths beyond this many metres (sky, ``inf``, ``nan``) are treated as this far.
FAR_DEPTH_M = 1000.0


def check_frame(rgb: Any, depth: Any) -> None:
    """Raise `ConfigError` unless ``rgb`` is uint8 ``(H, W, 3)`` and ``depth`` float ``(H, W)``."""
    if not isinstance(rgb, np.ndarray):
        raise ConfigError(
            f"image must be a numpy uint8 array of shape (H, W, 3); got {type(rgb).__name__}"
        )
    if rgb.dtype != np.uint8:
        raise ConfigError(
            f"image must have dtype uint8 (values 0-255), shape (H, W, 3); got dtype {rgb.dtype}"
        )
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 1 or rgb.shape[1] < 1:
        raise ConfigError(
            f"image must have shape (H, W, 3) with H, W >= 1 (RGB, channels last); "
            f"got shape {rgb.shape}"
        )
    if not isinstance(depth, np.ndarray) or not np.issubdtype(depth.dtype, np.floating):
        got = depth.dtype if isinstance(depth, np.ndarray) else type(depth).__name__
        raise ConfigError(f"depth must be a float32 array (H, W) in metres; got {got}")
    if depth.shape != rgb.shape[:2]:
        raise ConfigError(
            f"depth must have the image's shape (H, W) = {rgb.shape[:2]}; got shape {depth.shape}"
        )


def clamp_depth(depth: np.ndarray, far: float = FAR_DEPTH_M) -> np.ndarray:
    """Return a float32 copy of ``depth`` (H, W) metres with nan/inf/huge -> ``far``, negatives -> 0."""
    out = np.nan_to_num(depth.astype(np.float32), nan=far, posinf=far, neginf=0.0)
    np.clip(out, 0.0, far, out=out)
    return out


def to_uint8(img: np.ndarray) -> np.ndarray:
    """Round a float image (H, W, 3) in 0-255 to uint8, clipping out-of-range values.

    A float32 ``img`` is used as scratch space (overwritten); pass only temporaries.
    """
    out = np.clip(img, 0.0, 255.0, out=img if img.dtype == np.float32 else None)
    return np.rint(out, out=out).astype(np.uint8)


def check_positive(owner: str, field: str, value: float, *, allow_zero: bool = False) -> None:
    """Raise `ConfigError` unless ``value`` is a finite number > 0 (or >= 0 with ``allow_zero``)."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    ok = ok and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{owner}.{field} must be a finite number {bound}; got {value!r}")


def check_finite(owner: str, field: str, value: float) -> None:
    """Raise `ConfigError` unless ``value`` is a finite real number (any sign)."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not (ok and math.isfinite(value)):
        raise ConfigError(f"{owner}.{field} must be a finite number; got {value!r}")


def check_fraction(owner: str, field: str, value: float) -> None:
    """Raise `ConfigError` unless ``value`` is a number in [0, 1]."""
    check_positive(owner, field, value, allow_zero=True)
    if value > 1:
        raise ConfigError(f"{owner}.{field} must be in [0, 1]; got {value!r}")


def check_colour(owner: str, field: str, value: Any) -> None:
    """Raise `ConfigError` unless ``value`` is three numbers in [0, 255] (an RGB colour)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() > 255:
        raise ConfigError(f"{owner}.{field} must be an RGB triple with values 0-255; got {value!r}")


@dataclass(frozen=True)
class Weather:
    """Base of every weather. Subclasses add their own fields and implement `_render`.

    Attributes:
        intensity: how strong the weather is; 0 leaves the image unchanged, 1 is the
            registered look, larger is stronger. Must be a finite number >= 0.
    """

    intensity: float = 1.0

    #: The registered versioned id (``"Fog-v0"``); set by `register_weather`.
    name: ClassVar[str] = ""
    #: Whether `_render` reads the depth (then it gets a clamped float32 copy).
    uses_depth: ClassVar[bool] = True

    def __post_init__(self) -> None:
        check_positive(type(self).__name__, "intensity", self.intensity, allow_zero=True)
        object.__setattr__(self, "intensity", float(self.intensity))
        for f in dataclasses.fields(self):  # lists (from JSON) -> tuples, so configs stay hashable
            if isinstance(getattr(self, f.name), list):
                object.__setattr__(self, f.name, tuple(getattr(self, f.name)))
        self._validate()

    def _validate(self) -> None:
        """Check the subclass's own fields; raise `ConfigError` naming the bad one."""

    def apply(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Return a new image: ``rgb`` uint8 (H, W, 3) seen through this weather.

        Args:
            rgb: the clear camera image, uint8 (H, W, 3). Not modified.
            depth: metric depth along the optical axis, float (H, W) metres; sky may be
                huge, ``inf`` or ``nan`` (treated as `FAR_DEPTH_M`). Not modified.
            rng: the frame's random stream, from ``frame_rng(episode_seed, step)``.

        Returns:
            A new uint8 array (H, W, 3).
        """
        check_frame(rgb, depth)
        if not isinstance(rng, np.random.Generator):
            raise ConfigError(
                "rng must be a numpy.random.Generator (use "
                f"causalnav.weather.frame_rng(episode_seed, step)); got {type(rng).__name__}"
            )
        if self.intensity == 0.0:
            return rgb.copy()
        return self._render(rgb, clamp_depth(depth) if self.uses_depth else depth, rng)

    def _render(self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Produce the new uint8 (H, W, 3) image; ``depth`` is a clamped float32 copy if `uses_depth`."""
        raise NotImplementedError(f"{type(self).__name__} must implement _render")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description: ``{"name": id, "intensity": ..., <fields>...}``."""
        out: dict[str, Any] = {"name": self.name}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out


def check_range(owner: str, field: str, value: Any) -> tuple[float, float]:
    """Return ``value`` as floats ``(low, high)``; raise `ConfigError` unless 0 < low < high < inf."""
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        low, high = math.nan, math.nan
    if not 0 < low < high < math.inf:
        raise ConfigError(f"{owner}.{field} must be (low, high) with 0 < low < high; got {value!r}")
    return low, high
