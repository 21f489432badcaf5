"""Motion blur: near things smear along the flow of a forward-flying camera, far ones stay sharp."""

from __future__ import annotations

import numpy as np

from causalnav.weather import MotionBlur, frame_rng, make_weather


def checker(size: int = 64, pitch: int = 4) -> np.ndarray:
    yy, xx = np.mgrid[:size, :size]
    return np.repeat(
        (((yy // pitch + xx // pitch) % 2) * 200 + 25).astype(np.uint8)[..., None], 3, 2
    )


def edge_energy(img: np.ndarray) -> float:
    """Mean squared gradient (blur lowers it; total variation would not change on a ramp)."""
    g = img.astype(np.float64).mean(axis=2)
    return float((np.diff(g, axis=1) ** 2).mean() + (np.diff(g, axis=0) ** 2).mean())


def test_no_motion_and_no_shake_is_identity(scene) -> None:
    still = MotionBlur(speed_mps=0.0, shake_px=0.0)
    np.testing.assert_array_equal(still.apply(scene.rgb, scene.depth, frame_rng(0, 0)), scene.rgb)


def test_near_half_blurs_far_half_stays_sharp() -> None:
    rgb = checker()
    depth = np.full((64, 64), 200.0, np.float32)
    depth[:, :32] = 2.0  # left half near
    out = MotionBlur(shake_px=0.0).apply(rgb, depth, frame_rng(0, 0))
    np.testing.assert_array_equal(out[:, 34:], rgb[:, 34:])  # 200 m away: < 0.1 px of smear
    assert edge_energy(out[:, :24]) < 0.8 * edge_energy(rgb[:, :24])


def test_blur_grows_toward_the_edges_of_the_image() -> None:
    rgb = checker()
    depth = np.full((64, 64), 2.0, np.float32)
    out = MotionBlur(shake_px=0.0).apply(rgb, depth, frame_rng(0, 0))
    centre = slice(26, 38)
    assert edge_energy(out[centre, centre]) > edge_energy(out[:12, :12])


def test_shake_comes_from_the_frame_stream(scene) -> None:
    shake = MotionBlur(speed_mps=0.0, shake_px=40.0)  # up to 10 px at 64 px
    a = shake.apply(scene.rgb, scene.depth, frame_rng(0, 0))
    b = shake.apply(scene.rgb, scene.depth, frame_rng(0, 1))
    assert (a != scene.rgb).any() and (a != b).any()
    np.testing.assert_array_equal(a, shake.apply(scene.rgb, scene.depth, frame_rng(0, 0)))


def test_near_box_of_the_real_frame_loses_more_detail_than_the_far_one(scene) -> None:
    out = MotionBlur(speed_mps=12.0, shake_px=0.0).apply(scene.rgb, scene.depth, frame_rng(0, 0))

    def kept_detail(box: str) -> float:
        rows, cols = np.nonzero(scene.masks[box])
        window = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
        return edge_energy(out[window]) / edge_energy(scene.rgb[window])

    near, far = kept_detail("near"), kept_detail("far")  # both boxes ~20 px from the centre
    assert near < 0.7 and near < far - 0.15
    blurred = make_weather("motion-blur").apply(scene.rgb, scene.depth, frame_rng(0, 0))
    assert edge_energy(blurred) < edge_energy(scene.rgb)
