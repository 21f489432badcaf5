"""`static-detour`: the static task with an obstacle between the start and the target.

On the plain static task the target is placed with a clear line of sight, so a blind pilot that
flies straight at it (its position from the simulator) reaches it almost always: the task does
not demand vision. Here the target is still seen at the start (part of the cube in the camera's
image, not hidden in its depth image), but the straight flight path from the drone to it passes
an obstacle closer than the drone's half span: flown straight, the drone's body clips the
obstacle. The expert, planning on its inflated lidar map, goes around it, and the target stays
in view most of the way (measured with the camera's segmentation at 64 px, 17-19 starts per
world: 83% of the expert's steps in either world, against 92% (forest) and 96% (neighborhood)
on ``static``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.geometry import project
from causalnav.planning.planner import PlannerConfig, plan_path
from causalnav.tasks.base import check_positive
from causalnav.tasks.protocol import register_task
from causalnav.tasks.rollout import NO_DETOUR_TARGET
from causalnav.tasks.static import (
    TARGET,
    StaticConfig,
    StaticTask,
    set_target_size,
    visible_free_targets,
)

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv


@dataclass(frozen=True)
class DetourConfig(StaticConfig):
    """:class:`StaticConfig` plus what makes the straight path blocked.

    The straight path is the segment from the drone's centre to the target's centre (world m).
    It counts as blocked when hit points of the initial lidar sweep on both sides of its height
    (within ``block_height + s * tan(block_slope_deg)`` m vertically, ``s`` m along it) lie
    within ``half_span + block_margin`` of it horizontally, between ``start_gap`` m from the
    start and ``target_gap`` m before the target (see :func:`path_clearance`).

    Attributes:
        half_span: half the drone's rotor-tip to rotor-tip width, m (the drone's collision box
            is 0.3 m wide).
        block_margin: metres added to ``half_span``: how far from the straight path a lidar hit
            may lie and still block it. Smaller: the straight flight collides more surely, but
            fewer starts have such a target.
        block_height: vertical reach of the test at the start, m.
        block_slope_deg: the vertical reach grows by the tangent of this angle per metre along
            the path (the lidar's rings are 4 degrees apart: the rings just above and below the
            path hit an obstacle that spans its height).
        start_gap: hits closer than this to the start (along the path) do not count, m: the
            obstacle must be ahead, where the camera sees it.
        target_gap: hits closer than this to the target (along the path) do not count, m: the
            obstacle must stand between the start and the target, not beside the goal.
        lateral_offsets: each candidate voxel is tried with the target moved sideways (across
            the view) by each of these, m (within the voxel: |offset| < half a voxel), so that
            more straight paths pass close to an obstacle's edge.
        min_visible: at least this many of the cube's 9 sample points (centre and corners)
            project into the image with nothing in front of them in the depth image.
        plan_attempts: candidates checked with the planner (on the placement map) before the
            placement fails with ``"no-detour-target"``.
        planner: settings of that check (the expert's defaults).
    """

    distance: tuple[float, float] = (6.0, 24.0)
    half_span: float = 0.15
    block_margin: float = 0.05
    block_height: float = 0.2
    block_slope_deg: float = 4.0
    start_gap: float = 3.0
    target_gap: float = 2.5
    lateral_offsets: tuple[float, ...] = (0.0, 0.15, -0.15, 0.3, -0.3, 0.45, -0.45)
    min_visible: int = 1
    plan_attempts: int = 8
    planner: PlannerConfig = field(default_factory=PlannerConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive(self, "half_span", "block_height", "start_gap", "target_gap", "plan_attempts")
        if not 0 <= self.block_slope_deg < 45:
            raise ConfigError(f"DetourConfig.block_slope_deg={self.block_slope_deg!r} must be in [0, 45) degrees")
        if not self.block_margin >= 0:
            raise ConfigError(f"DetourConfig.block_margin={self.block_margin!r} must be >= 0 m")
        if isinstance(self.min_visible, bool) or not isinstance(self.min_visible, int) or not 1 <= self.min_visible <= 9:
            raise ConfigError(f"DetourConfig.min_visible={self.min_visible!r} must be an integer in 1..9 "
                              "(of the cube's centre and 8 corners)")
        half = 0.5 * self.map.voxel_size
        if not self.lateral_offsets or not all(isinstance(o, int | float) and abs(o) < half
                                               for o in self.lateral_offsets):
            raise ConfigError(f"DetourConfig.lateral_offsets={self.lateral_offsets!r} must be a non-empty "
                              f"tuple of offsets (m) within +-{half:g} (half a voxel)")
        if isinstance(self.plan_attempts, bool) or not isinstance(self.plan_attempts, int):
            raise ConfigError(f"DetourConfig.plan_attempts={self.plan_attempts!r} must be an integer >= 1")


def path_clearance(
    start: NDArray[np.float64], targets: NDArray[np.float64], hits: NDArray[np.float64],
    *, height: float, slope: float, start_gap: float, target_gap: float, bin_length: float = 1.0,
    chunk: int = 128,
) -> NDArray[np.float64]:
    """How close an obstacle that spans the straight path's height comes to it, per path.

    For each straight path ``start (3,) -> targets (N, 3)`` (world m) the lidar hits
    ``hits (M, 3)`` between ``start_gap`` m from the start and ``target_gap`` m before the
    target (along the path) are split into those below and those above the path, within a
    vertical reach of ``height + slope * s`` m at ``s`` m along it (``slope``: the tangent of the
    lidar's ring spacing, so the rings just above and below the path both count). The result is,
    over stretches of ``bin_length`` m along the path, the smallest ``max(nearest below,
    nearest above)`` horizontal distance: an obstacle seen on both sides of the path's height
    (a trunk, a wall), not a fence top below it or an eave above it. ``(N,)`` m, inf where none.
    """
    start = np.asarray(start, dtype=np.float64).reshape(3)
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    out = np.full(targets.shape[0], np.inf)
    d = targets - start
    length = np.linalg.norm(d, axis=1)
    rel = np.asarray(hits, dtype=np.float64).reshape(-1, 3) - start
    if rel.shape[0] == 0 or targets.shape[0] == 0:
        return out
    # only hits that could lie near some path: within its horizontal range and height band
    far = float(length.max())
    z_lo = float(d[:, 2].min()) - height - slope * far
    z_hi = float(d[:, 2].max()) + height + slope * far
    keep = (np.linalg.norm(rel[:, :2], axis=1) <= far) & (rel[:, 2] >= z_lo) & (rel[:, 2] <= z_hi)
    rel = rel[keep]
    if rel.shape[0] == 0:
        return out
    n_bins = int(np.ceil(far / bin_length)) + 2
    for lo in range(0, targets.shape[0], chunk):
        u = d[lo:lo + chunk] / np.maximum(length[lo:lo + chunk, None], 1e-9)  # (n, 3)
        n = u.shape[0]
        along = u @ rel.T  # (n, M) m along each path
        off = rel[None, :, :] - along[:, :, None] * u[:, None, :]  # (n, M, 3)
        horiz = np.hypot(off[..., 0], off[..., 1])
        reach = height + slope * along
        inside = (along >= start_gap) & (along <= length[lo:lo + chunk, None] - target_gap)
        bins = np.clip(np.floor(along / bin_length).astype(np.int64), 0, n_bins - 1)
        rows = np.broadcast_to(np.arange(n)[:, None], along.shape)
        nearest = np.full((2, n, n_bins), np.inf)
        for side, mask in enumerate((inside & (off[..., 2] <= 0) & (off[..., 2] >= -reach),
                                     inside & (off[..., 2] >= 0) & (off[..., 2] <= reach))):
            np.minimum.at(nearest[side], (rows[mask], bins[mask]), horiz[mask])
        # an obstacle's hits above and below the path may fall in neighbouring stretches
        pad = np.full((n, 1), np.inf)
        above = np.minimum(nearest[1], np.minimum(np.hstack([pad, nearest[1][:, :-1]]),
                                                  np.hstack([nearest[1][:, 1:], pad])))
        out[lo:lo + chunk] = np.maximum(nearest[0], above).min(axis=1)
    return out


def shifted_targets(
    start: NDArray[np.float64], cells: NDArray[np.float64], offsets: tuple[float, ...]
) -> NDArray[np.float64]:
    """Target positions ``(N, K, 3)`` m: each voxel centre of ``cells (N, 3)`` moved by each of
    the ``K`` ``offsets`` (m) horizontally, across the direction from ``start (3,)`` to it."""
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 3)
    d = cells[:, :2] - np.asarray(start, dtype=np.float64)[:2]
    side = np.stack([-d[:, 1], d[:, 0], np.zeros(len(d))], axis=1)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-9)
    shift = np.asarray(offsets, dtype=np.float64)
    return cells[:, None, :] + shift[None, :, None] * side[:, None, :]


def visible_samples(
    env: FlightEnv, target: NDArray[np.float64], depth: NDArray[np.float32], half: float = 0.25
) -> int:
    """How many of the cube's centre and 8 corners (half-edge ``half`` m) project into the
    camera image with no surface in front of them in the depth image ``(H, W)`` m (rendered
    without the cube): 0 means the cube is not seen (compare
    :func:`causalnav.tasks.occlusion.hidden_in_camera`)."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    pts = np.concatenate([target[None], target + corners])
    cam, rot = env.camera_pose()
    uv = project(pts, cam, rot, env.camera.intrinsics())
    size = depth.shape[0]
    with np.errstate(invalid="ignore"):
        inside = np.all(np.isfinite(uv) & (uv >= 0) & (uv < size), axis=1)
    if not inside.any():
        return 0
    cols = np.floor(uv[inside, 0]).astype(int)
    rows = np.floor(uv[inside, 1]).astype(int)
    axial = -((pts[inside] - cam) @ rot)[:, 2]
    return int(np.sum(depth[rows, cols] >= axial - 0.3))


@register_task("static-detour")
class DetourTask(StaticTask):
    """Like ``static`` (same candidates, same success test), but the target lies in a free voxel
    of the camera frustum (moved sideways within it by one of ``lateral_offsets``) such that
    the straight path from the drone passes an obstacle of the initial lidar sweep closer than
    the drone's half span plus ``block_margin``, while the cube is seen past it in the camera's
    depth image and a path around it exists on the placement map (candidates in the static
    task's random order; the first that passes is used).

    The expert plans with ``keep_visible`` as on ``static``. Near the start that search usually
    finds nothing (the voxels next to the drone see the target only through the obstacle's
    voxel) and the expert falls back to its plain plan; measured, keep_visible on or off gives
    the same success and the same in-view fraction, so it is kept on for later re-plans.
    ``info["detour_clearance"]`` is the straight path's distance to the obstacle's lidar hits,
    m."""

    name = "static-detour"
    keep_visible = True

    def __init__(self, config: DetourConfig | None = None) -> None:
        super().__init__(config or DetourConfig())
        self.clearance: float | None = None

    def place(self, env: FlightEnv, rng: np.random.Generator) -> None:
        cfg: DetourConfig = self.config
        self.clearance = None
        self.target = None
        set_target_size(env, cfg)
        cand, _ = visible_free_targets(env, rng, cfg, self.placement_map)
        start = np.asarray(env.position, dtype=np.float64)
        targets = shifted_targets(start, cand, cfg.lateral_offsets)  # (N, K, 3)
        n, k = targets.shape[:2]
        clear = path_clearance(start, targets.reshape(-1, 3), self.scan, height=cfg.block_height,
                               slope=math.tan(math.radians(cfg.block_slope_deg)),
                               start_gap=cfg.start_gap, target_gap=cfg.target_gap).reshape(n, k)
        blocked = clear <= cfg.half_span + cfg.block_margin
        depth: NDArray[np.float32] | None = None
        attempts = 0
        for i in np.flatnonzero(blocked.any(axis=1)):
            if depth is None:
                depth = env.render_frame().depth  # the camera's view without the cube
            js = np.flatnonzero(blocked[i])
            seen = np.array([visible_samples(env, targets[i, j], depth) for j in js])
            if seen.max() < cfg.min_visible:
                continue
            # the offset where the cube is seen best; among those, the one passing farthest
            # from the obstacle (still within the threshold): the cube seen past its edge
            best = js[np.lexsort((-clear[i, js], -seen))[0]]
            attempts += 1
            if plan_path(self.placement_map, start, targets[i, best], cfg.planner).path is not None:
                self.target = targets[i, best].copy()
                self.clearance = float(clear[i, best])
                break
            if attempts >= cfg.plan_attempts:
                break
        if self.target is None:
            self.failure = NO_DETOUR_TARGET
            return
        env.set_marker(TARGET, self.target)
        self.goal = self.target
        self.face = self.target

    def info(self) -> dict[str, Any]:
        out = super().info()
        out["detour_clearance"] = self.clearance
        return out
