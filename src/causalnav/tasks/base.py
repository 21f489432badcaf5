"""What the paper's tasks share: the placement map, camera-frustum tests, the task state.

A task is the scenario: it places markers at ``reset(env, rng)`` (from an initial lidar sweep of
the env into its own placement map, never from the world's ground truth) and judges progress at
``step(env)``. The same task object serves every pilot: the expert reads its guidance
(:attr:`NavTask.goal`, :attr:`NavTask.face`, :attr:`NavTask.keep_visible`, :attr:`NavTask.route`,
see :mod:`causalnav.tasks.protocol`), a trained network only its images.

``step`` returns ``(reward, terminated, info)`` with ``info = {"task": name, "phase": int,
"success": bool, "task_failure": str | None, "distance": float, "marker": (3,)}`` (distance
to the goal in m; ``marker`` = the point to face, world m, absent when there is none); reward is
1.0 each time a marker is reached (and at the chase's end), else 0.0. A placement that fails (no
valid target in view) leaves :attr:`NavTask.failure` set (e.g. ``"no-target"``) and terminates
at the first step.

What a task uses of the env (so any backend with these can host it): ``position``, ``yaw``,
``time``, ``bounds``, ``max_obstacle_height``, ``n_markers``, ``set_marker``, ``hide_marker``,
``marker_positions()``, ``lidar_scan()``, ``lidar_origin()``, ``camera.size``,
``camera.intrinsics()``, ``camera_pose()`` and ``render_frame()``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, fields
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.geometry import half_fov, project
from causalnav.planning.spline import SplinePath
from causalnav.planning.voxel_map import MapConfig, VoxelMap

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv


def check_positive(owner: object, *names: str) -> None:
    """Raise ``ConfigError`` unless every named field of the dataclass ``owner`` is > 0."""
    for name in names:
        value = getattr(owner, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{type(owner).__name__}.{name}={value!r} must be a positive number")


def check_range(owner: object, name: str, low_ok: float = 0.0) -> None:
    """Raise ``ConfigError`` unless the (low, high) field ``name`` has low_ok <= low <= high."""
    lo, hi = getattr(owner, name)
    if not low_ok <= lo <= hi:
        raise ConfigError(
            f"{type(owner).__name__}.{name}={(lo, hi)!r} must be (low, high) with {low_ok} <= low <= high"
        )


def config_dict(config: object) -> dict[str, Any]:
    """A JSON-able dict of a (nested) config dataclass, tuples as lists."""
    def plain(v: Any) -> Any:
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        return v

    return {f.name: plain(v) for f, v in zip(fields(config), asdict(config).values(), strict=True)}  # type: ignore[arg-type]


def camera_view(env: FlightEnv) -> tuple[NDArray[np.float64], float]:
    """Camera position ``(3,)`` m (world) and the half field of view (rad; square image)."""
    pos, _ = env.camera_pose()
    return np.array(pos, dtype=np.float64), half_fov(env.camera.size, env.camera.intrinsics())


def project_to_camera(env: FlightEnv, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pixel coordinates ``(N, 2)`` of world points ``(N, 3)`` in the env's camera (NaN behind)."""
    pos, rot = env.camera_pose()
    return project(points, pos, rot, env.camera.intrinsics())


