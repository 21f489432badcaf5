"""Camera (RGB, metric depth, segmentation) and lidar against single MuJoCo ray casts."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.sim.camera import CameraRenderer, validate_image_size
from causalnav.sim.lidar import LIDAR_GEOMGROUP, Lidar, LidarConfig
from causalnav.sim.markers import MarkerConfig, Markers
from causalnav.sim.scene import Scene

Place = Callable[..., None]
VISIBLE_GROUPS = np.array([1, 1, 1, 0, 0, 0], np.uint8)  # what the camera draws


@pytest.fixture
def camera(small_scene: Scene) -> CameraRenderer:
    cam = CameraRenderer(small_scene.model, 64, small_scene.drone.camera_id)
    yield cam
    cam.close()


def test_same_state_gives_bit_identical_frames(small_scene: Scene, place: Place, camera: CameraRenderer) -> None:
    data = mujoco.MjData(small_scene.model)
    place(small_scene, data, (0.0, 0.0, 2.0), yaw=0.1)
    a = camera.render(data, segmentation=True)
    other = CameraRenderer(small_scene.model, 64, small_scene.drone.camera_id)
    b = other.render(data, segmentation=True)
    other.close()
    c = camera.render(data)
    for x in (b, c):
        assert np.array_equal(a.rgb, x.rgb)
        assert np.array_equal(a.depth, x.depth)
    assert np.array_equal(a.seg, b.seg)
    place(small_scene, data, (0.0, 0.0, 2.0), yaw=0.3)
    assert not np.array_equal(camera.render(data).rgb, a.rgb)


def test_depth_is_metric_along_the_optical_axis(small_scene: Scene, place: Place, camera: CameraRenderer) -> None:
    model = small_scene.model
    data = mujoco.MjData(model)
    place(small_scene, data, (0.0, 0.0, 2.0), yaw=0.2)
    frame = camera.render(data)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (64, 64, 3)
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (64, 64)
    k = camera.intrinsics()
    rot = data.cam_xmat[small_scene.drone.camera_id].reshape(3, 3)
    pos = data.cam_xpos[small_scene.drone.camera_id].copy()
    rel = []
    for v in range(2, 64, 6):
        for u in range(2, 64, 6):
            # pixel centre -> camera-frame direction (x right, y up, looking along -z)
            d_cam = np.array([(u + 0.5 - k[0, 2]) / k[0, 0], -(v + 0.5 - k[1, 2]) / k[1, 1], -1.0])
            d_world = rot @ d_cam
            dist = mujoco.mj_ray(model, data, pos, d_world / np.linalg.norm(d_world), VISIBLE_GROUPS, 1, -1,
                                 np.zeros(1, np.int32))
            if 0 < dist < 60:
                along_axis = dist / np.linalg.norm(d_world)  # d_cam has unit z, so this is the z depth
                rel.append(abs(frame.depth[v, u] - along_axis) / along_axis)
    assert len(rel) > 40
    assert np.median(rel) < 0.005
    assert np.percentile(rel, 90) < 0.03


def test_target_mask_lands_where_the_cube_projects(small_scene: Scene, place: Place, camera: CameraRenderer) -> None:
    model = small_scene.model
    data = mujoco.MjData(model)
    place(small_scene, data, (-20.0, 0.0, 2.0), yaw=0.0)
    markers = Markers(model, MarkerConfig(n_blazes=2))
    centre = np.array([-12.0, 1.5, 2.8])
    markers.set(data, 0, centre)
    mujoco.mj_forward(model, data)
    frame = camera.render(data, segmentation=True)
    assert frame.seg is not None and frame.seg.dtype == np.int32
    target = int(markers.geom_ids[0])
    mask = frame.seg == target
    u, v = camera.project(data, centre[None])[0]
    rows, cols = np.nonzero(mask)
    assert mask[int(v), int(u)]
    assert abs(cols.mean() + 0.5 - u) < 1.0 and abs(rows.mean() + 0.5 - v) < 1.0
    # a 0.5 m cube at ~8 m: side of about f * 0.5 / 8 px
    f = camera.intrinsics()[0, 0]
    side = f * 0.5 / (centre[0] - data.cam_xpos[small_scene.drone.camera_id][0])
    assert 0.6 * side**2 < mask.sum() < 1.6 * side**2
    # the mask is exact: the red pixels of the RGB frame are the target pixels
    red = (frame.rgb[..., 0] > 150) & (frame.rgb[..., 1] < 60) & (frame.rgb[..., 2] < 60)
    assert (red & ~mask).sum() == 0
    assert red[mask].mean() > 0.8
    # hidden markers and hidden groups never show up
    markers.hide(data, 0)
    mujoco.mj_forward(model, data)
    seg = camera.render_segmentation(data)
    assert not (seg == target).any()
    drawn = np.unique(seg[seg >= 0])
    assert set(model.geom_group[drawn].tolist()) <= {0, 1, 2}


def test_lidar_distances_agree_with_single_ray_casts(small_scene: Scene, place: Place) -> None:
    model = small_scene.model
    data = mujoco.MjData(model)
    place(small_scene, data, (1.0, 1.0, 2.5), yaw=0.7)
    markers = Markers(model, MarkerConfig(n_blazes=2))
    markers.set(data, 0, [4.0, 1.0, 2.6])  # group 2: the lidar must see through it
    mujoco.mj_forward(model, data)
    lidar = Lidar(model, LidarConfig(channels=8, azimuth_steps=90, vertical_fov_deg=(-20.0, 10.0)),
                  small_scene.drone.body_id)
    dist, geomid = lidar.distances(data, 0.7)
    dist, geomid = dist.copy(), geomid.copy()
    origin = lidar.origin(data)
    dirs = lidar.world_directions(0.7)
    one = np.zeros(1, np.int32)
    for i in range(0, lidar.config.n_rays, 7):
        d1 = mujoco.mj_ray(model, data, origin, dirs[i], LIDAR_GEOMGROUP, 1, small_scene.drone.body_id, one)
        d1 = d1 if 0 <= d1 <= 45.0 else -1.0
        assert dist[i] == pytest.approx(d1, abs=1e-9)
    hit = geomid[dist >= 0]
    assert set(model.geom_group[hit].tolist()) == {0, 3}  # ground and trunks, never visuals or markers
    points = lidar.scan(data, 0.7)
    assert points.shape == (int((dist >= 0).sum()), 3)
    assert np.all(np.linalg.norm(points - origin, axis=1) <= 45.0 + 1e-9)
    # trunk hits lie on the trunk surfaces (radius from the axis)
    trunk = (dist >= 0) & (model.geom_group[geomid] == 3)
    assert trunk.sum() > 20
    pts = origin + dirs[trunk] * dist[trunk, None]
    axes = model.geom_pos[geomid[trunk]][:, :2]
    radii = model.geom_size[geomid[trunk]][:, 0]
    assert np.allclose(np.linalg.norm(pts[:, :2] - axes, axis=1), radii, atol=1e-6)
    lidar.close()


def test_lidar_result_does_not_depend_on_the_thread_count(small_scene: Scene, place: Place) -> None:
    data = mujoco.MjData(small_scene.model)
    place(small_scene, data, (2.0, -1.0, 3.0))
    outs = []
    for threads in (1, 3):
        lidar = Lidar(small_scene.model, LidarConfig(threads=threads), small_scene.drone.body_id)
        outs.append(lidar.scan(data, 0.0))
        lidar.close()
    assert outs[0].shape[0] > 1000
    assert np.array_equal(outs[0], outs[1])


@pytest.mark.parametrize("kwargs", [{"channels": 0}, {"azimuth_steps": -3}, {"vertical_fov_deg": (10.0, -10.0)},
                                    {"max_range": 0.0}, {"threads": -1}])
def test_bad_lidar_config_is_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ConfigError, match=next(iter(kwargs))):
        LidarConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("size", [0, -64, 63, 64.0, True])
def test_bad_image_size_is_rejected(size: object) -> None:
    with pytest.raises(ConfigError, match="image_size"):
        validate_image_size(size)


def test_field_of_view_is_configurable(small_scene: Scene, place: Place) -> None:
    wide = CameraRenderer(small_scene.model, 64, small_scene.drone.camera_id)
    model = small_scene.model
    data = mujoco.MjData(model)
    place(small_scene, data, (6.0, 3.0, 2.0))  # 6 m in front of the 0.6 m trunk at (12, 3)
    wide_frame = wide.render(data)
    f90 = wide.intrinsics()[0, 0]
    model.cam_fovy[small_scene.drone.camera_id] = 60.0  # as DroneConfig(camera_fovy_deg=60) builds it
    try:
        narrow_frame = wide.render(data)
        assert wide.intrinsics()[0, 0] == pytest.approx(32.0 / np.tan(np.radians(30.0)))
        assert f90 == pytest.approx(32.0)
        # a narrower view magnifies: the centre pixel sees the same point, the edges see less
        assert narrow_frame.depth[32, 32] == pytest.approx(wide_frame.depth[32, 32], rel=0.02)
        assert wide_frame.depth[32, 32] == pytest.approx(6.0 - 0.6 - 0.17, abs=0.05)
        assert not np.array_equal(narrow_frame.rgb, wide_frame.rgb)
    finally:
        model.cam_fovy[small_scene.drone.camera_id] = 90.0
        wide.close()
