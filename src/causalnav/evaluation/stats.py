"""Intervals for success rates and for comparing them."""

from __future__ import annotations

import math


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval ``(low, high)`` of a success rate, as fractions in [0, 1]
    (95% for the default ``z``); ``(0, 1)`` when ``n == 0``."""
    if n <= 0:
        return 0.0, 1.0
    if not 0 <= successes <= n:
        raise ValueError(f"successes={successes} must lie in 0..n={n}")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if successes == 0 else max(0.0, centre - half)  # exact at the ends (no 1e-17)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def newcombe_difference(a: float, a_interval: tuple[float, float], b: float,
                        b_interval: tuple[float, float]) -> tuple[float, float]:
    """95% interval of ``a - b`` for two independent rates, each given with its 95% Wilson
    interval (Newcombe 1998, Stat. Med. 17:873, method 10; the MOVER construction). Narrower
    than asking the two intervals not to overlap, which tests at about the 0.5% level."""
    (la, ua), (lb, ub) = a_interval, b_interval
    d = a - b
    return d - math.sqrt((a - la) ** 2 + (ub - b) ** 2), d + math.sqrt((ua - a) ** 2 + (b - lb) ** 2)


def intervals_overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether two intervals ``(low, high)`` share a point."""
    return a[0] <= b[1] and b[0] <= a[1]


class SuccessRate:
    """What every success count shows (mixed into the tables' rows): ``successes`` of ``n``
    trials, the rate, its 95% Wilson interval and ``"40% [25, 57]"``."""

    successes: int
    n: int

    @property
    def rate(self) -> float:
        return self.successes / self.n if self.n else float("nan")

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.n)

    def rate_text(self) -> str:
        lo, hi = self.interval
        return f"{100 * self.rate:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]"
