"""Two runs' scores compared on the same frames (attention scores), per group and pooled.

The attention scores of every run of one dataset x weather group are taken on the same frames
(``attention_scores.npz``), so two runs are compared frame by frame: the mean of the per-frame
differences with a percentile bootstrap, stratified by group when pooled over groups (frames
resampled within their group). The same interface as :class:`causalnav.evaluation.paired.Pooled`
(``cells``, ``sign``, ``p_value``, ``text``), so the findings judge both alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from causalnav.evaluation.paired import p_text


@dataclass(frozen=True)
class PairedMeans:
    """Mean scores of ``a`` and ``b`` on the same frames (``where``: a dataset x weather group):
    ``differences`` are ``a``'s score minus ``b``'s, frame by frame."""

    where: str
    a: str
    b: str
    differences: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.differences)

    @property
    def difference(self) -> float:
        return float(sum(self.differences) / len(self.differences)) if self.differences else 0.0

    def interval(self) -> tuple[float, float]:
        return paired_bootstrap([self.differences])[1:3]

    def p_value(self) -> float:
        return paired_bootstrap([self.differences])[3]

    def sign(self) -> int:
        low, high = self.interval()
        return 1 if low > 0 else -1 if high < 0 else 0

    def text(self) -> str:
        low, high = self.interval()
        return (f"{self.a} - {self.b} {self.difference:+.2f} [{low:+.2f}, {high:+.2f}] paired on {self.n} frames "
                f"(bootstrap p{p_text(self.p_value())})")


def paired_bootstrap(groups: Sequence[Sequence[float]], resamples: int = 4000, seed: int = 0) -> tuple[float, float, float, float]:
    """The mean of paired differences over every frame of ``groups`` and its 95% percentile
    interval from a bootstrap stratified by group (frames resampled within their group), with
    the two-sided bootstrap p-value of "the mean is 0" (at least ``2 / resamples``):
    ``(mean, low, high, p)``."""
    import numpy as np

    arrays = [np.asarray(g, dtype=float) for g in groups if len(g)]
    if not arrays:
        return 0.0, -math.inf, math.inf, 1.0
    total = sum(len(a) for a in arrays)
    rng = np.random.default_rng(seed)
    sums = np.zeros(resamples)
    for a in arrays:
        sums += a[rng.integers(0, len(a), size=(resamples, len(a)))].sum(axis=1)
    boot = sums / total
    mean = float(sum(a.sum() for a in arrays) / total)
    low, high = (float(x) for x in np.percentile(boot, [2.5, 97.5]))
    # (count + 1) / (resamples + 1): no resample across 0 reads as p ~ 2 / resamples, not 0
    p = min(1.0, 2 * (min(int(np.sum(boot <= 0)), int(np.sum(boot >= 0))) + 1) / (resamples + 1))
    return mean, low, high, p


@dataclass(frozen=True)
class PooledMeans:
    """One comparison of mean scores pooled over groups (frames weighted alike)."""

    a: str
    b: str
    cells: tuple[PairedMeans, ...]

    @property
    def n(self) -> int:
        return sum(c.n for c in self.cells)

    @property
    def difference(self) -> float:
        return paired_bootstrap([c.differences for c in self.cells])[0]

    def interval(self) -> tuple[float, float]:
        return paired_bootstrap([c.differences for c in self.cells])[1:3]

    def p_value(self) -> float:
        return paired_bootstrap([c.differences for c in self.cells])[3]

    def sign(self) -> int:
        low, high = self.interval()
        return 1 if low > 0 else -1 if high < 0 else 0

    def text(self, unit: str = "groups", brief: bool = False) -> str:
        """``"pooled +0.40 [+0.10, +0.70] over 4 groups (paired on 120 frames, bootstrap
        p=0.01); apart in 2, in the same direction in 4"``; ``brief`` leaves out the parenthesis."""
        low, high = self.interval()
        sign = 1 if self.difference >= 0 else -1
        apart = sum(c.sign() != 0 for c in self.cells)
        same = sum(c.difference * sign > 0 for c in self.cells)
        unit = unit if len(self.cells) != 1 else unit.removesuffix("s")
        test = "" if brief else f" (paired on {self.n} frames, bootstrap p{p_text(self.p_value())})"
        return (f"pooled {self.difference:+.2f} [{low:+.2f}, {high:+.2f}] over {len(self.cells)} {unit}"
                f"{test}; apart in {apart}, in the same direction in {same}")
