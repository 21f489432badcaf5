"""A small real MuJoCo scene for the weather tests: textured ground, sky, three boxes.

The camera sits 1.5 m above the ground looking along +x. Three checker-textured cubes stand at
4 m, 16 m and 48 m, sized in proportion to their distance so they appear the same size (and
their checkers the same pitch) in the image: any difference in their contrast after a weather
comes from depth alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import causalnav  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)

#: (name, distance along +x in metres, half size in metres, lateral y in metres)
BOXES = (("near", 4.0, 0.5, 1.3), ("mid", 16.0, 2.0, -0.3), ("far", 48.0, 6.0, -14.0))
IMAGE_SIZE = 64


@dataclass(frozen=True)
class Scene:
    """One rendered frame: rgb uint8 (H, W, 3), depth float32 (H, W) m, masks of the boxes."""

    rgb: np.ndarray
    depth: np.ndarray
    masks: dict[str, np.ndarray]
    sky: np.ndarray

    @staticmethod
    def luminance(rgb: np.ndarray) -> np.ndarray:
        """Luma (H, W) float64 in 0-255 of an RGB image."""
        return rgb.astype(np.float64) @ np.array([0.299, 0.587, 0.114])

    def contrast(self, rgb: np.ndarray, box: str) -> float:
        """RMS contrast (std of luma, 0-255) of ``rgb`` inside a box's mask shrunk by one pixel."""
        from scipy.ndimage import binary_erosion

        return float(self.luminance(rgb)[binary_erosion(self.masks[box])].std())

    def retained(self, rgb: np.ndarray, box: str) -> float:
        """Fraction of the clear frame's contrast on ``box`` that ``rgb`` keeps."""
        return self.contrast(rgb, box) / self.contrast(self.rgb, box)


def _xml(size: int) -> str:
    boxes = "".join(
        f'<geom name="{n}" type="box" size="{s} {s} {s}" pos="{x} {y} {s}" material="check"/>'
        for n, x, s, y in BOXES
    )
    return f"""<mujoco>
  <statistic extent="100" center="0 0 0"/>
  <visual><global offwidth="{size}" offheight="{size}"/>
    <quality shadowsize="0" offsamples="0"/><map znear="0.005" zfar="50"/></visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".45 .65 .95" rgb2=".9 .95 1"
             width="64" height="64"/>
    <texture name="ground" type="2d" builtin="checker" rgb1=".35 .5 .22" rgb2=".22 .36 .14"
             width="64" height="64"/>
    <material name="ground" texture="ground" texrepeat="60 60"/>
    <texture name="check" type="cube" builtin="checker" rgb1=".95 .9 .8" rgb2=".15 .12 .1"
             width="64" height="64"/>
    <material name="check" texture="check"/>
  </asset>
  <worldbody>
    <light directional="true" dir="-.3 .2 -1" diffuse=".8 .8 .8" ambient=".35 .35 .35"/>
    <geom name="ground" type="plane" size="200 200 .1" material="ground"/>
    {boxes}
    <camera name="cam" pos="0 0 1.5" xyaxes="0 -1 0 0 0 1" fovy="60"/>
  </worldbody>
</mujoco>"""


def render_scene(size: int = IMAGE_SIZE) -> Scene:
    """Render the test scene (RGB, depth in metres, segmentation) at ``size`` x ``size`` px."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(_xml(size))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, size, size) as renderer:
        renderer.update_scene(data, "cam")
        rgb = renderer.render().copy()
        renderer.enable_depth_rendering()
        renderer.update_scene(data, "cam")
        depth = renderer.render().copy()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, "cam")
        seg = renderer.render()[..., 0].copy()
    masks = {n: seg == model.geom(n).id for n, *_ in BOXES}
    return Scene(rgb=rgb, depth=depth.astype(np.float32), masks=masks, sky=seg < 0)


@pytest.fixture(scope="session")
def scene() -> Scene:
    """The rendered test scene (shared by all weather tests; never modify its arrays)."""
    s = render_scene()
    for arr in (s.rgb, s.depth):
        arr.setflags(write=False)
    return s


@pytest.fixture(scope="session")
def scene128() -> Scene:
    """The test scene at 128 x 128 px (for the contact sheet)."""
    return render_scene(128)
