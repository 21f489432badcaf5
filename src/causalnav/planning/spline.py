"""A 3-D path as a cubic spline over arc length, pre-sampled for fast nearest-point queries."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from causalnav.errors import ConfigError


class SplinePath:
    """A smooth path through knots ``(K, 3)`` (world frame, m), parametrised by chord length.

    The spline is a ``scipy.interpolate.CubicSpline`` of each coordinate against the cumulative
    chord length of the knots (not-a-knot ends; straight lines for 2 knots). Duplicate
    consecutive knots are dropped. The path is sampled every ``resolution`` m into
    :attr:`samples` ``(S, 3)`` with their parameters :attr:`s` ``(S,)`` (m), which nearest-point
    queries and map checks use. ``linear=True`` joins the knots by straight segments instead.
    ``length`` is the parameter range (the chord length of the knots,
    a close lower bound of the true arc length).
    """

    def __init__(self, knots: ArrayLike, resolution: float = 0.1, linear: bool = False) -> None:
        k = np.asarray(knots, dtype=np.float64).reshape(-1, 3)
        if k.shape[0] < 1 or not np.all(np.isfinite(k)):
            raise ConfigError(f"a path needs at least one finite knot; got shape {k.shape}")
        if resolution <= 0:
            raise ConfigError(f"resolution={resolution!r} must be a positive length in metres")
        keep = np.ones(k.shape[0], dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(k, axis=0), axis=1) > 1e-9
        k = k[keep]
        self.knots: NDArray[np.float64] = k
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(k, axis=0), axis=1))])
        self.knot_s: NDArray[np.float64] = chord
        self.length = float(chord[-1])
        self.linear = bool(linear) or k.shape[0] < 3
        self._spline = None if self.linear else CubicSpline(chord, k, axis=0)
        n = max(2, int(np.ceil(self.length / resolution)) + 1)
        self.s: NDArray[np.float64] = np.linspace(0.0, self.length, n)
        self.samples: NDArray[np.float64] = self.at(self.s)

    def at(self, s: ArrayLike) -> NDArray[np.float64]:
        """Points ``(..., 3)`` m at path parameters ``s`` (m, clipped to ``[0, length]``)."""
        sa = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        if self._spline is not None:
            return np.asarray(self._spline(sa))
        if self.knots.shape[0] == 1:
            return np.broadcast_to(self.knots[0], (*sa.shape, 3)).copy()
        return np.stack([np.interp(sa, self.knot_s, self.knots[:, i]) for i in range(3)], axis=-1)

    @property
    def end(self) -> NDArray[np.float64]:
        """Last point ``(3,)`` m."""
        return self.samples[-1]

    def nearest_s(self, point: ArrayLike, s_min: float = 0.0, s_max: float | None = None) -> float:
        """Parameter (m) of the sampled path point nearest to ``point (3,)`` within
        ``[s_min, s_max]`` (default: the whole path)."""
        p = np.asarray(point, dtype=np.float64).reshape(3)
        hi = self.length if s_max is None else s_max
        lo_i = int(np.searchsorted(self.s, s_min, side="left"))
        hi_i = int(np.searchsorted(self.s, hi, side="right"))
        lo_i = min(lo_i, self.s.shape[0] - 1)
        hi_i = max(hi_i, lo_i + 1)
        d = np.linalg.norm(self.samples[lo_i:hi_i] - p, axis=1)
        return float(self.s[lo_i + int(np.argmin(d))])
