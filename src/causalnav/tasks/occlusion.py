"""`occlusion`: the static task with the target hidden behind an obstacle at the start, or (where
nothing in view can hide it) taken out of view for a while on the way."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.geometry import project
from causalnav.tasks.protocol import register_task
from causalnav.tasks.rollout import NO_OCCLUDED_TARGET
from causalnav.tasks.static import TARGET, StaticConfig, StaticTask

if TYPE_CHECKING:
    from causalnav.sim.contract import FlightEnv

#: sideways offsets (m) of the view points from which a hidden target must be in sight
LATERAL_OFFSETS = (3.0, -3.0, 6.0, -6.0, 10.0, -10.0)
START_HIDDEN = "start-hidden"
HIDDEN_WINDOW = "hidden-window"


@dataclass(frozen=True)
class OcclusionConfig(StaticConfig):
    """:class:`StaticConfig` plus the fallback occlusion.

    Attributes:
        hide_window: when no free voxel in view is hidden behind an obstacle, a visible target
            is used and removed from the scene from ``hide_window[0]`` to ``hide_window[1]``
            seconds after the start (it "leaves view" on the way); None disables the fallback
            (placement then fails with ``"no-occluded-target"``).
    """

    hide_window: tuple[float, float] | None = (1.0, 3.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.hide_window is not None and not 0.0 <= self.hide_window[0] < self.hide_window[1]:
            raise ConfigError(
                f"OcclusionConfig.hide_window={self.hide_window!r} must be (start, end) seconds "
                "with 0 <= start < end, or None"
            )


def hidden_in_camera(
    env: FlightEnv, target: NDArray[np.float64], depth: NDArray[np.float32], half: float = 0.25
) -> bool:
    """True when a surface lies in front of the cube (centre and 8 corners, half-edge ``half``
    m) in the camera's depth image ``(H, W)`` m: the cube would not be seen."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    pts = np.concatenate([target[None], target + corners])
    cam, rot = env.camera_pose()
    uv = project(pts, cam, rot, env.camera.intrinsics())
    if not np.all(np.isfinite(uv)):
        return False
    size = depth.shape[0]
    cols = np.clip(np.floor(uv[:, 0]).astype(int), 0, size - 1)
    rows = np.clip(np.floor(uv[:, 1]).astype(int), 0, size - 1)
    axial = -((pts - cam) @ rot)[:, 2]
    return bool(np.all(depth[rows, cols] < axial - 0.3))


@register_task("occlusion")
class OcclusionTask(StaticTask):
    """Like ``static`` (same placement rules and success test), but the target is chosen among
    the free voxels in the camera frustum whose line of sight from the camera is blocked by a
    lidar voxel, yet in sight from a point 3-10 m to the side of the start (free, reached from
    the start in a straight line through free voxels): it starts hidden behind an obstacle and
    comes into view on the way. The camera's depth image confirms it: a surface lies in front
    of the cube's centre and corners. Where no such voxel exists, a visible target is removed
    from the scene during ``hide_window`` (see :class:`OcclusionConfig`). The expert does not
    keep the target in sight while planning. ``info["occlusion"]`` says which kind was used and
    ``info["target_hidden"]`` whether the flight has flown with the target hidden so far (from
    the start, or once the hide window began)."""

    name = "occlusion"
    keep_visible = False

    def __init__(self, config: OcclusionConfig | None = None) -> None:
        super().__init__(config or OcclusionConfig())
        self.occlusion: str | None = None
        self._start: NDArray[np.float64] | None = None
        self.was_hidden = False

    def choose(self, env: FlightEnv, candidates: NDArray[np.float64], sight: NDArray[np.bool_]) -> int | None:
        depth: NDArray[np.float32] | None = None
        for i in np.flatnonzero(~sight):
            if not self._seen_from_aside(candidates[i]):
                continue
            if depth is None:
                depth = env.render_frame().depth  # the camera's view without the cube
            if hidden_in_camera(env, candidates[i], depth):
                self.occlusion = START_HIDDEN
                return int(i)
        if getattr(self.config, "hide_window", None) is not None and sight.any():
            self.occlusion = HIDDEN_WINDOW
            return int(np.flatnonzero(sight)[0])
        self.occlusion = None
        return None

    def _seen_from_aside(self, target: NDArray[np.float64]) -> bool:
        """A hidden target must be in sight from a point a few metres to the side of the start
        (so it lies behind an obstacle, not inside one the lidar saw only from the front)."""
        assert self._start is not None
        d = target[:2] - self._start[:2]
        side = np.array([-d[1], d[0], 0.0]) / max(float(np.linalg.norm(d)), 1e-9)
        for offset in LATERAL_OFFSETS:
            view = self._start + offset * side
            if not self.placement_map.occupied(view[None], inflation=0)[0] and self.placement_map.segment_free(
                self._start, view, inflation=0
            ) and self.placement_map.segment_free(view, target, inflation=0):
                return True
        return False

    def place(self, env: FlightEnv, rng: np.random.Generator) -> None:
        self._start = np.asarray(env.position, dtype=np.float64)
        self.occlusion = None
        super().place(env, rng)
        self.was_hidden = self.occlusion == START_HIDDEN
        if self.failure is not None:
            self.failure = NO_OCCLUDED_TARGET

    def progress(self, env: FlightEnv) -> float:
        if self.occlusion == HIDDEN_WINDOW and self.target is not None:
            lo, hi = self.config.hide_window
            if lo <= float(env.time) < hi:
                env.hide_marker(TARGET)
                self.was_hidden = True
            else:
                env.set_marker(TARGET, self.target)
        return super().progress(env)

    def info(self) -> dict[str, Any]:
        out = super().info()
        out["occlusion"] = self.occlusion
        out["occluded_at_start"] = self.occlusion == START_HIDDEN
        out["target_hidden"] = bool(self.was_hidden)
        return out
