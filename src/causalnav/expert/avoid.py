"""The avoid label: the direction to fly that the current frame explains near obstacles.

The target label (:func:`causalnav.data.labels.target_labels`) is the straight line to the
target: it never shows a detour. The expert's label does, but it steers by a lidar map and a
plan many metres ahead, past what the camera shows. The avoid label is computed from the
camera's own depth of the frame and the target's position only:

1. The depth image ``(H, W)`` (metres along the optical axis) is back-projected with the camera
   intrinsics and pose to points, expressed in the drone's heading frame (x forward, y left,
   z up; origin at the drone). Sky pixels lie at the far plane and drop out; points within
   :attr:`AvoidConfig.target_radius_m` of the target are the target cube, not an obstacle.
2. The *corridor* of a unit direction ``u`` is the cylinder of radius ``half_width_m`` (the
   drone's half span plus a margin) around the segment from the drone to ``L u``, with
   ``L = min(lookahead_m, distance to the target)``. It is free when no point lies in it
   (points nearer than ``min_range_m`` along ``u`` are left out: the camera cannot see the
   cylinder's first centimetres and the drone's own parts).
3. The label (:data:`KINDS`):

   - ``clear``: the target's corridor is free: the unit direction to the target;
   - ``detour``: it is blocked: the free candidate direction closest in angle to the target
     direction. The candidates are bearings every ``bearing_step_deg`` and elevations
     ``elevations_deg`` (above the heading's horizontal) whose ray lies in view, at least
     ``view_margin_deg`` inside the image's border (a corridor at the edge is half unseen);
   - ``turn``: no candidate is free: the horizontal sideways direction ``(0, +-1, 0)`` toward
     the half of the image with more free depth (mean depth clipped at ``lookahead_m``): the
     drone side-steps and, under the ``velocity`` yaw rule, turns to see the open side;
   - ``unseen``: the target's direction lies outside the view (by the margin): the frame
     cannot judge its corridor, so the label is the target direction (what the target label
     says);
   - ``none``: the record has no target: NaN.

The label is float32 ``(3,)``, unit, in the same frame and form as the target label. Its
settings are chosen by measurement on expert data (see :data:`DEFAULT_LOOKAHEAD_M`,
:data:`DEFAULT_MARGIN_M`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.geometry import heading_to_world, world_to_heading
from causalnav.sim.contract import TARGET_SIZE_M

__all__ = ["KINDS", "AvoidConfig", "AvoidLabel", "avoid_label", "corridor_free", "depth_points",
           "target_radius"]

#: The drone's half span, m (``DroneConfig.span`` 0.3 m: its collision box is this wide).
DRONE_HALF_SPAN_M = 0.15
#: Corridor length, m. Chosen on the recipe's expert data (docs of issue 27): at 6 m the
#: straight corridor is blocked in about a fifth of the frames with the target in view, the
#: lidar-truth straight line hits an obstacle within the corridor length in most of those, and
#: the expert flies 2 m/s, so 6 m is 3 s to go around.
DEFAULT_LOOKAHEAD_M = 6.0
#: Margin beside the half span, m: the expert's own flown direction keeps a corridor of
#: 0.15 + 0.25 m free in most frames (a wider one calls the expert's own path blocked).
DEFAULT_MARGIN_M = 0.25
#: The labels' kinds, by code.
KINDS = ("clear", "detour", "turn", "unseen", "none")
CLEAR, DETOUR, TURN, UNSEEN, NONE = range(len(KINDS))


def target_radius(target_size: float | None) -> float:
    """Radius (m) around the target whose depth points are the cube itself: its half diagonal
    plus 0.1 m (``target_size`` is the cube's edge, None: the default
    :data:`~causalnav.sim.contract.TARGET_SIZE_M` cube)."""
    edge = TARGET_SIZE_M if target_size is None else float(target_size)
    return edge * math.sqrt(3.0) / 2.0 + 0.1


@dataclass(frozen=True)
class AvoidConfig:
    """Settings of the avoid label (see the module docstring).

    Attributes:
        lookahead_m: corridor length D, m (shorter when the target is nearer).
        margin_m: added to the drone's half span (:data:`DRONE_HALF_SPAN_M`) for the corridor's
            radius, m.
        bearing_step_deg: spacing of the candidate bearings, degrees.
        elevations_deg: candidate elevations above the heading's horizontal, degrees.
        view_margin_deg: candidates (and the target) must lie this far inside the image.
        min_range_m: points nearer than this along a direction are left out, m.
        target_radius_m: depth points within this of the target are the target cube, m (None:
            :func:`target_radius` of the target's size).
        max_side: the depth image is min-pooled to at most this many pixels a side first.
    """

    lookahead_m: float = DEFAULT_LOOKAHEAD_M
    margin_m: float = DEFAULT_MARGIN_M
    bearing_step_deg: float = 2.0
    elevations_deg: tuple[float, ...] = field(default=(0.0, -10.0, 10.0, -20.0, 20.0))
    view_margin_deg: float = 4.0
    min_range_m: float = 0.2
    target_radius_m: float | None = None
    max_side: int = 64

    def __post_init__(self) -> None:
        for name in ("lookahead_m", "bearing_step_deg", "target_radius_m"):
            value = getattr(self, name)
            if name == "target_radius_m" and value is None:
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"avoid {name}={value!r}; use a positive number")
        for name in ("margin_m", "view_margin_deg", "min_range_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"avoid {name}={value!r}; use a number >= 0")
        if not self.elevations_deg or not all(-80 <= e <= 80 for e in self.elevations_deg):
            raise ConfigError(f"avoid elevations_deg={self.elevations_deg!r}; give one or more "
                              "elevations in [-80, 80] degrees")
        if isinstance(self.max_side, bool) or not isinstance(self.max_side, int) or self.max_side < 4:
            raise ConfigError(f"avoid max_side={self.max_side!r}; use an integer >= 4 (pixels)")

    @property
    def half_width_m(self) -> float:
        """The corridor's radius: the drone's half span plus the margin, m."""
        return DRONE_HALF_SPAN_M + self.margin_m

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["elevations_deg"] = list(self.elevations_deg)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> AvoidConfig:
        d = dict(d)
        if "elevations_deg" in d:
            d["elevations_deg"] = tuple(float(e) for e in d["elevations_deg"])
        return cls(**d)


@dataclass(frozen=True)
class AvoidLabel:
    """One record's avoid label: ``label`` float32 (3,) unit heading-frame direction (NaN for
    ``none``) and its ``kind`` code (an index of :data:`KINDS`)."""

    label: NDArray[np.float32]
    kind: int


def _pool_min(depth: NDArray[np.floating[Any]], max_side: int) -> tuple[NDArray[np.float64], int]:
    """Depth min-pooled by blocks of k x k pixels so that no side exceeds ``max_side``."""
    h, w = depth.shape
    k = max(1, math.ceil(max(h, w) / max_side))
    if k == 1:
        return np.asarray(depth, np.float64), 1
    hh, ww = h // k * k, w // k * k
    blocks = np.asarray(depth[:hh, :ww], np.float64).reshape(hh // k, k, ww // k, k)
    return blocks.min(axis=(1, 3)), k


def depth_points(depth: NDArray[np.floating[Any]], intrinsics: NDArray[np.float64],
                 cam_pos: NDArray[np.float64], cam_rot: NDArray[np.float64],
                 max_side: int = 64) -> NDArray[np.float64]:
    """World points ``(N, 3)`` of a depth image ``(H, W)`` (metres along the optical axis) seen
    by a camera at ``cam_pos (3,)`` with orientation ``cam_rot (3, 3)`` (columns: camera x
    right, y up, z backward; :mod:`causalnav.geometry`) and pinhole matrix ``intrinsics``.
    Min-pooled to at most ``max_side`` px a side first (each block at its centre)."""
    pooled, k = _pool_min(depth, max_side)
    rows, cols = np.indices(pooled.shape, dtype=np.float64)
    u, v = (cols + 0.5) * k, (rows + 0.5) * k  # pixel coordinates of the block centres
    z = pooled.ravel()
    x = (u.ravel() - intrinsics[0, 2]) / intrinsics[0, 0] * z
    y = -(v.ravel() - intrinsics[1, 2]) / intrinsics[1, 1] * z
    local = np.stack([x, y, -z], axis=1)
    return np.asarray(cam_pos, np.float64) + local @ np.asarray(cam_rot, np.float64).T


def corridor_free(points: NDArray[np.float64], directions: NDArray[np.float64], length: float,
                  half_width: float, min_range: float = 0.0) -> NDArray[np.bool_]:
    """``bool (C,)``: whether the corridor of each unit direction ``(C, 3)`` (a cylinder of
    radius ``half_width`` from ``min_range`` to ``length`` m along it, from the origin) holds
    none of ``points (N, 3)`` (same frame, relative to the origin)."""
    if not len(points):
        return np.ones(len(directions), bool)
    t = points @ directions.T  # (N, C) distance along each direction
    perp2 = (points * points).sum(axis=1)[:, None] - t * t
    inside = (t > min_range) & (t < length) & (perp2 < half_width * half_width)
    return ~inside.any(axis=0)


def _in_view(directions_world: NDArray[np.float64], cam_rot: NDArray[np.float64],
             tan_limit: float) -> NDArray[np.bool_]:
    local = directions_world @ np.asarray(cam_rot, np.float64)  # camera frame
    forward = -local[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = (forward > 0) & (np.abs(local[:, 0] / forward) < tan_limit) & (np.abs(local[:, 1] / forward) < tan_limit)
    return np.asarray(ok, bool)


def _candidates(config: AvoidConfig, half_fov: float) -> NDArray[np.float64]:
    reach = math.degrees(half_fov) + 10.0  # a tilted camera sees a little past its half view
    n = int(reach // config.bearing_step_deg)
    bearings = np.radians(config.bearing_step_deg * np.arange(-n, n + 1))  # 0 among them
    elevations = np.radians(np.asarray(config.elevations_deg, np.float64))
    b, e = np.meshgrid(bearings, elevations)
    b, e = b.ravel(), e.ravel()
    return np.stack([np.cos(e) * np.cos(b), np.cos(e) * np.sin(b), np.sin(e)], axis=1)


def avoid_label(depth: NDArray[np.floating[Any]] | Callable[[], NDArray[np.floating[Any]]],
                intrinsics: NDArray[np.float64],
                cam_pos: NDArray[np.float64], cam_rot: NDArray[np.float64],
                position: NDArray[np.float64], yaw: float, target: NDArray[np.float64],
                config: AvoidConfig | None = None, target_size: float | None = None) -> AvoidLabel:
    """The avoid label of one frame (see the module docstring).

    Args:
        depth: ``(H, W)`` metres along the optical axis (the env's ``obs["depth"]`` or
            ``render_frame().depth``), or a function rendering it, called only when the label
            needs it (not for ``unseen`` and ``none``).
        intrinsics: the camera's pinhole matrix ``(3, 3)`` in px.
        cam_pos, cam_rot: the camera's world pose (``env.camera_pose()``).
        position: the drone's world position ``(3,)``, m.
        yaw: the drone's heading, rad.
        target: the target's world position ``(3,)`` (NaN: none).
        target_size: the target cube's edge, m (None: the default cube), for the points that
            are the cube itself (unless ``config.target_radius_m`` is set).
    """
    config = config or AvoidConfig()
    target = np.asarray(target, np.float64)
    position = np.asarray(position, np.float64)
    to_target = world_to_heading((target - position)[None], np.array([float(yaw)]))[0]
    distance = float(np.linalg.norm(to_target))
    if not (np.isfinite(distance) and distance > 1e-6):
        return AvoidLabel(np.full(3, np.nan, np.float32), NONE)
    goal = to_target / distance
    size = round(2 * float(intrinsics[0, 2]))  # the principal point is at the centre
    half_fov = math.atan(0.5 * size / float(intrinsics[0, 0]))
    tan_limit = math.tan(max(half_fov - math.radians(config.view_margin_deg), 1e-3))
    yaw_arr = np.array([float(yaw)])
    if not _in_view(heading_to_world(goal[None], yaw_arr), cam_rot, tan_limit)[0]:
        return AvoidLabel(goal.astype(np.float32), UNSEEN)
    if callable(depth):
        depth = depth()
    length = min(config.lookahead_m, distance)
    r = config.half_width_m
    world = depth_points(depth, intrinsics, cam_pos, cam_rot, config.max_side)
    points = world_to_heading(world - position, yaw_arr)
    cube = config.target_radius_m if config.target_radius_m is not None else target_radius(target_size)
    reach2 = (length + r) ** 2
    keep = ((points * points).sum(axis=1) < reach2) & (
        ((points - to_target) ** 2).sum(axis=1) > cube ** 2)
    points = points[keep]
    if corridor_free(points, goal[None], length, r, config.min_range_m)[0]:
        return AvoidLabel(goal.astype(np.float32), CLEAR)
    cands = _candidates(config, half_fov)
    cands = cands[_in_view(heading_to_world(cands, np.full(len(cands), float(yaw))), cam_rot, tan_limit)]
    free = corridor_free(points, cands, length, r, config.min_range_m) if len(cands) else np.zeros(0, bool)
    if free.any():
        options = cands[free]
        best = options[int(np.argmax(options @ goal))]
        return AvoidLabel(best.astype(np.float32), DETOUR)
    clipped = np.minimum(np.asarray(depth, np.float64), config.lookahead_m)
    half = size // 2
    left = float(clipped[:, :half].mean()) >= float(clipped[:, size - half:].mean())
    return AvoidLabel(np.array([0.0, 1.0 if left else -1.0, 0.0], np.float32), TURN)
