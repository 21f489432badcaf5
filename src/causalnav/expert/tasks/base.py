"""What the paper's tasks share: the initial lidar map, camera-frustum tests, the task state.

A task is the scenario: it places markers at ``reset(env, rng)`` (from an initial lidar sweep of
the env, never from the world's ground truth) and judges progress at ``step(env)``. The same task
object serves the expert (which also reads :attr:`NavTask.goal`, :attr:`NavTask.face`,
:attr:`NavTask.keep_visible` and, for the chase, :attr:`NavTask.route`) and, later, a trained
network flying in its place.

``step`` returns ``(reward, terminated, info)`` with ``info = {"task": name, "phase": int,
"success": bool, "task_failure": str | None}``; reward is 1.0 each time a marker is reached (and
at the chase's end), else 0.0. A placement that fails (no valid target in view) leaves
:attr:`NavTask.failure` set (e.g. ``"no-target"``) and terminates at the first step.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.expert.spline import SplinePath
from causalnav.expert.voxel_map import VoxelMap


@dataclass(frozen=True)
class MapConfig:
    """The lidar voxel cache (paper: 1 m voxels, LRU of 100,000 entries)."""

    voxel_size: float = 1.0
    capacity: int = 100_000
    inflation: int = 1

    def build(self) -> VoxelMap:
        """A new empty :class:`VoxelMap` with these settings (validated there)."""
        return VoxelMap(self.voxel_size, self.capacity, self.inflation)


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


def camera_view(env: Any) -> tuple[NDArray[np.float64], float]:
    """Camera position ``(3,)`` m (world) and the half field of view (rad; square image)."""
    cam = env.camera
    data = env.data
    pos = np.array(data.cam_xpos[cam.camera_id], dtype=np.float64)
    k = cam.intrinsics()
    half = math.atan(0.5 * cam.size / k[0, 0])
    return pos, half


def in_frustum(env: Any, points: NDArray[np.float64], margin: float = 0.1) -> NDArray[np.bool_]:
    """Which world points ``(N, 3)`` project inside the camera image, keeping ``margin``
    (fraction of the image side) from its edges, ``(N,)`` bool."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    uv = env.camera.project(env.data, pts)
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
        self.vmap: VoxelMap = VoxelMap()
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

    # ----------------------------------------------------------------- Task protocol
    def reset(self, env: Any, rng: np.random.Generator) -> None:
        """Take an initial lidar sweep into a fresh map and place the markers (``rng``-seeded)."""
        map_cfg: MapConfig = getattr(self.config, "map", MapConfig())
        self.vmap = map_cfg.build()
        self.failure = None
        self.phase = 0
        self.success = False
        self.goal = None
        self.face = None
        self.route = None
        for i in range(env.n_markers):
            env.hide_marker(i)
        self.scan = np.asarray(env.lidar_scan(), dtype=np.float64).copy()
        self.vmap.insert(self.scan)
        self.place(env, rng)

    def step(self, env: Any) -> tuple[float, bool, dict[str, Any]]:
        """Judge the new state: ``(reward, terminated, info)`` (see the module docstring)."""
        reward = 0.0
        if self.failure is None and not self.success:
            reward = self.progress(env)
        terminated = self.success or self.failure is not None
        return reward, terminated, self.info()

    def info(self) -> dict[str, Any]:
        """The task's entries of the env's ``info``."""
        return {"task": self.name, "phase": int(self.phase), "success": bool(self.success),
                "task_failure": self.failure}

    def to_dict(self) -> dict[str, Any]:
        """The task's name and config, JSON-able (stored with every episode)."""
        return {"name": self.name, "config": config_dict(self.config)}

    # ----------------------------------------------------------------- for subclasses
    def place(self, env: Any, rng: np.random.Generator) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def progress(self, env: Any) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def marker_positions(self, env: Any) -> NDArray[np.float64]:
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
    env: Any,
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
    xmin, xmax, ymin, ymax = env.world.bounds
    inside = (pts[:, 0] > xmin) & (pts[:, 0] < xmax) & (pts[:, 1] > ymin) & (pts[:, 1] < ymax)
    pts = pts[inside & (pts[:, 2] >= height[0] - 1e-9)]
    _, first = np.unique(pts, axis=0, return_index=True)
    return pts[np.sort(first)]
