"""The skybox lands where MuJoCo looks it up: rendered sky colour == sky_colour(direction)."""

from __future__ import annotations

import mujoco
import numpy as np

from causalnav.worlds.sky import face_directions, sky_bytes, sky_colour

PARAMS = dict(seed=3, top=(0.2, 0.4, 0.9), horizon=(0.9, 0.85, 0.8), sun_dir=(-0.5, 0.3, -0.6),
              sun_colour=(0.8, 0.7, 0.5), cloud_cover=0.5)
WIDTH = 64


def test_face_directions_cover_the_sphere() -> None:
    d = face_directions(16)
    assert d.shape == (6, 16, 16, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0)
    centres = d[:, 8, 8]  # near each face centre
    dominant = {(int(np.argmax(np.abs(c))), int(np.sign(c[np.argmax(np.abs(c))]))) for c in centres}
    assert len(dominant) == 6  # one face per axis direction


def test_rendered_sky_matches_sky_colour() -> None:
    spec = mujoco.MjSpec()
    spec.visual.quality.offsamples = 0
    spec.visual.headlight.ambient = [0, 0, 0]
    tex = spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, width=WIDTH,
                           height=6 * WIDTH, nchannel=3)
    tex.data = sky_bytes(width=WIDTH, **PARAMS)  # type: ignore[arg-type]
    body = spec.worldbody.add_body(name="cam", mocap=True)
    body.add_camera(name="c", xyaxes=[0, -1, 0, 0, 0, 1], fovy=10)
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    errors, spread = [], []
    with mujoco.Renderer(model, 16, 16) as renderer:
        for _ in range(12):
            yaw, pitch = rng.uniform(-np.pi, np.pi), rng.uniform(-1.2, 0.05)
            quat = np.zeros(4)
            mujoco.mju_euler2Quat(quat, np.array([yaw, pitch, 0.0]), "ZYX")
            data.mocap_quat[0] = quat
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, "c")
            pixel = renderer.render()[8, 8].astype(float) / 255.0
            look = data.cam_xmat[0].reshape(3, 3) @ np.array([0.0, 0.0, -1.0])
            expected = sky_colour(look[None], **PARAMS)[0]  # type: ignore[arg-type]
            errors.append(np.abs(pixel - expected).max())
            spread.append(expected)
    assert np.ptp(np.array(spread), axis=0).max() > 0.2  # the views really differ
    assert np.median(errors) < 0.04 and max(errors) < 0.12
