"""View-frustum culling: leave out of a frame every geom the camera cannot see.

MuJoCo's renderer draws every geom of the scene it is given, whether or not it lies in the
camera's view: with the world's visuals merged per material and tile (``WorldSpec.tile_size``),
most tiles lie wholly outside the 90 degree view and cost vertex work in Mesa's software
rasteriser all the same. :class:`FrustumCuller` holds the bounding boxes of two kinds of geoms:

- the static visuals (group 1, on the world body), as world-frame boxes computed once per model,
  tested against the view frustum every frame;
- the geoms on the camera's own body (the drone's hull, arms and rotors), which move with the
  camera: whether they can reach a pixel is decided once, in the camera's frame. None of the
  drone's parts shows in its forward camera, and the four transparent rotors cost about 0.4 ms
  of every frame at 64 px.

Per frame the renderer moves the geoms outside the view to a geom group it does not draw
(:meth:`FrustumCuller.hide_outside`), so `mjv_updateScene` leaves them out and the rest keep
their order.

Culling never changes a frame: a box that lies wholly on the outer side of one plane of the
frustum holds nothing that can reach a pixel, and the geoms that stay are drawn in the same order
as without culling. The tests check RGB, depth and segmentation bit for bit against the unculled
render. The test is the exact box-against-plane test, written for all boxes and the five planes at
once (a box is outside a plane when the nearest point of the box is): a few small array products
per frame.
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


def _boxes(model: mujoco.MjModel, ids: NDArray[np.intp]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centres (G, 3) and half axes (G, 3, 3) (rows: the box's axes scaled by its half sizes) of
    the bounding boxes of geoms `ids`, in the frame of their body (``geom_aabb`` is in the geom's
    frame: centre offset and half sizes)."""
    aabb = np.asarray(model.geom_aabb[ids], np.float64).reshape(-1, 6)
    rot = np.empty((len(ids), 9))
    for k, q in enumerate(np.asarray(model.geom_quat[ids], np.float64)):
        mujoco.mju_quat2Mat(rot[k], q)
    rot = rot.reshape(-1, 3, 3)  # columns: the geom's axes in the body frame
    centres = np.einsum("gij,gj->gi", rot, aabb[:, :3]) + np.asarray(model.geom_pos[ids], np.float64)
    half_axes = np.transpose(rot, (0, 2, 1)) * aabb[:, 3:, None]
    return centres, half_axes


def _split(half_axes: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """The three half axes of every box as three contiguous ``(G, 3)`` arrays (faster products)."""
    return tuple(np.ascontiguousarray(half_axes[:, k]) for k in range(3))


class FrustumCuller:
    """The culled geoms of `model` and a per-frame visibility test for one fixed camera.

    Args:
        model: compiled model; its group-1 geoms on the world body are the static visuals.
        camera_id: the camera whose frustum is tested (square image, ``cam_fovy`` vertical).
        near: the camera's near plane, m.
        drawn_groups: the geom groups this camera draws; the geoms of its own body in these
            groups are tested once and hidden for good when none can reach a pixel.
    """

    def __init__(self, model: mujoco.MjModel, camera_id: int, near: float,
                 drawn_groups: tuple[int, ...] = (0, 1, 2)) -> None:
        self.model = model
        ids = np.nonzero((model.geom_group == STATIC_VISUAL_GROUP) & (model.geom_bodyid == 0))[0]
        self.geom_ids: NDArray[np.intp] = ids
        self.near = float(near)
        self.tan_half = math.tan(math.radians(float(model.cam_fovy[camera_id])) / 2.0) * (1.0 + SIDE_MARGIN)
        self.centres, self.half_axes = _boxes(model, ids)
        self._axes = _split(self.half_axes)
        t = self.tan_half
        # outward normals of the five planes in the camera frame (x right, y up, looking along -z):
        # a point p is outside a plane when n . p > offset
        self._normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, t], [-1.0, 0.0, t], [0.0, 1.0, t],
                                  [0.0, -1.0, t]]).T  # (3, 5)
        self._offsets = np.array([-self.near, 0.0, 0.0, 0.0, 0.0])
        self.own_ids: NDArray[np.intp] = self._own_hidden(model, camera_id, drawn_groups)

    def _own_hidden(self, model: mujoco.MjModel, camera_id: int, groups: tuple[int, ...]) -> NDArray[np.intp]:
        """The drawn geoms on the camera's body (not the world) that lie wholly outside its view:
        they move with the camera, so the test in the camera's frame holds for every frame."""
        body = int(model.cam_bodyid[camera_id])
        if body == 0:
            return np.empty(0, np.intp)
        ids = np.nonzero((model.geom_bodyid == body) & np.isin(model.geom_group, groups))[0]
        if not len(ids):
            return ids
        centres, half_axes = _boxes(model, ids)
        cam_rot = np.empty(9)
        mujoco.mju_quat2Mat(cam_rot, np.asarray(model.cam_quat[camera_id], np.float64))
        outside = self._outside(centres, _split(half_axes), np.asarray(model.cam_pos[camera_id], np.float64),
                                cam_rot.reshape(3, 3))
        return ids[outside]

    @property
    def corners(self) -> NDArray[np.float64]:
        """World-frame corners ``(G, 8, 3)`` of the static visuals' boxes."""
        signs = np.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)])
        return self.centres[:, None] + np.einsum("kj,gji->gki", signs, self.half_axes)

    def __len__(self) -> int:
        return len(self.geom_ids) + len(self.own_ids)

    def _outside(self, centres: NDArray[np.float64], half_axes: tuple[NDArray[np.float64], ...],
                 cam_pos: NDArray[np.float64], cam_rot: NDArray[np.float64]) -> NDArray[np.bool_]:
        normals = cam_rot @ self._normals  # (3, 5) the planes' normals in the boxes' frame
        nearest = centres @ normals - (cam_pos @ normals + self._offsets)  # (G, 5) of the centres
        for k in range(3):  # less how far each box reaches towards the plane
            nearest -= np.abs(half_axes[k] @ normals)
        return (nearest > 0.0).any(axis=1)  # type: ignore[no-any-return]

    def visible(self, cam_pos: NDArray[np.float64], cam_rot: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``bool (G,)``: which static visuals' boxes touch the frustum of a camera at world
        position ``cam_pos (3,)`` with orientation ``cam_rot (3, 3)`` (columns: x right, y up,
        z backward)."""
        return ~self._outside(self.centres, self._axes, cam_pos, cam_rot)

    @contextmanager
    def hide_outside(self, cam_pos: NDArray[np.float64], cam_rot: NDArray[np.float64]) -> Iterator[NDArray[np.bool_]]:
        """Within the block, the static visuals outside the frustum and the camera body's hidden
        geoms sit in :data:`CULLED_GROUP`; they go back to their groups on exit. Yields the
        visibility mask of the static visuals."""
        keep = self.visible(cam_pos, cam_rot)
        groups = self.model.geom_group
        own_groups = groups[self.own_ids].copy()
        groups[self.geom_ids[~keep]] = CULLED_GROUP
        groups[self.own_ids] = CULLED_GROUP
        try:
            yield keep
        finally:
            groups[self.geom_ids] = STATIC_VISUAL_GROUP
            groups[self.own_ids] = own_groups
