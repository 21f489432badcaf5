"""View-frustum culling: leave out of a frame every static visual the camera cannot see.

MuJoCo's renderer draws every geom of the scene it is given, whether or not it lies in the
camera's view: with the world's visuals merged per material and tile (``WorldSpec.tile_size``),
most tiles lie wholly outside the 90 degree view and cost vertex work in Mesa's software
rasteriser all the same. :class:`FrustumCuller` holds the world-frame bounding boxes of the
static visual geoms (group 1), computed once per model, and per frame says which boxes touch the
view frustum. The renderer moves the others to a geom group it does not draw for that one frame
(:meth:`FrustumCuller.hide_outside`), so `mjv_updateScene` leaves them out and the rest keep
their order.

Culling never changes a frame: a box that has all eight corners outside one plane of the
frustum holds nothing that can reach a pixel, and the geoms that stay are drawn in the same
order as without culling. The tests check RGB and depth bit for bit against the unculled
render.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco
import numpy as np
from numpy.typing import NDArray

#: The geom group of the static visuals (see docs/architecture.md).
STATIC_VISUAL_GROUP = 1
#: The group a culled geom sits in during one draw: never drawn by the camera, never hit by rays.
CULLED_GROUP = 5
#: Widening of the frustum's side planes (relative): boxes on the border are kept, never dropped.
SIDE_MARGIN = 1e-3

_SIGNS = np.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)])


class FrustumCuller:
    """The static visual geoms of `model` and a per-frame visibility test for a fixed camera.

    Args:
        model: compiled model; its group-1 geoms must hang on the world body (static).
        camera_id: the camera whose frustum is tested (square image, ``cam_fovy`` vertical).
        near: the camera's near plane, m.
    """

    def __init__(self, model: mujoco.MjModel, camera_id: int, near: float) -> None:
        self.model = model
        ids = np.nonzero((model.geom_group == STATIC_VISUAL_GROUP) & (model.geom_bodyid == 0))[0]
        self.geom_ids: NDArray[np.intp] = ids
        self.near = float(near)
        self.tan_half = math.tan(math.radians(float(model.cam_fovy[camera_id])) / 2.0) * (1.0 + SIDE_MARGIN)
        # world-frame corners (G, 8, 3) of each geom's box (geom frame centre + half sizes)
        aabb = np.asarray(model.geom_aabb[ids], np.float64).reshape(-1, 6)
        local = aabb[:, None, :3] + _SIGNS[None] * aabb[:, None, 3:]
        rot = np.empty((len(ids), 9))
        for k, q in enumerate(np.asarray(model.geom_quat[ids], np.float64)):
            mujoco.mju_quat2Mat(rot[k], q)
        rot = rot.reshape(-1, 3, 3)
        self.corners: NDArray[np.float64] = (np.einsum("gij,gkj->gki", rot, local)
                                             + np.asarray(model.geom_pos[ids], np.float64)[:, None])

    def __len__(self) -> int:
        return len(self.geom_ids)

    def visible(self, cam_pos: NDArray[np.float64], cam_rot: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``bool (G,)``: which geoms' boxes touch the frustum of a camera at world position
        ``cam_pos (3,)`` with orientation ``cam_rot (3, 3)`` (columns: x right, y up, z backward)."""
        c = (self.corners - cam_pos) @ cam_rot  # (G, 8, 3) camera frame
        depth = -c[..., 2]
        reach = self.tan_half * depth
        outside = ((depth < self.near).all(axis=1)
                   | (c[..., 0] < -reach).all(axis=1) | (c[..., 0] > reach).all(axis=1)
                   | (c[..., 1] < -reach).all(axis=1) | (c[..., 1] > reach).all(axis=1))
        return ~outside

    @contextmanager
    def hide_outside(self, cam_pos: NDArray[np.float64], cam_rot: NDArray[np.float64]) -> Iterator[NDArray[np.bool_]]:
        """Within the block, the geoms outside the frustum sit in :data:`CULLED_GROUP`; they go back
        to :data:`STATIC_VISUAL_GROUP` on exit. Yields the visibility mask."""
        keep = self.visible(cam_pos, cam_rot)
        groups = self.model.geom_group
        groups[self.geom_ids[~keep]] = CULLED_GROUP
        try:
            yield keep
        finally:
            groups[self.geom_ids] = STATIC_VISUAL_GROUP
