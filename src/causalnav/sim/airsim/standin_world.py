"""The simulated side of the stand-in (:mod:`causalnav.sim.airsim.standin`): a `CausalNavEnv`
world answering the Cosys-AirSim calls, on the RPC server's worker thread."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.sim.airsim.settings import DEFAULT_CAPTURE, shipped_settings
from causalnav.sim.airsim.standin_sensors import lidar_sweep, q4, render_images, v3


@dataclass(frozen=True)
class StandInConfig:
    """What the stand-in simulates.

    Attributes:
        world, world_seed, world_kwargs: the MuJoCo world (`WorldSpec` kind, seed, extra fields).
        settings: the settings JSON it runs with (None: causalnav's shipped file).
        origin: MuJoCo (x, y) of the vehicle's spawn, integers (None: a free spot of the world).
        server_version, min_client_version: what ``getServerVersion`` and
            ``getMinRequiredClientVersion`` answer.
        assets: the names ``simListAssets`` lists; materials: those ``simSetObjectMaterial`` knows.
        marker_slots: markers the MuJoCo scene holds (``MarkerConfig(n_blazes=marker_slots - 1)``).
        segment_spawned: spawned objects join the instance segmentation (False: like a build that
            only segments what it found at start-up, even after the console's rescan).
    """

    world: str = "forest"
    world_seed: int = 0
    world_kwargs: dict[str, Any] = field(default_factory=dict)
    settings: str | None = None
    origin: tuple[int, int] | None = None
    server_version: int = 4
    min_client_version: int = 4
    assets: tuple[str, ...] = ("Cube", "Sphere", "Cylinder", "Cone")
    materials: tuple[str, ...] = ("M_Red",)
    marker_slots: int = 7
    segment_spawned: bool = True


def _read_v(d: dict[str, Any]) -> NDArray[np.float64]:
    return np.array([d["x_val"], d["y_val"], d["z_val"]], dtype=np.float64)


def _read_q(d: dict[str, Any]) -> NDArray[np.float64]:
    return np.array([d["w_val"], d["x_val"], d["y_val"], d["z_val"]], dtype=np.float64)


def _lenient_settings(text: str) -> dict[str, Any]:
    """What the stand-in takes from its settings, with defaults where parts are missing (it serves
    broken files too, so that the env's checks can be tested)."""
    data = json.loads(text)
    vehicles = data.get("Vehicles") or {"SimpleFlight": {}}
    name = next(iter(vehicles))
    v = vehicles[name]
    cameras = v.get("Cameras") or {}
    cam_name = "front_center" if "front_center" in cameras or not cameras else next(iter(cameras))
    cam = cameras.get(cam_name, {})
    size, fov = 64, DEFAULT_CAPTURE[2]
    for entry in cam.get("CaptureSettings", []):
        if entry.get("ImageType") == 0:
            size, fov = int(entry.get("Width", size)), float(entry.get("FOV_Degrees", fov))
    sensors = v.get("Sensors") or {}
    lidars = [k for k, s in sensors.items() if s.get("SensorType") == 6]
    lid = sensors[lidars[0]] if lidars else {}
    return {"vehicle": name, "origin": [float(v.get(k, 0.0)) for k in ("X", "Y", "Z")],
            "camera": cam_name, "size": size, "fov": fov,
            "cam_offset": [float(cam.get(k, 0.0)) for k in ("X", "Y", "Z")],
            "lidar": lidars[0] if lidars else "", "channels": int(lid.get("NumberOfChannels", 16)),
            "measurements": int(lid.get("MeasurementsPerCycle", 360)), "range": float(lid.get("Range", 45.0)),
            "vfov": (float(lid.get("VerticalFOVLower", -30.0)), float(lid.get("VerticalFOVUpper", 30.0))),
            "lidar_offset": [float(lid.get(k, 0.0)) for k in ("X", "Y", "Z")]}


@dataclass
class _Object:
    slot: int
    asset: str
    seg_id: int = -1


class StandInWorld:
    """The simulated side; lives on the RPC worker thread (owns the MuJoCo model and GL context)."""

    def __init__(self, config: StandInConfig) -> None:
        from causalnav.sim.drone import DroneConfig, DroneHandles
        from causalnav.sim.env import CausalNavEnv
        from causalnav.sim.lidar import LidarConfig
        from causalnav.sim.markers import MarkerConfig

        self.config = config
        self.settings_text = config.settings if config.settings is not None else shipped_settings()
        s = _lenient_settings(self.settings_text)
        self.s = s
        ox, oy, oz = s["cam_offset"]
        self.env = CausalNavEnv(
            config.world, image_size=s["size"], world_kwargs=config.world_kwargs,
            drone=DroneConfig(camera_fovy_deg=s["fov"], camera_offset=(ox, -oy, -oz)),
            lidar=LidarConfig(channels=s["channels"], azimuth_steps=s["measurements"], vertical_fov_deg=s["vfov"],
                              max_range=s["range"], offset_z=-s["lidar_offset"][2]),
            markers=MarkerConfig(n_blazes=config.marker_slots - 1))
        self.env.reset(seed=0, options={"world_seed": config.world_seed, "start": (0.0, 0.0, 50.0), "yaw": 0.0})
        self.origin = np.array([*(config.origin or self._free_origin()), 0.0], dtype=np.float64)
        self.handles = DroneHandles.from_model(self.env.model)
        self.dt = self.env.drone_config.timestep
        self.paused = False
        self.time_ns = 0
        self.command_until_ns = 0
        self.collision: dict[str, Any] | None = None
        self.objects: dict[str, _Object] = {}
        self.weather_on = False
        self.weather: dict[int, float] = {}
        self.frames = 0
        self._put(self.origin + np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0, 0.0]))

    def _free_origin(self) -> tuple[int, int]:
        world = self.env.world
        rng = np.random.default_rng([self.config.world_seed, 7])
        for _ in range(200):
            p = world.sample_free_position(rng, z_range=(2.0, 2.0), clearance=1.5)
            x, y = round(float(p[0])), round(float(p[1]))
            column = np.array([[x, y, z] for z in (2.0, 3.0, 4.0)], dtype=np.float64)
            if not world.occupied(column, margin=1.5).any():
                return x, y
        raise ConfigError(f"world seed {self.config.world_seed} has no open spawn point for the stand-in")

    # ----------------------------------------------------------------- frames (its own code, not frames.py)
    def _mj_from_ned(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([p[0] + self.origin[0], self.origin[1] - p[1], -p[2]])

    def ned_from_mj(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([p[0] - self.origin[0], self.origin[1] - p[1], -p[2]])

    @staticmethod
    def flip_q(q: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([q[0], q[1], -q[2], -q[3]])

    # ----------------------------------------------------------------- state
    def pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        a = self.handles.qpos_adr
        return self.env.data.qpos[a:a + 3].copy(), self.env.data.qpos[a + 3:a + 7].copy()

    def _put(self, pos: NDArray[np.float64], q: NDArray[np.float64]) -> None:
        import mujoco

        from causalnav.geometry import quaternion_yaw

        d, h = self.env.data, self.handles
        mocap = d.mocap_pos.copy()
        mujoco.mj_resetData(self.env.model, d)  # at rest, as CausalNavEnv.reset leaves it
        d.mocap_pos[:] = mocap
        d.qpos[h.qpos_adr:h.qpos_adr + 3] = pos
        d.qpos[h.qpos_adr + 3:h.qpos_adr + 7] = q / np.linalg.norm(q)
        self.env.controller.reset(float(quaternion_yaw(d.qpos[h.qpos_adr + 3:h.qpos_adr + 7])))
        self.command_until_ns = self.time_ns
        mujoco.mj_forward(self.env.model, d)

    def _vehicle(self, name: str) -> None:
        if name not in ("", self.s["vehicle"]):
            raise RuntimeError(f"Vehicle API for '{name}' is not available. This could either be because this "
                               "is simulation-only API or this vehicle does not exist")

    def _advance(self, n_steps: int) -> None:
        import mujoco

        m, d, h = self.env.model, self.env.data, self.handles
        try:
            self._physics(m, d, h, n_steps)
        finally:
            mujoco.mj_forward(m, d)  # sensors see the state reached

    def _physics(self, m: Any, d: Any, h: Any, n_steps: int) -> None:
        import mujoco

        from causalnav.geometry import quaternion_yaw

        for _ in range(n_steps):
            if self.time_ns >= self.command_until_ns and self.env.controller.command != (0.0, 0.0, 0.0):
                yaw = float(quaternion_yaw(d.qpos[h.qpos_adr + 3:h.qpos_adr + 7]))
                self.env.controller.set_command(np.zeros(3), self.env.controller.yaw_target, yaw)
            self.env.controller.apply(m, d)
            mujoco.mj_step(m, d)
            self.time_ns += round(self.dt * 1e9)
            if d.ncon:
                geoms = d.contact.geom[:d.ncon]
                mine = (geoms == h.collision_geom_id).any(axis=1)
                if mine.any():
                    other = int(geoms[mine][0][0] if geoms[mine][0][1] == h.collision_geom_id else geoms[mine][0][1])
                    self.collision = {"object_name": "Ground" if self.env.model.geom_group[other] == 0
                                      else f"Obstacle_{other}", "object_id": other,
                                      "impact_point": self.ned_from_mj(d.contact.pos[:d.ncon][mine][0])}
                    return

    # ----------------------------------------------------------------- handlers
    def handlers(self) -> dict[str, Callable[..., Any]]:
        """RPC method name -> function (arguments as the cosysairsim client sends them)."""
        from causalnav.geometry import quaternion_yaw, wrap_angle

        cfg, s = self.config, self.s

        def set_vehicle_pose(pose: dict[str, Any], ignore_collision: bool, vehicle_name: str) -> None:
            self._vehicle(vehicle_name)
            pos, q = self.pose()
            p, o = _read_v(pose["position"]), _read_q(pose["orientation"])
            self._put(pos if np.isnan(p).any() else self._mj_from_ned(p), q if np.isnan(o).any() else self.flip_q(o))

        def kinematics(vehicle_name: str) -> dict[str, Any]:
            self._vehicle(vehicle_name)
            d, h = self.env.data, self.handles
            pos, q = self.pose()
            v, w = d.qvel[h.qvel_adr:h.qvel_adr + 3], d.qvel[h.qvel_adr + 3:h.qvel_adr + 6]
            return {"position": v3(self.ned_from_mj(pos)), "orientation": q4(self.flip_q(q)),
                    "linear_velocity": v3([v[0], -v[1], -v[2]]), "angular_velocity": v3([w[0], -w[1], -w[2]]),
                    "linear_acceleration": v3([0, 0, 0]), "angular_acceleration": v3([0, 0, 0])}

        def move_by_velocity(vx: float, vy: float, vz: float, duration: float, drivetrain: int,
                             yaw_mode: dict[str, Any], vehicle_name: str) -> bool:
            self._vehicle(vehicle_name)
            if int(drivetrain) != 0 or yaw_mode["is_rate"]:
                raise RuntimeError("the stand-in flies DrivetrainType.MaxDegreeOfFreedom with YawMode(is_rate=False)")
            _, q = self.pose()
            yaw = float(wrap_angle(-math.radians(float(yaw_mode["yaw_or_rate"]))))
            self.env.controller.set_command(np.array([vx, -vy, -vz], dtype=np.float64), yaw, float(quaternion_yaw(q)))
            self.command_until_ns = self.time_ns + round(float(duration) * 1e9)
            return True

        def collision(vehicle_name: str) -> dict[str, Any]:
            self._vehicle(vehicle_name)
            c, self.collision = self.collision, None
            pos, _ = self.pose()
            return {"has_collided": c is not None, "normal": v3([0, 0, 0]),
                    "impact_point": v3(c["impact_point"] if c else [0, 0, 0]), "position": v3(self.ned_from_mj(pos)),
                    "penetration_depth": 0.0, "time_stamp": self.time_ns,
                    "object_name": c["object_name"] if c else "", "object_id": c["object_id"] if c else -1}

        def spawn(object_name: str, asset_name: str, pose: dict[str, Any], scale: dict[str, Any],
                  physics_enabled: bool, is_blueprint: bool) -> str:
            if asset_name not in cfg.assets:
                raise RuntimeError(f"There were no objects with name {asset_name} found in the Registry")
            used = {o.slot for o in self.objects.values()}
            free = [i for i in range(cfg.marker_slots) if i not in used]
            if not free:
                raise RuntimeError(f"the stand-in's scene holds {cfg.marker_slots} markers; all are spawned")
            name = object_name
            matches = [n for n in self.objects if re.fullmatch(f".*{re.escape(object_name)}.*", n)]
            if matches:
                name += str(1 + max([int(m) for n in matches for m in re.findall(r"(\d+)$", n)] or [0]))
            self.objects[name] = _Object(slot=free[0], asset=asset_name)
            set_object_pose(name, pose, True)
            return name

        def set_object_pose(object_name: str, pose: dict[str, Any], teleport: bool) -> bool:
            obj = self.objects.get(object_name)
            if obj is None:
                return False
            p = self._mj_from_ned(_read_v(pose["position"]) - np.array(s["origin"]))
            if p[2] < -500.0:
                self.env.hide_marker(obj.slot)
            else:
                self.env.set_marker(obj.slot, p)
            return True

        def object_pose(object_name: str, ned: bool) -> dict[str, Any]:
            obj = self.objects.get(object_name)
            if obj is None:
                return {"position": v3([math.nan] * 3), "orientation": q4([math.nan] * 4)}
            p = self.env.markers.positions(self.env.data)[obj.slot]
            p = np.full(3, np.nan) if np.isnan(p).any() else self.ned_from_mj(p) + np.array(s["origin"])
            return {"position": v3(p), "orientation": q4([1.0, 0.0, 0.0, 0.0])}

        def destroy(object_name: str) -> bool:
            obj = self.objects.pop(object_name, None)
            if obj is not None:
                self.env.hide_marker(obj.slot)
            return obj is not None

        def set_seg(mesh_name: str, object_id: int, is_name_regex: bool) -> bool:
            if not cfg.segment_spawned:
                return False
            hits = [n for n in self.objects
                    if (re.fullmatch(mesh_name, n, re.IGNORECASE) if is_name_regex else n == mesh_name)]
            for n in hits:
                self.objects[n].seg_id = int(object_id)
            return bool(hits)

        def pause(is_paused: bool) -> None:
            self.paused = bool(is_paused)

        def continue_for_time(seconds: float) -> None:
            self._advance(round(float(seconds) / self.dt))
            self.paused = True

        def continue_for_frames(frames: int) -> None:
            self._advance(int(frames))
            self.paused = True

        def weather_parameter(param: int, val: float) -> None:
            self.weather[int(param)] = float(val)

        def enable_weather(enable: bool) -> None:
            self.weather_on = bool(enable)

        def get_lidar(lidar_name: str, vehicle_name: str) -> dict[str, Any]:
            self._vehicle(vehicle_name)
            return lidar_sweep(self, lidar_name)

        def get_images(requests: list[dict[str, Any]], vehicle_name: str) -> list[dict[str, Any]]:
            self._vehicle(vehicle_name)
            return render_images(self, requests)

        def vehicle_pose(vehicle_name: str) -> dict[str, Any]:
            k = kinematics(vehicle_name)
            return {"position": k["position"], "orientation": k["orientation"]}

        return {
            "ping": lambda: True,
            "getServerVersion": lambda: cfg.server_version,
            "getMinRequiredClientVersion": lambda: cfg.min_client_version,
            "getSettingsString": lambda: self.settings_text,
            "listVehicles": lambda: [s["vehicle"]],
            "simPause": pause,
            "simIsPaused": lambda: self.paused,
            "simContinueForTime": continue_for_time,
            "simContinueForFrames": continue_for_frames,
            "enableApiControl": lambda is_enabled, vehicle_name: self._vehicle(vehicle_name),
            "isApiControlEnabled": lambda vehicle_name: True,
            "armDisarm": lambda arm, vehicle_name: self._vehicle(vehicle_name) is None,
            "simSetVehiclePose": set_vehicle_pose,
            "simGetVehiclePose": vehicle_pose,
            "simGetGroundTruthKinematics": kinematics,
            "moveByVelocity": move_by_velocity,
            "cancelLastTask": lambda vehicle_name: None,
            "simGetImages": get_images,
            "getLidarData": get_lidar,
            "simGetCollisionInfo": collision,
            "simListAssets": lambda: list(cfg.assets),
            "simListSceneObjects": lambda name_regex: [n for n in ("Ground", *self.objects)
                                                       if re.fullmatch(name_regex, n)],
            "simSpawnObject": spawn,
            "simDestroyObject": destroy,
            "simSetObjectPose": set_object_pose,
            "simGetObjectPose": object_pose,
            "simSetSegmentationObjectID": set_seg,
            "simGetSegmentationObjectID": lambda mesh_name: self.objects[mesh_name].seg_id
            if mesh_name in self.objects else -1,
            "simSetObjectMaterial": lambda object_name, material_name, component_id:
                object_name in self.objects and material_name in cfg.materials,
            "simRunConsoleCommand": lambda command: True,
            "simEnableWeather": enable_weather,
            "simSetWeatherParameter": weather_parameter,
        }

    def close(self) -> None:
        """Free the MuJoCo renderer and lidar threads."""
        self.env.close()