def in_frustum(env: FlightEnv, points: NDArray[np.float64], margin: float = 0.1) -> NDArray[np.bool_]:
    """Which world points ``(N, 3)`` project inside the camera image, keeping ``margin``
    (fraction of the image side) from its edges, ``(N,)`` bool."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    uv = project_to_camera(env, pts)
    size = float(env.camera.size)
    lo, hi = margin * size, (1.0 - margin) * size
    with np.errstate(invalid="ignore"):
        return np.all((uv >= lo) & (uv <= hi), axis=1)


class NavTask:
    """Base class of the registered tasks: state and the info/termination bookkeeping.

    Subclasses set :attr:`name`, implement :meth:`place` (markers at reset) and
    :meth:`progress` (after each step; returns the reward).
    """

    name: ClassVar[str] = ""
    #: the expert keeps the target in sight while planning (static task)
    keep_visible: ClassVar[bool] = False

    def __init__(self, config: Any) -> None:
        self.config = config
        #: the task's own lidar map, filled by the initial sweep and used only for placement
        self.placement_map: VoxelMap = VoxelMap()
        self.failure: str | None = None
        self.phase = 0
        self.success = False
        self.goal: NDArray[np.float64] | None = None  # where the expert plans to, (3,) m
        self.face: NDArray[np.float64] | None = None  # what the camera faces, (3,) m
        self.route: SplinePath | None = None  # a fixed path (chase), else None
        #: plan to any free voxel within this distance (m) of the goal (a marker on a surface)
        self.goal_radius: float | None = None
        self.n_phases = 1
        self.scan: NDArray[np.float64] = np.empty((0, 3))  # the initial lidar sweep, (M, 3) m
        self.distance = math.nan  # to the goal, m (updated each step)

    # ----------------------------------------------------------------- Task protocol
    def reset(self, env: FlightEnv, rng: np.random.Generator) -> None:
        """Take an initial lidar sweep into a fresh placement map and place the markers
        (``rng``-seeded)."""
        map_cfg: MapConfig = getattr(self.config, "map", MapConfig())
        self.placement_map = map_cfg.build()
        self.failure = None
        self.phase = 0
        self.success = False
        self.goal = None
        self.face = None
        self.route = None
        for i in range(env.n_markers):
            env.hide_marker(i)
        self.scan = np.asarray(env.lidar_scan(), dtype=np.float64).copy()
        self.placement_map.insert(self.scan)
        self.place(env, rng)
        self.distance = self.goal_distance(env)

    def step(self, env: FlightEnv) -> tuple[float, bool, dict[str, Any]]:
        """Judge the new state: ``(reward, terminated, info)`` (see the module docstring)."""
        reward = 0.0
        if self.failure is None and not self.success:
            reward = self.progress(env)
        self.distance = self.goal_distance(env)
        terminated = self.success or self.failure is not None
        return reward, terminated, self.info()

    def info(self) -> dict[str, Any]:
        """The task's entries of the env's ``info``."""
        out: dict[str, Any] = {"task": self.name, "phase": int(self.phase),
                               "success": bool(self.success), "task_failure": self.failure,
                               "distance": float(self.distance)}
        if self.face is not None:
            out["marker"] = np.array(self.face, dtype=np.float64)
        return out

    def goal_distance(self, env: FlightEnv) -> float:
        """Distance (m) from the drone to what the task is judged on (the current goal); NaN
        when there is none."""
        if self.goal is None:
            return math.nan
        return float(np.linalg.norm(np.asarray(env.position) - self.goal))

    def to_dict(self) -> dict[str, Any]:
        """The task's name and config, JSON-able (stored with every episode)."""
        return {"name": self.name, "config": config_dict(self.config)}

    # ----------------------------------------------------------------- for subclasses
    def place(self, env: FlightEnv, rng: np.random.Generator) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def progress(self, env: FlightEnv) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def marker_positions(self, env: FlightEnv) -> NDArray[np.float64]:
        """All marker positions ``(K, 3)`` m, NaN rows for hidden ones."""
        return np.asarray(env.marker_positions(), dtype=np.float64)


def clear_of_lidar(vmap: VoxelMap, cells: NDArray[np.float64], clearance: int) -> NDArray[np.bool_]:
    """Which voxel centres ``(M, 3)`` m have no lidar voxel within ``clearance`` voxels
    horizontally and within the map's inflation vertically, ``(M,)`` bool."""
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 3)
    extra = max(0, clearance - vmap.inflation)
    r = np.arange(-extra, extra + 1, dtype=np.float64) * vmap.voxel_size
    ring = np.stack(np.meshgrid(r, r, [0.0], indexing="ij"), axis=-1).reshape(-1, 3)
    pts = (cells[:, None, :] + ring[None]).reshape(-1, 3)
    return ~vmap.occupied(pts).reshape(cells.shape[0], ring.shape[0]).any(axis=1)


def sample_view_candidates(
    env: FlightEnv,
    rng: np.random.Generator,
    n: int,
    distance: tuple[float, float],
    height: tuple[float, float],
    vmap: VoxelMap,
) -> NDArray[np.float64]:
    """``(n, 3)`` random voxel centres (m) in front of the drone: horizontal distance in
    ``distance`` (m), bearing within the camera's horizontal field of view, height above the
    ground in ``height`` (m), inside the world bounds, in rng order (duplicates removed)."""
    pos = np.asarray(env.position, dtype=np.float64)
    _, half = camera_view(env)
    yaw = float(env.yaw)
    r = rng.uniform(*distance, size=n)
    a = yaw + rng.uniform(-half, half, size=n)
    z = rng.uniform(*height, size=n)
    pts = np.stack([pos[0] + r * np.cos(a), pos[1] + r * np.sin(a), z], axis=1)
    pts = np.rint(pts / vmap.voxel_size) * vmap.voxel_size
    xmin, xmax, ymin, ymax = env.bounds
    inside = (pts[:, 0] > xmin) & (pts[:, 0] < xmax) & (pts[:, 1] > ymin) & (pts[:, 1] < ymax)
    pts = pts[inside & (pts[:, 2] >= height[0] - 1e-9)]
    _, first = np.unique(pts, axis=0, return_index=True)
    return pts[np.sort(first)]
