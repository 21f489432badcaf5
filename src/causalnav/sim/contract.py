"""What every causalnav env backend shares (numpy only: the MuJoCo env and AirSim-v0 use it).

- :data:`CONTROL_RATE_HZ`: the control (and recording) rate of every env;
- :class:`FlightEnv`: the env interface that tasks, pilots and the recorder use (a
  ``typing.Protocol``: any backend that has these members can host them), with :class:`Camera`
  and the ``info`` entries :data:`INFO_KEYS`;
- :class:`Task`: what the env needs from a scenario (``reset``, ``step``); it lives here, beside
  the env it is called by, so that ``sim`` imports nothing from ``tasks`` to type it (the
  registry of tasks, :func:`causalnav.tasks.protocol.make_task`, re-exports it);
- :class:`Frame`: one camera frame, RGB + metric depth (+ segmentation on request);
- :func:`check_action`: the action contract, ``(vx, vy, vz m/s world, yaw rad)``;
- :func:`check_image_size`: a square image side the cameras render;
- :data:`TARGET_SIZE_M` and :func:`check_marker_size`: the markers' default edge and its range
  (``env.set_marker_size``; tasks set the target's, ``collect --target-size``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from causalnav.errors import ConfigError

#: The control (and recording) rate of every causalnav env, Hz: one ``env.step`` is 50 ms.
CONTROL_RATE_HZ = 20

#: The default edge of the red target cube (and the hiking blazes), m; the paper's voxel is 1.0.
TARGET_SIZE_M = 0.5
#: The largest marker edge, m.
MAX_MARKER_SIZE_M = 5.0
#: The lidar's default range, m (the paper's 45 m): the farthest a target can be placed and its
#: line of sight checked, and the farthest the expert's map sees.
LIDAR_RANGE_M = 45.0


def check_marker_size(edge: object, what: str, hint: str = "") -> float:
    """``edge`` as a float when it is a marker edge in (0, :data:`MAX_MARKER_SIZE_M`] m, else
    ``ConfigError``: ``"<what> must be in (0, 5] m<hint>"`` (``what`` names the value)."""
    import math

    if isinstance(edge, bool) or not (isinstance(edge, int | float) and math.isfinite(edge)
                                       and 0.0 < edge <= MAX_MARKER_SIZE_M):
        raise ConfigError(f"{what} must be in (0, {MAX_MARKER_SIZE_M:g}] m{hint}")
    return float(edge)


#: What ``info`` holds after ``reset`` and every ``step``: ``position`` (3,) world m,
#: ``quaternion`` (4,) w x y z, ``velocity`` (3,) world m/s, ``yaw`` rad, ``collision`` bool,
#: ``step`` (control steps since reset), ``time`` (simulated s), ``world_seed`` (None without a
#: procedural world), ``episode_seed``; the task adds its own entries (``task``, ``phase``,
#: ``success``, ``task_failure``, ``distance`` m, ``marker`` (3,) world m, see
#: :mod:`causalnav.tasks`) and ``target`` (3,) while a target marker is shown.
INFO_KEYS = ("position", "quaternion", "velocity", "yaw", "collision", "step", "time", "world_seed",
             "episode_seed")


@runtime_checkable
class Task(Protocol):
    """What the env needs from a task. ``name`` is saved with every episode.

    The env calls ``task.reset(env, rng)`` after the world and the drone are placed, and
    ``task.step(env) -> (reward, terminated, info_update)`` after each control step; ``env`` is
    the unwrapped env (a :class:`FlightEnv`). The scenarios and their registry are in
    :mod:`causalnav.tasks` (``from causalnav.tasks.protocol import Task`` is this class).
    """

    name: str

    def reset(self, env: FlightEnv, rng: np.random.Generator) -> None:
        """Place markers for a new episode (``env`` is the unwrapped env)."""

    def step(self, env: FlightEnv) -> tuple[float, bool, dict[str, Any]]:
        """After one control step: (reward, terminated, extra info entries)."""


@runtime_checkable
class Camera(Protocol):
    """The forward camera as tasks and pilots see it."""

    #: image side, px (square images)
    size: int

    def intrinsics(self) -> np.ndarray:
        """Pinhole matrix K (3, 3) in px."""
        ...


@runtime_checkable
class FlightEnv(Protocol):
    """The unwrapped env as tasks, pilots and the recorder use it (``env.unwrapped``).

    ``CausalNavEnv`` (MuJoCo) and ``AirSimEnv`` (Cosys-AirSim) both satisfy it. Positions are
    world frame, metres (z up); angles radians. Ground truth (``world``: occupancy, clearance) is
    for placing the start and for reports only, never for a pilot; it is None where the backend
    has none (``procedural_world`` False: the seed only places the start).
    """

    #: the task the env was made with (None: no task)
    task: Task | None
    #: ground truth of a procedural world (``World``), or None
    world: Any
    #: seed of the loaded world, None without a procedural world
    world_seed: int | None
    #: seed of the current episode (``reset(seed=...)``)
    episode_seed: int | None
    #: whether ``reset(options={"world_seed": ...})`` picks a world
    procedural_world: bool

    @property
    def position(self) -> np.ndarray:
        """Drone position (3,), world m."""
        ...

    @property
    def yaw(self) -> float:
        """Drone heading, rad."""
        ...

    @property
    def time(self) -> float:
        """Simulated seconds since reset."""
        ...

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Flyable area ``(xmin, xmax, ymin, ymax)``, world m."""
        ...

    @property
    def max_obstacle_height(self) -> float:
        """Height of the tallest obstacle, m."""
        ...

    @property
    def control_rate_hz(self) -> float:
        """Control steps per simulated second (:data:`CONTROL_RATE_HZ`)."""
        ...

    @property
    def n_markers(self) -> int:
        """Number of marker slots (0 = the target)."""
        ...

    @property
    def camera(self) -> Camera:
        """The forward camera."""
        ...

    @property
    def target_geom_id(self) -> int:
        """Segmentation id of the target marker."""
        ...

    def set_marker(self, index: int, pos: np.ndarray) -> None:
        """Show marker ``index`` at ``pos`` (3,) world m."""
        ...

    def hide_marker(self, index: int) -> None:
        """Hide marker ``index``."""
        ...

    def set_marker_size(self, index: int, edge: float) -> None:
        """Make marker ``index`` a cube of ``edge`` m (until the next reset)."""
        ...

    def marker_positions(self) -> np.ndarray:
        """``(K, 3)`` world m, NaN rows for hidden markers."""
        ...

    def lidar_scan(self) -> np.ndarray:
        """One sweep's hit points ``(M, 3)``, world m."""
        ...

    def lidar_origin(self) -> np.ndarray:
        """Where the sweep starts (3,), world m."""
        ...

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera position (3,) world m and orientation (3, 3)."""
        ...

    def render_frame(self, segmentation: bool = False) -> Frame:
        """The camera's current view without weather."""
        ...

    def sim_state(self) -> dict[str, np.ndarray]:
        """``qpos``, ``qvel``, ``mocap_pos``: enough to re-render the step."""
        ...

    def camera_settings(self) -> dict[str, Any]:
        """The camera as stored with every episode (``fovy_deg``, ``pos``, ``quat``)."""
        ...

    def world_info(self) -> dict[str, Any]:
        """The world as stored with every episode."""
        ...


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
