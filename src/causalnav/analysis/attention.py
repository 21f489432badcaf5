"""Attention on target: how much more saliency falls on the target than its size would give.

For a saliency map ``m (H, W)`` (non-negative; any scale) and the target's boolean mask
``(H, W)`` (pixels of the same camera frame), the mask is first dilated by ``dilate`` pixels
(square neighbourhood: every pixel within ``dilate`` rows and columns of a target pixel), so a
map that looks at the target's edge still counts. Then::

    score = (sum of m inside the dilated mask / sum of m) / (dilated mask area / image area)

A uniform map scores exactly 1, a map that sits only on the (dilated) target scores the
maximum, ``image area / dilated mask area``, and a map entirely off it scores 0. A frame
without a target (empty mask) or with an all-zero map has no score: ``nan``, which
:func:`bootstrap_mean` drops.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import binary_dilation

from causalnav.errors import ConfigError

__all__ = [
    "MeanInterval",
    "attention_score",
    "attention_scores",
    "bootstrap_mean",
    "dilate_masks",
]


def dilate_masks(masks: NDArray[Any], dilate: int = 2) -> NDArray[np.bool_]:
    """Boolean masks ``(N, H, W)`` (or ``(H, W)``) grown by ``dilate`` pixels (square, per frame)."""
    masks = np.asarray(masks, dtype=bool)
    if dilate < 0:
        raise ConfigError(f"dilate must be >= 0 pixels, got {dilate}")
    if dilate == 0 or not masks.any():
        return masks.copy()
    side = 2 * dilate + 1
    structure = np.ones((1,) * (masks.ndim - 2) + (side, side), dtype=bool)
    return binary_dilation(masks, structure=structure)


def attention_scores(
    maps: NDArray[Any], masks: NDArray[Any], dilate: int = 2
) -> NDArray[np.float64]:
    """Scores ``(N,)`` of maps ``(N, H, W)`` (>= 0) on target masks ``(N, H, W)`` (bool).

    ``nan`` for a frame with an empty mask or an all-zero map. See the module docstring.
    """
    maps = np.asarray(maps, dtype=np.float64)
    masks = np.asarray(masks)
    if maps.ndim != 3 or masks.shape != maps.shape:
        raise ConfigError(
            f"maps and masks must both be (N, H, W), got {maps.shape} and {masks.shape}"
        )
    if masks.dtype != np.bool_:
        raise ConfigError(f"masks must be boolean (N, H, W), got dtype {masks.dtype}")
    if (maps < 0).any() or not np.isfinite(maps).all():
        raise ConfigError("saliency maps must be finite and non-negative")
    grown = dilate_masks(masks, dilate)
    n = len(maps)
    flat, grown_flat = maps.reshape(n, -1), grown.reshape(n, -1)
    peak = flat.max(axis=1, keepdims=True, initial=0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        # scaled to a peak of 1 first (the score does not depend on scale), so that a uniform
        # map scores exactly 1: (count * pixels) / (pixels * count) in exact integer sums
        flat = flat / peak
        total = flat.sum(axis=1)
        inside = (flat * grown_flat).sum(axis=1)
        count = grown_flat.sum(axis=1)
        scores = (inside * flat.shape[1]) / (total * count)
    return np.where((peak[:, 0] > 0) & (count > 0), scores, np.nan)


def attention_score(saliency: NDArray[Any], mask: NDArray[Any], dilate: int = 2) -> float:
    """Score of one map ``(H, W)`` on one mask ``(H, W)``; ``nan`` when it has none."""
    saliency, mask = np.asarray(saliency), np.asarray(mask)
    if saliency.ndim != 2:
        raise ConfigError(f"one saliency map must be (H, W), got shape {saliency.shape}")
    return float(attention_scores(saliency[None], mask[None], dilate)[0])


class MeanInterval(NamedTuple):
    """A mean with its bootstrap interval: ``(mean, lo, hi, n)`` (n = values used)."""

    mean: float
    lo: float
    hi: float
    n: int


def bootstrap_mean(
    values: NDArray[Any] | list[float],
    resamples: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> MeanInterval:
    """Mean of the finite ``values`` and its percentile-bootstrap interval at ``level``.

    ``resamples`` resamples with replacement from ``numpy.random.default_rng(seed)``, so the
    interval is reproducible. ``nan`` values (unscored frames) are dropped first; with no value
    left everything is ``nan`` and n = 0, with one value the interval is that value.
    """
    if resamples < 1:
        raise ConfigError(f"resamples must be >= 1, got {resamples}")
    if not 0.0 < level < 1.0:
        raise ConfigError(f"level must be in (0, 1), got {level}")
    x = np.asarray(values, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        nan = float("nan")
        return MeanInterval(nan, nan, nan, 0)
    mean = float(x.mean())
    if n == 1:
        return MeanInterval(mean, mean, mean, 1)
    rng = np.random.default_rng(seed)
    means = np.empty(resamples)
    chunk = max(1, 2_000_000 // n)  # bounded memory: at most ~2M indices drawn at once
    for start in range(0, resamples, chunk):
        stop = min(start + chunk, resamples)
        means[start:stop] = x[rng.integers(0, n, size=(stop - start, n))].mean(axis=1)
    tail = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [tail, 1.0 - tail])
    return MeanInterval(mean, float(lo), float(hi), n)
