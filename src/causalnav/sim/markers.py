"""Markers: the red target cube (index 0) and hiking blazes (1..K-1) as mocap bodies.

Each marker is a mocap body with one box geom in group 2 (`contype=0 conaffinity=0`): drawn by the
camera, exact in segmentation, invisible to the lidar and to collisions. Markers are moved or hidden
between steps; a hidden marker is parked far below the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from causalnav.errors import ConfigError
from causalnav.sim.contract import TARGET_SIZE_M, check_marker_size

TARGET_GEOM = "target"
#: Where hidden markers are parked (below the ground, outside any camera frustum).
HIDDEN_POSITION = (0.0, 0.0, -1000.0)


@dataclass(frozen=True)
class MarkerConfig:
    """Marker set of the scene.

    Attributes:
        n_blazes: hiking blazes after the target (marker indices 1..n_blazes).
        target_size: edge of the target cube in m.
        blaze_size: edge of a blaze cube in m.
        target_rgba: colour of the target cube.
        blaze_rgba: colour of the blazes (the paper puts a red cube on each hiking marker).
    """

    n_blazes: int = 6
    target_size: float = TARGET_SIZE_M
    blaze_size: float = TARGET_SIZE_M
    target_rgba: tuple[float, float, float, float] = (0.9, 0.02, 0.02, 1.0)
    blaze_rgba: tuple[float, float, float, float] = (0.9, 0.02, 0.02, 1.0)

    def __post_init__(self) -> None:
        if not isinstance(self.n_blazes, int) or not 0 <= self.n_blazes <= 64:
            raise ConfigError(f"MarkerConfig.n_blazes={self.n_blazes!r} must be an integer in [0, 64]")
        for name in ("target_size", "blaze_size"):
            check_marker_size(getattr(self, name), f"MarkerConfig.{name}={getattr(self, name)!r}")

    @property
    def count(self) -> int:
        """K, the number of markers (target + blazes)."""
        return 1 + self.n_blazes


def marker_name(index: int) -> str:
    """Name of the mocap body of marker `index`."""
    return "target_body" if index == 0 else f"blaze_{index}"


def add_markers(spec: mujoco.MjSpec, config: MarkerConfig) -> None:
    """Add the K marker mocap bodies (all hidden) to `spec`."""
    for i in range(config.count):
        body = spec.worldbody.add_body(name=marker_name(i), mocap=True, pos=list(HIDDEN_POSITION))
        size = config.target_size if i == 0 else config.blaze_size
        rgba = config.target_rgba if i == 0 else config.blaze_rgba
        body.add_geom(name=TARGET_GEOM if i == 0 else f"blaze_{i}_geom", type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=[size / 2.0] * 3, rgba=list(rgba), contype=0, conaffinity=0, group=2)


class Markers:
    """Place, move and hide the markers of a compiled model (changes `data.mocap_pos`)."""

    def __init__(self, model: mujoco.MjModel, config: MarkerConfig) -> None:
        self.config = config
        self.mocap_ids = np.array([model.body_mocapid[model.body(marker_name(i)).id] for i in range(config.count)])
        self.geom_ids = np.array([model.body_geomadr[model.body(marker_name(i)).id] for i in range(config.count)])
        self.visible = np.zeros(config.count, bool)

    @property
    def count(self) -> int:
        """K, the number of markers."""
        return self.config.count

    def _check(self, index: int) -> int:
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < self.count:
            raise ConfigError(f"marker index {index!r} is out of range; allowed 0..{self.count - 1} (0 = target)")
        return int(index)

    def set(self, data: mujoco.MjData, index: int, pos: np.ndarray) -> None:
        """Show marker `index` at world position `pos` (3,) m."""
        i = self._check(index)
        p = np.asarray(pos, np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"marker position {pos!r} must be 3 finite world coordinates in m")
        data.mocap_pos[self.mocap_ids[i]] = p
        self.visible[i] = True

    def hide(self, data: mujoco.MjData, index: int) -> None:
        """Hide marker `index`."""
        i = self._check(index)
        data.mocap_pos[self.mocap_ids[i]] = HIDDEN_POSITION
        self.visible[i] = False

    def set_size(self, model: mujoco.MjModel, index: int, edge: float) -> None:
        """Make marker ``index`` a cube of ``edge`` m (what the camera draws and segments)."""
        i = self._check(index)
        edge = check_marker_size(edge, f"marker size {edge!r}")
        gid = self.geom_ids[i]
        model.geom_size[gid] = edge / 2.0
        model.geom_rbound[gid] = math.sqrt(3.0) * edge / 2.0

    def reset_sizes(self, model: mujoco.MjModel) -> None:
        """Every marker back to the size of the marker config."""
        for i in range(self.count):
            self.set_size(model, i, self.config.target_size if i == 0 else self.config.blaze_size)

    def hide_all(self, data: mujoco.MjData) -> None:
        """Hide every marker."""
        for i in range(self.count):
            self.hide(data, i)

    def positions(self, data: mujoco.MjData) -> np.ndarray:
        """Marker positions (K, 3) in m, NaN rows for hidden markers."""
        pos = data.mocap_pos[self.mocap_ids].copy()
        pos[~self.visible] = np.nan
        return pos

    def sync_from(self, data: mujoco.MjData) -> None:
        """Recompute visibility from `data.mocap_pos` (after restoring a saved state)."""
        self.visible = data.mocap_pos[self.mocap_ids][:, 2] > HIDDEN_POSITION[2] / 2.0
