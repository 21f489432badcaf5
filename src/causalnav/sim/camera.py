"""The forward camera: RGB and metric depth from one render pass, segmentation on request.

`CameraRenderer` owns an offscreen OpenGL context (EGL/OSMesa, chosen by ``MUJOCO_GL``), a
`mujoco.MjrContext` and a `mujoco.MjvScene`, and reuses its buffers between frames. Geom groups 3
(hidden primitives) and 4 (drone collision box) are not drawn; anti-aliasing and shadows are off, so
the same state gives the same frame, bit for bit. With ``cull=True`` (the default) each frame leaves
out the static visuals that lie wholly outside the view and the parts of the camera's own body that
never show in it (`causalnav.sim.culling`), which changes no pixel of RGB, depth or segmentation.
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np
from mujoco.gl_context import GLContext  # type: ignore[attr-defined]

from causalnav.errors import ConfigError
from causalnav.geometry import camera_intrinsics, project
from causalnav.sim.contract import Frame, check_image_size
from causalnav.sim.culling import CULLED_GROUP, FrustumCuller

__all__ = ["CameraRenderer", "Frame", "validate_image_size"]


def validate_image_size(size: object) -> int:
    """Return `size` as an int if it is a positive even number of pixels the offscreen buffer
    takes (at most 2048), else raise `ConfigError`."""
    return check_image_size(size, largest=2048)


class CameraRenderer:
    """Offscreen renderer of one model camera at a square resolution.

    Args:
        model: compiled model; `model.vis.global_.offwidth/offheight` must be >= `size`.
        size: image side in px (positive, even).
        camera_id: id of the fixed camera to render.
        hidden_groups: geom groups not drawn.
        cull: leave out of each frame the static visuals outside the camera's view (same pixels,
            less work); False draws every geom (the reference the tests and benchmarks compare with).
    """

    def __init__(self, model: mujoco.MjModel, size: int, camera_id: int, hidden_groups: tuple[int, ...] = (3, 4),
                 cull: bool = True) -> None:
        self.size = validate_image_size(size)
        if model.vis.global_.offwidth < size or model.vis.global_.offheight < size:
            raise ConfigError(
                f"image_size={size} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}; build the scene with this size"
            )
        self.model = model
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = camera_id
        self.camera_id = int(camera_id)  #: MuJoCo id of the camera this renderer draws from
        self.option = mujoco.MjvOption()
        for group in (*hidden_groups, CULLED_GROUP):
            self.option.geomgroup[group] = 0
        self._gl: GLContext | None = GLContext(size, size)
        self._gl.make_current()
        self._ctx: mujoco.MjrContext | None = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # reversed Z: 1 at near, 0 at far
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        self._rect = mujoco.MjrRect(0, 0, size, size)
        self._rgb = np.zeros((size, size, 3), np.uint8)
        self._zbuf = np.zeros((size, size), np.float32)
        self._seg_rgb = np.zeros((size, size, 3), np.uint8)
        extent = float(model.stat.extent)
        near, far = float(model.vis.map.znear) * extent, float(model.vis.map.zfar) * extent
        # MuJoCo 4 renders with reversed Z: depth_m = dc / (zbuf + c)
        self._depth_c = 0.5 * (far + near) / (far - near) - 0.5
        self._depth_dc = far * near / (far - near)
        self.near, self.far = near, far
        drawn = tuple(g for g in range(mujoco.mjNGROUP) if g not in (*hidden_groups, CULLED_GROUP))
        self.culler: FrustumCuller | None = FrustumCuller(model, camera_id, near, drawn) if cull else None

    @property
    def closed(self) -> bool:
        """True once `close` ran."""
        return self._ctx is None

    def _draw(self, data: mujoco.MjData, segmentation: bool) -> None:
        if self._ctx is None or self._gl is None:
            raise RuntimeError("CameraRenderer used after close()")
        self._gl.make_current()
        if self.culler is not None and len(self.culler):
            with self.culler.hide_outside(*self.pose(data)):
                self._update_scene(data)
        else:
            self._update_scene(data)
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = int(segmentation)
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = int(segmentation)
        mujoco.mjr_render(self._rect, self._scene, self._ctx)

    def _update_scene(self, data: mujoco.MjData) -> None:
        mujoco.mjv_updateScene(self.model, data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene)

    def render(self, data: mujoco.MjData, segmentation: bool = False) -> Frame:
        """Render the camera for the state in `data` (after `mj_forward`/`mj_step`).

        Returns a `Frame` with fresh arrays (the internal buffers are reused).
        """
        self._draw(data, segmentation=False)
        mujoco.mjr_readPixels(self._rgb, self._zbuf, self._rect, self._ctx)
        rgb = np.flipud(self._rgb).copy()
        depth = (self._depth_dc / (np.flipud(self._zbuf) + self._depth_c)).astype(np.float32)
        seg = self.render_segmentation(data) if segmentation else None
        return Frame(rgb=rgb, depth=depth, seg=seg)

    def render_rgb_into(self, data: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Render RGB only into `out` uint8 (H, W, 3) and return it (no depth conversion)."""
        self._draw(data, segmentation=False)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
        out[...] = self._rgb[::-1]
        return out

    def render_segmentation(self, data: mujoco.MjData) -> np.ndarray:
        """Second pass: int32 (H, W) geom id per pixel, -1 for background."""
        self._draw(data, segmentation=True)
        mujoco.mjr_readPixels(self._seg_rgb, None, self._rect, self._ctx)
        ids = self._seg_rgb.astype(np.int32)
        segid = ids[..., 0] | (ids[..., 1] << 8) | (ids[..., 2] << 16)
        ngeom = self._scene.ngeom
        lut = np.full(ngeom + 1, -1, np.int32)
        geoms = self._scene.geoms
        for i in range(ngeom):
            g = geoms[i]
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        return np.flipud(lut[np.minimum(segid, ngeom)]).copy()

    def intrinsics(self) -> np.ndarray:
        """Pinhole matrix K (3, 3) in px for this camera (square pixels, principal point at the centre)."""
        return camera_intrinsics(self.size, float(self.model.cam_fovy[self.camera.fixedcamid]))

    def pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) m and orientation (3, 3) (columns: camera x right, y up, z backward)."""
        cid = self.camera.fixedcamid
        return np.array(data.cam_xpos[cid]), np.array(data.cam_xmat[cid]).reshape(3, 3)

    def project(self, data: mujoco.MjData, points: np.ndarray) -> np.ndarray:
        """Project world points (N, 3) to pixel coordinates (N, 2) as (column u, row v); NaN behind the camera."""
        pos, rot = self.pose(data)
        return project(points, pos, rot, self.intrinsics())

    def close(self) -> None:
        """Free the OpenGL resources (idempotent)."""
        if self._ctx is not None and self._gl is not None:
            self._gl.make_current()
            self._ctx.free()
        self._ctx = None
        if self._gl is not None:
            self._gl.free()
        self._gl = None

    def __del__(self, _finalizing: object = sys.is_finalizing) -> None:
        # At interpreter exit EGL may already be gone, and this module's globals (``sys``) may
        # already be cleared: the check is bound as a default argument so it survives both.
        if not _finalizing():  # type: ignore[operator]
            self.close()
