"""Scene objects and camera frames on the AirSim backend.

:class:`SceneMarkers` spawns the target cube (marker 0) and the hiking blazes (1..K-1) as scene
objects (``simSpawnObject``), each with its own segmentation colour index, and moves or parks them
(``simSetObjectPose``); a hidden marker is parked far below the ground, as in the MuJoCo env.
:func:`decode_frame` turns ``simGetImages`` responses into a :class:`Frame` of the env's size.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.geometry import camera_intrinsics
from causalnav.sim.airsim.client import Simulator, import_client
from causalnav.sim.airsim.config import HIDDEN_POSITION, AirSimConfig
from causalnav.sim.airsim.frames import NedFrame, perspective_to_planar
from causalnav.sim.contract import Frame

#: Names of the spawned markers start with this (stale ones from an earlier run are removed).
MARKER_PREFIX = "causalnav_marker_"
#: Unreal console command that makes Cosys-AirSim rescan the scene for instance segmentation.
SEGMENTATION_REFRESH = "ke * ForceUpdateInstanceSegmentation"


class AirSimCamera:
    """The forward camera as tasks and the expert see it: ``size`` px, ``intrinsics()``."""

    def __init__(self, size: int, fov_deg: float) -> None:
        self.size = int(size)
        self.fov_deg = float(fov_deg)

    def intrinsics(self) -> NDArray[np.float64]:
        """Pinhole matrix K (3, 3) in px (square pixels, principal point at the centre)."""
        return camera_intrinsics(self.size, self.fov_deg)


class SceneMarkers:
    """The K markers as scene objects; positions are kept here in world m (NaN when hidden)."""

    def __init__(self, sim: Simulator, frame: NedFrame, config: AirSimConfig) -> None:
        self.sim, self.frame, self.config = sim, frame, config
        self.check_assets(sim, config)
        for stale in sim.scene_objects(f"{MARKER_PREFIX}.*"):
            sim.destroy(stale)
        parked = frame.to_global_ned(HIDDEN_POSITION)
        self.names: list[str] = []
        for i in range(config.n_markers):
            asset = config.target_asset if i == 0 else config.blaze_asset
            size = config.target_size if i == 0 else config.blaze_size
            name = sim.spawn(f"{MARKER_PREFIX}{i:02d}", asset, parked, size / config.asset_size)
            self.names.append(name)
            if config.marker_material is not None:
                sim.set_material(name, config.marker_material)
        self._pos = np.full((config.n_markers, 3), np.nan)
        #: whether every marker has its own segmentation colour (exact masks); see `_segment`
        self.segmented = self._segment()

    def _segment(self) -> bool:
        """Give marker ``k`` the segmentation colour index ``segmentation_id + k``. Cosys-AirSim
        segments only the meshes it found at start-up; if it does not know a spawned marker yet,
        its ``ForceUpdateInstanceSegmentation`` (run through Unreal's console) rescans the scene."""
        todo = list(enumerate(self.names))
        for attempt in range(2):
            todo = [(i, n) for i, n in todo
                    if not self.sim.set_segmentation_id(f".*{n}.*", self.config.segmentation_id + i)]
            if not todo or attempt:
                break
            self.sim.console(SEGMENTATION_REFRESH)
        return not todo

    @staticmethod
    def check_assets(sim: Simulator, config: AirSimConfig) -> None:
        """``ConfigError`` naming a marker asset the simulator's asset registry lacks."""
        assets = sim.assets()
        for role, asset in (("target_asset", config.target_asset), ("blaze_asset", config.blaze_asset)):
            if asset not in assets:
                shown = ", ".join(sorted(assets)[:12]) + (" ..." if len(assets) > 12 else "")
                raise ConfigError(
                    f"marker asset {asset!r} ({role}) is not in the scene's asset registry at {sim.address} "
                    f"({len(assets)} assets: {shown or 'none'}); give {role}= the name of a ~1 m cube mesh of "
                    "your Unreal project (and asset_size= its edge in m)"
                )

    @property
    def count(self) -> int:
        """K, the number of markers."""
        return len(self.names)

    def _check(self, index: int) -> int:
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < self.count:
            raise ConfigError(f"marker index {index!r} is out of range; allowed 0..{self.count - 1} (0 = target)")
        return int(index)

    def set(self, index: int, pos: Any) -> None:
        """Show marker ``index`` at world position ``pos`` (3,) m."""
        i = self._check(index)
        p = np.asarray(pos, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"marker position {pos!r} must be 3 finite world coordinates in m")
        self.sim.move_object(self.names[i], self.frame.to_global_ned(p))
        self._pos[i] = p

    def hide(self, index: int) -> None:
        """Park marker ``index`` below the ground."""
        i = self._check(index)
        self.sim.move_object(self.names[i], self.frame.to_global_ned(HIDDEN_POSITION))
        self._pos[i] = np.nan

    def positions(self) -> NDArray[np.float64]:
        """(K, 3) world m, NaN rows for hidden markers."""
        return self._pos.copy()

    def parked_positions(self) -> NDArray[np.float64]:
        """(K, 3) world m with hidden markers at their parking place (the ``mocap_pos`` layout)."""
        out = self._pos.copy()
        out[np.isnan(out[:, 0])] = HIDDEN_POSITION
        return out

    def is_marker(self, name: str) -> bool:
        """Whether a scene object name (a lidar label, a collision partner) is one of ours."""
        return name.startswith(MARKER_PREFIX) or name in self.names

    def destroy(self) -> None:
        """Remove the spawned markers from the scene."""
        for name in self.names:
            self.sim.destroy(name)
        self.names = []


@functools.lru_cache(maxsize=1)
def palette_colors() -> NDArray[np.uint8]:
    """Cosys-AirSim's segmentation palette (2,744,000, 3) uint8: colour index -> RGB (the
    client's ``simGetSegmentationColorMap``)."""
    return np.asarray(import_client().VehicleClient.simGetSegmentationColorMap(), dtype=np.uint8)


@functools.lru_cache(maxsize=1)
def _palette() -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The palette as (sorted packed RGB keys, their colour indices)."""
    colors = palette_colors().astype(np.int64)
    keys = (colors[:, 0] << 16) | (colors[:, 1] << 8) | colors[:, 2]
    order = np.argsort(keys, kind="stable")
    return keys[order], order.astype(np.int64)


def decode_segmentation(rgb: NDArray[np.uint8]) -> NDArray[np.int32]:
    """Colour indices (H, W) int32 of a segmentation image (H, W, 3); -1 off the palette."""
    keys, index = _palette()
    packed = (rgb[..., 0].astype(np.int64) << 16) | (rgb[..., 1].astype(np.int64) << 8) | rgb[..., 2]
    pos = np.clip(np.searchsorted(keys, packed), 0, keys.size - 1)
    return np.where(keys[pos] == packed, index[pos], -1).astype(np.int32)


def _pixels(response: Any, channels: int) -> NDArray[np.uint8]:
    h, w = int(response.height), int(response.width)
    data = np.frombuffer(response.image_data_uint8, dtype=np.uint8)
    if data.size != h * w * channels:
        raise ConfigError(f"the simulator sent {data.size} bytes for a {w}x{h} image ({response.message!r}); "
                          "is the camera's CaptureSettings entry for this image type set?")
    return data.reshape(h, w, channels)


def decode_frame(responses: list[Any], size: int, fov_deg: float) -> Frame:
    """A :class:`Frame` of ``size`` px from ``simGetImages`` responses (Scene, DepthPerspective,
    and optionally Segmentation, in that order).

    A capture ``k`` times larger than ``size`` is reduced by averaging ``k x k`` blocks (RGB) and
    by taking each block's centre pixel (depth, segmentation: the target's mask stays exact).
    """
    rgb = _pixels(responses[0], 3)
    d = responses[1]
    persp = np.asarray(d.image_data_float, dtype=np.float64)
    if persp.size != rgb.shape[0] * rgb.shape[1]:
        raise ConfigError(f"the simulator sent {persp.size} depth values for a {rgb.shape[1]}x{rgb.shape[0]} "
                          "image; give DepthPerspective (2) the Scene capture size")
    depth = perspective_to_planar(persp.reshape(rgb.shape[:2]), fov_deg)
    seg = decode_segmentation(_pixels(responses[2], 3)) if len(responses) > 2 else None
    k = rgb.shape[0] // size
    if k > 1:
        rgb = np.rint(rgb.reshape(size, k, size, k, 3).mean(axis=(1, 3))).astype(np.uint8)
        depth = np.ascontiguousarray(depth[k // 2::k, k // 2::k])
        seg = None if seg is None else np.ascontiguousarray(seg[k // 2::k, k // 2::k])
    else:
        rgb = rgb.copy()
    return Frame(rgb=rgb, depth=depth, seg=seg)
