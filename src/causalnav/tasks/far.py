"""`static-far`: the static task at a longer range than it was trained on (the range test of
Chahine et al. 2023, "Robust flight navigation out of distribution with liquid neural networks").

The static task places its red cube 8 to 24 m away (:class:`~causalnav.tasks.static.StaticConfig`);
``static-far`` places it :data:`FAR_DISTANCE` (25 to 40 m) away, with everything else the same
(height, frustum margin, a clear line of sight on the initial lidar sweep). Its near fallback
(the static task tries targets from 3 m on when none is found from its lower bound) is the lower
bound itself: a far cell never flies a near target. Its cells are ``static-far-<weather>``
(``static-far-clear``); ``causalnav evaluate --target-distance LOW,HIGH`` sets the range of any
static cell instead.

What bounds the range (:func:`check_target_distance`): the lidar's range (45 m,
:class:`~causalnav.sim.lidar.LidarConfig`): the placement map and the expert's map are built
from lidar hits, so beyond it a target could not be checked for a clear line of sight or free
voxels, and the expert could not plan around what stands there; and the task's success radius
(1.5 m): a nearer target starts reached. The worlds (120 m or more a side, the drone starting
inside) and the camera (its far plane at 1.5 times the world's size) bound it less; placement
also needs the target inside the world's bounds, which fails more often the farther it is
(measured in the README).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from causalnav.errors import ConfigError
from causalnav.sim.contract import LIDAR_RANGE_M
from causalnav.tasks.protocol import register_task
from causalnav.tasks.static import StaticConfig, StaticTask

#: Target distance of the range test, (low, high) m: beyond the static task's 8-24 m.
FAR_DISTANCE = (25.0, 40.0)


def lidar_range_m() -> float:
    """The default lidar's range, m (45): the farthest a target can be placed and checked."""
    return float(LIDAR_RANGE_M)


def check_target_distance(distance: Sequence[float], success_radius: float | None = None,
                          lidar_range: float | None = None) -> tuple[float, float]:
    """``(low, high)`` m as floats, or ``ConfigError`` naming the range the world allows:
    ``success_radius < low <= high <= lidar_range`` (1.5 m and 45 m by default)."""
    radius = StaticConfig().success_radius if success_radius is None else float(success_radius)
    far = lidar_range_m() if lidar_range is None else float(lidar_range)
    allowed = (f"give LOW,HIGH in metres with {radius:g} < LOW <= HIGH <= {far:g} (beyond the "
               f"lidar's {far:g} m range the placement cannot check the target's line of sight "
               f"and the expert cannot plan; within the success radius {radius:g} m a flight "
               "starts at its goal); the static task's own range is 8,24, the range test's 25,40")
    try:
        lo, hi = (float(v) for v in distance)
    except (TypeError, ValueError):
        raise ConfigError(f"target distance {distance!r} is not two numbers: {allowed}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and radius < lo <= hi <= far):
        raise ConfigError(f"target distance {lo:g}-{hi:g} m is outside what the world allows: {allowed}")
    return lo, hi


def distance_options(distance: Sequence[float]) -> dict[str, object]:
    """The task options that fly a static task's target at ``distance`` (checked): the range, and
    the near fallback at its lower bound (no nearer target when none is found in range)."""
    lo, hi = check_target_distance(distance)
    return {"distance": (lo, hi), "near_fallback": lo}


@register_task("static-far")
class FarStaticTask(StaticTask):
    """The static task with its target :data:`FAR_DISTANCE` away (25-40 m)."""

    name = "static-far"

    def __init__(self, config: StaticConfig | None = None) -> None:
        config = config or StaticConfig(**distance_options(FAR_DISTANCE))  # type: ignore[arg-type]
        check_target_distance(config.distance, config.success_radius)
        super().__init__(config)


def parse_distance(text: str) -> tuple[float, float]:
    """``"25,40"`` -> ``(25.0, 40.0)`` (checked: :func:`check_target_distance`)."""
    parts = [p.strip() for p in str(text).replace(":", ",").split(",")]
    if len(parts) != 2:
        raise ConfigError(f"target distance {text!r}: write LOW,HIGH in metres, e.g. 25,40")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ConfigError(f"target distance {text!r}: write LOW,HIGH in metres, e.g. 25,40") from None
    return check_target_distance(values)
