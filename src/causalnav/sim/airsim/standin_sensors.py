"""What the stand-in's camera and lidar send (:mod:`causalnav.sim.airsim.standin`): MuJoCo
renders and sweeps in Cosys-AirSim's formats (``simGetImages`` responses, ``getLidarData``)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from causalnav.sim.airsim.standin_world import StandInWorld

FOG_PARAM, RAIN_PARAM = 7, 0
CAMERA_ALIASES = ("", "0")


def v3(p: Any) -> dict[str, float]:
    """A msgpack ``Vector3r``."""
    return {"x_val": float(p[0]), "y_val": float(p[1]), "z_val": float(p[2])}


def q4(q: Any) -> dict[str, float]:
    """A msgpack ``Quaternionr`` from (w, x, y, z)."""
    return {"w_val": float(q[0]), "x_val": float(q[1]), "y_val": float(q[2]), "z_val": float(q[3])}


def render_images(w: StandInWorld, requests: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``simGetImages`` responses: Scene as RGB bytes, DepthPlanar/DepthPerspective as float64
    lists, Segmentation as palette colours (markers: their ids; other geoms: geom id + 1; sky:
    black), all from one MuJoCo render of the current state."""
    from causalnav.sim.airsim.scene import palette_colors

    want_seg = any(int(r["image_type"]) == 5 for r in requests)
    frame = w.env.render_frame(segmentation=want_seg)
    rgb = weathered(w, frame.rgb, frame.depth)
    n = frame.depth.shape[0]
    f = 0.5 * n / math.tan(0.5 * math.radians(w.s["fov"]))
    c = (np.arange(n) + 0.5 - 0.5 * n) / f
    persp = frame.depth.astype(np.float64) * np.sqrt(1.0 + c[None, :] ** 2 + c[:, None] ** 2)
    cam_pos, _ = w.env.camera_pose()
    out = []
    for r in requests:
        if str(r["camera_name"]) not in (w.s["camera"], *CAMERA_ALIASES):
            raise RuntimeError(f"Camera with name '{r['camera_name']}' does not exist on vehicle")
        t = int(r["image_type"])
        if r["compress"]:
            raise RuntimeError("the stand-in sends uncompressed images only (ImageRequest compress=False)")
        resp: dict[str, Any] = {"image_data_uint8": b"", "image_data_float": [], "width": n, "height": n,
                                "camera_position": v3(w.ned_from_mj(cam_pos)),
                                "camera_orientation": q4([1.0, 0.0, 0.0, 0.0]), "time_stamp": w.time_ns,
                                "message": "", "pixels_as_float": bool(r["pixels_as_float"]),
                                "compress": False, "image_type": t, "annotation_name": ""}
        if t == 0:
            resp["image_data_uint8"] = rgb.tobytes()
        elif t in (1, 2):
            resp["image_data_float"] = (frame.depth.astype(np.float64) if t == 1 else persp).ravel().tolist()
        elif t == 5:
            assert frame.seg is not None
            ids = frame.seg.astype(np.int64) + 1
            for obj in w.objects.values():
                if obj.seg_id >= 0:
                    ids[frame.seg == int(w.env.markers.geom_ids[obj.slot])] = obj.seg_id
            colors = palette_colors()[np.clip(ids, 0, None)]
            colors[frame.seg < 0] = 0
            resp["image_data_uint8"] = np.ascontiguousarray(colors, dtype=np.uint8).tobytes()
        else:
            raise RuntimeError(f"the stand-in renders ImageType 0, 1, 2 and 5, not {t}")
        out.append(resp)
    return out

def weathered(w: StandInWorld, rgb: NDArray[np.uint8], depth: NDArray[np.float32]) -> NDArray[np.uint8]:
    """The frame under the simulator's weather parameters (causalnav's Fog-v0 / HeavyRain-v0)."""
    from causalnav.weather import frame_rng, make_weather

    if not w.weather_on:
        return rgb
    w.frames += 1
    if w.weather.get(FOG_PARAM, 0.0) > 0:
        rgb = make_weather("Fog-v0", w.weather[FOG_PARAM] / 0.3).apply(rgb, depth, frame_rng(0, w.frames))
    if w.weather.get(RAIN_PARAM, 0.0) > 0:
        rgb = make_weather("HeavyRain-v0", w.weather[RAIN_PARAM] / 0.8).apply(rgb, depth,
                                                                                   frame_rng(1, w.frames))
    return rgb

def lidar_sweep(w: StandInWorld, name: str) -> dict[str, Any]:
    """``getLidarData``: MuJoCo's sweep plus the visible marker cubes, as FRD sensor-frame points
    (zeros for misses) with labels, azimuth-major like Cosys-AirSim's."""
    from causalnav.geometry import quaternion_to_matrix, quaternion_yaw

    if not name or name != w.s["lidar"]:
        raise RuntimeError(f"Lidar with name '{name}' does not exist on vehicle")
    env = w.env
    pos, q = w.pose()
    yaw = float(quaternion_yaw(q))
    dist, gid = env.lidar.distances(env.data, yaw)
    dist, gid = dist.copy(), gid.copy()
    dirs = env.lidar.world_directions(yaw).copy()
    origin = env.lidar_origin()
    names = np.array(["Ground" if env.model.geom_group[g] == 0 else f"Obstacle_{g}"
                      for g in range(env.model.ngeom)] + ["out_of_range"], dtype=object)
    labels = names[np.where(gid >= 0, gid, -1)]
    dist[dist < 0] = np.inf
    for obj_name, obj in w.objects.items():  # Unreal's lidar hits the cubes too
        p = env.markers.positions(env.data)[obj.slot]
        if not np.all(np.isfinite(p)):
            continue
        half = (env.marker_config.target_size if obj.slot == 0 else env.marker_config.blaze_size) / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (p - half - origin) / dirs, (p + half - origin) / dirs
        near = np.nanmax(np.minimum(t1, t2), axis=1)
        far = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (near <= far) & (near > 0) & (near < dist) & (near <= env.lidar_config.max_range)
        dist[hit], labels[hit] = near[hit], obj_name
    ok = np.isfinite(dist)
    world = origin + dirs * np.where(ok, dist, 0.0)[:, None]
    # the sensor is mounted on the body: points go out in its (FRD) frame, as Cosys-AirSim's do
    body_pos, body_q = w.ned_from_mj(pos), w.flip_q(q)
    mount = np.array(w.s["lidar_offset"])
    ned = np.stack([world[:, 0] - w.origin[0], w.origin[1] - world[:, 1], -world[:, 2]], axis=1)
    local = (ned - body_pos) @ quaternion_to_matrix(body_q) - mount
    local[~ok] = 0.0
    labels[~ok] = "out_of_range"
    c, a = env.lidar_config.channels, env.lidar_config.azimuth_steps
    order = np.arange(c * a).reshape(c, a)[::-1].T.ravel()  # azimuth-major, top laser first
    return {"point_cloud": local[order].ravel().tolist(), "time_stamp": w.time_ns,
            "pose": {"position": v3(mount), "orientation": q4([1.0, 0.0, 0.0, 0.0])},
            "groundtruth": [str(x) for x in labels[order]]}
