"""Pure pursuit along a :class:`~causalnav.planning.spline.SplinePath`, tuned to the speed."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from causalnav.errors import ConfigError
from causalnav.planning.spline import SplinePath

_CONTROL_DT = 0.05  # s, one 20 Hz control step


@dataclass(frozen=True)
class PursuitConfig:
    """Pure-pursuit settings.

    Attributes:
        speed: cruise speed, m/s (the command's norm is never above it).
        lookahead_time: look-ahead distance = ``max(min_lookahead, speed * lookahead_time)``, s.
        min_lookahead: shortest look-ahead distance, m.
        slow_radius: within this distance (m) of the path's end the speed falls linearly to
            ``min_speed`` (and to zero over the last 0.5 m) so the drone arrives without
            overshooting.
        min_speed: speed near the end, m/s.
        search_window: how far ahead of the current progress (m) the nearest-point search looks;
            progress along the path never goes backwards.
    """

    speed: float = 2.0
    lookahead_time: float = 1.0
    min_lookahead: float = 1.5
    slow_radius: float = 3.0
    min_speed: float = 0.5
    search_window: float = 5.0

    def __post_init__(self) -> None:
        for name in ("speed", "lookahead_time", "min_lookahead", "search_window", "min_speed"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"pursuit {name}={getattr(self, name)!r} must be > 0")
        if self.min_speed > self.speed:
            raise ConfigError(f"min_speed={self.min_speed} must be <= speed={self.speed} (m/s)")
        if self.slow_radius < 0:
            raise ConfigError(f"slow_radius={self.slow_radius} must be >= 0 m")

    @property
    def lookahead(self) -> float:
        """Look-ahead distance in metres."""
        return max(self.min_lookahead, self.speed * self.lookahead_time)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


class PurePursuit:
    """Follows a path: each :meth:`step` gives the look-ahead point and a velocity command.

    ``set_path`` (a new or re-planned spline) restarts the progress at the path point nearest to
    the drone, as in the paper; afterwards progress advances monotonically.
    """

    def __init__(self, config: PursuitConfig | None = None) -> None:
        self.config = config or PursuitConfig()
        self.path: SplinePath | None = None
        self.progress = 0.0

    def set_path(self, path: SplinePath, position: ArrayLike) -> None:
        """Follow ``path`` from the point nearest to ``position (3,)`` m."""
        self.path = path
        self.progress = path.nearest_s(position)

    def lookahead_point(self, position: ArrayLike) -> NDArray[np.float64]:
        """Advance the progress to the point nearest ``position (3,)`` m and return the
        look-ahead point ``(3,)`` m on the path."""
        if self.path is None:
            raise ConfigError("PurePursuit has no path; call set_path(path, position) first")
        c = self.config
        self.progress = self.path.nearest_s(
            position, s_min=self.progress, s_max=self.progress + c.search_window
        )
        return self.path.at(self.progress + c.lookahead)

    def remaining(self) -> float:
        """Path length (m) left after the current progress."""
        return 0.0 if self.path is None else max(0.0, self.path.length - self.progress)

    def step(self, position: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return ``(lookahead (3,) m, velocity (3,) m/s world frame)`` for the drone at
        ``position``: towards the look-ahead point at the cruise speed, slowing near the end."""
        p = np.asarray(position, dtype=np.float64).reshape(3)
        look = self.lookahead_point(p)
        assert self.path is not None
        c = self.config
        to_end = float(np.linalg.norm(self.path.end - p))
        speed = c.speed
        if c.slow_radius > 0 and to_end < c.slow_radius and self.remaining() < c.slow_radius:
            # linear from cruise speed to min_speed at the end, then proportional within 0.5 m
            speed = c.min_speed + (c.speed - c.min_speed) * to_end / c.slow_radius
            speed = min(speed, c.min_speed * to_end / 0.5)
        delta = look - p
        dist = float(np.linalg.norm(delta))
        if dist < 1e-6:
            return look, np.zeros(3)
        return look, delta / dist * min(speed, dist / _CONTROL_DT)  # no overshoot in one step
