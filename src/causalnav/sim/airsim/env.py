"""`AirSimEnv`: the causalnav env contract on a running Cosys-AirSim multirotor.

Observation, action and ``info`` are those of :class:`causalnav.sim.env.CausalNavEnv`:
``{"image": uint8 (H, W, 3), "depth": float32 (H, W) m along the optical axis, "state": float32
(13,)}`` (position (3, world m), quaternion (4, w x y z), velocity (3, world m/s), angular velocity
(3, body FLU rad/s)); action ``(vx, vy, vz m/s world, yaw rad)``. World = z up with z = 0 on the
ground (:mod:`causalnav.sim.airsim.frames`).

Lock-step at 20 Hz: the simulation stays paused; each ``step`` sends one velocity command
(``moveByVelocityAsync``: world velocity and a heading angle) and advances the simulation by
exactly 50 ms (``simContinueForTime``). The camera is read with ``simGetImages`` (Scene,
DepthPerspective turned into our depth, Segmentation decoded to colour indices), the lidar with
``getLidarData`` (sensor-frame points turned into world points, hits on markers removed),
collisions with ``simGetCollisionInfo`` (touching a marker does not count).

What does not exist here, said by the env: a procedural world and ground-truth occupancy.
``world`` and ``world_seed`` are None (rollouts report ``min_clearance`` as None; ``info
["world_seed"]`` is None) and ``reset`` has no ``world_seed`` option. Tasks place their markers
from the lidar, as the expert plans; ``reset(seed=...)`` re-places the drone at a seeded free
start found in a lidar map swept from the home (:mod:`causalnav.sim.airsim.start`).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError
from causalnav.geometry import camera_pose, quaternion_to_matrix, quaternion_yaw, wrap_angle
from causalnav.sim.airsim.client import Simulator
from causalnav.sim.airsim.config import AirSimConfig
from causalnav.sim.airsim.frames import camera_mount
from causalnav.sim.airsim.scene import AirSimCamera, SceneMarkers
from causalnav.sim.airsim.settings import read_settings
from causalnav.sim.airsim.start import find_free_start, survey
from causalnav.sim.airsim.vehicle import AirSimVehicle
from causalnav.sim.airsim.weather import describe, sim_weather_params
from causalnav.sim.contract import CONTROL_RATE_HZ, Frame, Task, check_action, check_image_size
from causalnav.tasks.protocol import make_task

#: Sub-streams of the episode seed, the MuJoCo env's (`default_rng([episode_seed, stream])`).
START_STREAM, TASK_STREAM = 1, 2


class AirSimEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """The drone of a running Cosys-AirSim, flown in lock-step.

    Args:
        image_size: side of the observed image, px; the settings' capture size must be a
            multiple of it (larger captures are reduced, see `decode_frame`).
        task: None, a registered task name or a `Task` object.
        config: `AirSimConfig` or its dict (address, names, start and marker settings).
        sim_weather, sim_weather_intensity: the simulator's weather (``weather_mode="simulator"``).
        render_mode: None or "rgb_array".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_RATE_HZ}  # noqa: RUF012
    #: No procedural world, no ground-truth occupancy (the rollout reports min_clearance None);
    #: harnesses that pick worlds by seed check ``procedural_world`` first.
    world: Any = None
    world_seed: int | None = None
    procedural_world = False
    has_ground_truth = False

    def __init__(self, image_size: int = 128, task: str | Task | None = None,
                 config: AirSimConfig | dict[str, Any] | None = None, sim_weather: str = "Clear-v0",
                 sim_weather_intensity: float = 1.0, render_mode: str | None = None) -> None:
        from causalnav.weather import resolve_weather_name

        cfg = config if isinstance(config, AirSimConfig) else AirSimConfig.from_dict(dict(config or {}))
        self.config = cfg
        self.image_size = check_image_size(image_size)
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode={render_mode!r}; allowed: None, 'rgb_array'")
        self.render_mode = render_mode
        self.task: Task | None = None if task is None else make_task(task)
        self.sim_weather = (resolve_weather_name(sim_weather), float(sim_weather_intensity))
        self._weather_params = sim_weather_params(*self.sim_weather)
        if cfg.weather_mode == "postprocess" and describe(self._weather_params):
            raise ConfigError("weather_mode='postprocess' keeps the simulator clear; apply the weather with "
                              "causalnav.weather.WeatherWrapper (gym.make does) instead of sim_weather")
        n = self.image_size
        self.action_space = gym.spaces.Box(
            low=np.array([-cfg.max_speed, -cfg.max_speed, -cfg.max_vertical_speed, -math.pi], np.float32),
            high=np.array([cfg.max_speed, cfg.max_speed, cfg.max_vertical_speed, math.pi], np.float32),
            dtype=np.float32)
        self.observation_space = gym.spaces.Dict({
            "image": gym.spaces.Box(0, 255, (n, n, 3), np.uint8),
            "depth": gym.spaces.Box(0.0, np.inf, (n, n), np.float32),
            "state": gym.spaces.Box(-np.inf, np.inf, (13,), np.float32),
        })
        self.episode_seed: int | None = None
        self.step_count = 0
        self.collided = False
        self.sim = Simulator(cfg.address, cfg.connect_timeout_s, cfg.rpc_timeout_s)
        try:
            self._connect()
        except BaseException:
            self.sim.close()
            raise

    def _connect(self) -> None:
        """Check the settings, take control, pause, survey the map, spawn the markers."""
        cfg, sim = self.config, self.sim
        self.settings = read_settings(sim.settings_string(), vehicle=cfg.vehicle, camera=cfg.camera,
                                      lidar=cfg.lidar, source=f"the simulator at {cfg.address}")
        cam = self.settings.camera
        if cam.size % self.image_size:
            raise ConfigError(f"camera {cam.name!r} captures {cam.size} px, not a multiple of image_size="
                              f"{self.image_size}; set Width/Height in the settings to a multiple of it")
        self.camera = AirSimCamera(self.image_size, cam.fov_deg)
        self._cam_offset, self._cam_quat = camera_mount(cam.offset_ned, cam.rpy_deg)
        SceneMarkers.check_assets(sim, cfg)  # before anything moves
        self._was_paused = sim.is_paused()
        sim.take_control(self.settings.vehicle)
        sim.pause(True)
        sim.set_weather(self._weather_params)
        self.vehicle = AirSimVehicle(sim, self.settings, cfg, self.image_size)
        found = survey(self.vehicle, cfg)
        self.frame, self.home, self.home_map = found.frame, found.home, found.home_map
        self._bounds, self._max_height = found.bounds, found.max_obstacle_height
        self.markers = SceneMarkers(sim, self.frame, cfg)
        self.vehicle.is_marker = self.markers.is_marker

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode at a seeded free start (or ``options={"start": (x, y, z), "yaw": a}``)
        and reset the task. There is no ``world_seed`` option: the map is the simulator's."""
        super().reset(seed=seed)
        options = dict(options or {})
        if "world_seed" in options:
            raise ConfigError("causalnav/AirSim-v0 has no procedural world: the map is the one the simulator "
                              "loaded, so reset(options={'world_seed': ...}) is not available")
        unknown = set(options) - {"start", "yaw"}
        if unknown:
            raise ConfigError(f"unknown reset option(s) {sorted(unknown)}; allowed: start, yaw")
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**63:
                raise ConfigError(f"seed={seed!r} must be a non-negative integer below 2**63")
            self.episode_seed = int(seed)
        else:
            self.episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        rng = np.random.default_rng([self.episode_seed, START_STREAM])
        for i in range(self.n_markers):
            self.hide_marker(i)
        if "start" in options:
            start = np.asarray(options["start"], np.float64)
            if start.shape != (3,) or not np.all(np.isfinite(start)):
                raise ConfigError(f"reset option start={options['start']!r} must be 3 finite world coordinates in m")
        else:
            start = self._seeded_start(rng)
        yaw = float(options.get("yaw", rng.uniform(-math.pi, math.pi)))
        if not math.isfinite(yaw):
            raise ConfigError(f"reset option yaw={yaw!r} must be a finite angle in rad")
        self.vehicle.teleport(start, yaw)
        self.step_count = 0
        self.collided = False
        if self.task is not None:
            self.task.reset(self, np.random.default_rng([self.episode_seed, TASK_STREAM]))
        info = self._info()
        if self.task is not None and hasattr(self.task, "info"):
            info.update(self.task.info())
        return self._observation(), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Hold ``action`` (vx, vy, vz m/s world, yaw rad) for one 50 ms step of simulated time.

        The velocity is clipped to the limits and the heading set point turns toward the yaw by at
        most ``max_yaw_rate * 50 ms``, as the MuJoCo drone's controller does."""
        if self.episode_seed is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        act = check_action(action)
        cfg = self.config
        v = act[:3].copy()
        speed = math.hypot(v[0], v[1])
        if speed > cfg.max_speed:
            v[:2] *= cfg.max_speed / speed
        v[2] = min(max(v[2], -cfg.max_vertical_speed), cfg.max_vertical_speed)
        yaw_now = self.yaw
        turn = cfg.max_yaw_rate / CONTROL_RATE_HZ
        collided = self.vehicle.fly(v, yaw_now + min(max(float(wrap_angle(act[3] - yaw_now)), -turn), turn))
        self.step_count += 1
        self.collided = self.collided or collided
        reward, terminated, extra = 0.0, False, {}
        if self.task is not None:
            reward, terminated, extra = self.task.step(self)
        info = self._info()
        info.update(extra)
        return self._observation(), float(reward), bool(terminated or collided), False, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """The camera image uint8 (H, W, 3) when ``render_mode="rgb_array"``, else None."""
        return self.render_frame().rgb if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Remove the markers, leave the simulator paused or running as found, disconnect."""
        sim = getattr(self, "sim", None)
        if sim is None or sim.client is None:
            return
        try:
            if hasattr(self, "markers"):
                self.markers.destroy()
            sim.pause(self._was_paused)
        finally:
            sim.close()

    def _seeded_start(self, rng: np.random.Generator) -> NDArray[np.float64]:
        cfg = self.config

        def accept(p: NDArray[np.float64]) -> bool:  # a fresh sweep from there sees nothing close
            self.vehicle.teleport(p, 0.0)
            scan = self.lidar_scan()
            return not bool(scan.size) or float(np.min(np.linalg.norm(scan - p, axis=1))) > cfg.start_clearance

        return find_free_start(self.home_map, self.home, rng, radius=cfg.start_radius, height=cfg.start_height,
                               clearance=cfg.start_clearance, bounds=self.bounds, attempts=cfg.start_attempts,
                               accept=accept)

    # ----------------------------------------------------------------- sensors
    def lidar_scan(self) -> NDArray[np.float64]:
        """One lidar sweep: world-frame hit points (M, 3) m (misses and markers dropped)."""
        return self.vehicle.lidar_world()

    def lidar_origin(self) -> NDArray[np.float64]:
        """Where the lidar's rays start, (3,) world m (the settings' mount on the body)."""
        pos, q, _, _ = self.vehicle.state()
        return pos + quaternion_to_matrix(q) @ self.frame.vector_to_world(self.settings.lidar.offset_ned)

    def render_frame(self, segmentation: bool = False) -> Frame:
        """The camera's current view without causalnav's weather: ``Frame(rgb, depth, seg)``.

        ``segmentation=True`` needs the markers in the simulator's instance segmentation (else
        ``ConfigError``: the target mask would not be exact)."""
        if segmentation and not self.markers.segmented:
            raise ConfigError(
                f"the simulator at {self.config.address} did not put the spawned markers into its instance "
                "segmentation (Cosys-AirSim segments the meshes it finds at start-up; the console command "
                "'ke * ForceUpdateInstanceSegmentation' did not add them), so there is no exact target mask: "
                "place the marker meshes in the map, or fly without segmentation")
        return self.vehicle.camera_frame(segmentation)

    def camera_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The camera's world position (3,) m and orientation (3, 3) (columns: x right, y up,
        z backward; MuJoCo's convention, see :mod:`causalnav.geometry`)."""
        pos, q, _, _ = self.vehicle.state()
        return camera_pose(pos, q, self._cam_offset, self._cam_quat)

    def camera_settings(self) -> dict[str, Any]:
        """The camera as stored with every episode: ``fovy_deg``, ``pos`` (3,) m and ``quat`` (4,)
        w x y z in the FLU body (MuJoCo's camera convention)."""
        return {"fovy_deg": self.camera.fov_deg, "pos": [float(v) for v in self._cam_offset],
                "quat": [float(v) for v in self._cam_quat]}

    def world_info(self) -> dict[str, Any]:
        """What identifies this map and its frame (stored with every episode, JSON-able)."""
        s = self.settings
        return {"kind": "airsim", "procedural": False, "ground_truth": False, "map_name": self.config.map_name,
                "address": self.config.address, "server_version": self.sim.server_version,
                "settings_sha256": s.sha256, "vehicle": s.vehicle, "camera": s.camera.name, "lidar": s.lidar.name,
                "ground_ned_z": self.frame.ground_ned_z, "vehicle_origin_ned": list(self.frame.vehicle_origin),
                "home": self.home.tolist(), "bounds": list(self.bounds),
                "max_obstacle_height": self.max_obstacle_height, "weather_mode": self.config.weather_mode,
                "sim_weather": describe(self._weather_params)}

    # ----------------------------------------------------------------- markers
    def set_marker(self, index: int, pos: np.ndarray) -> None:
        """Show marker ``index`` (0 = target cube, 1.. = hiking blazes) at world ``pos`` (3,) m."""
        self.markers.set(index, pos)
        self.vehicle.changed()

    def hide_marker(self, index: int) -> None:
        """Hide marker ``index``."""
        self.markers.hide(index)
        self.vehicle.changed()

    def set_marker_size(self, index: int, edge: float) -> None:
        """Only the size the markers were spawned at (``AirSimConfig.target_size`` and
        ``blaze_size``): the Unreal marker objects are not rescaled here."""
        spawned = self.config.target_size if index == 0 else self.config.blaze_size
        if edge != spawned:
            raise ConfigError(f"marker {index}: AirSim-v0 spawned it at {spawned} m; a {edge} m cube "
                              "is not supported there (set AirSimConfig.target_size, or use the MuJoCo "
                              "worlds)")

    def marker_positions(self) -> NDArray[np.float64]:
        """Positions (K, 3) in m of all markers, NaN rows for hidden ones."""
        return self.markers.positions()

    @property
    def n_markers(self) -> int:
        """K, the number of markers (target + blazes)."""
        return self.config.n_markers

    @property
    def target_geom_id(self) -> int:
        """The target's value in segmentation images (its segmentation colour index)."""
        return int(self.config.segmentation_id)

    # ----------------------------------------------------------------- state
    @property
    def position(self) -> NDArray[np.float64]:
        """Drone position (3,) world m."""
        return self.vehicle.state()[0]

    @property
    def yaw(self) -> float:
        """Drone heading in rad."""
        return float(quaternion_yaw(self.vehicle.state()[1]))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the flyable area, world m (config, else the lidar's reach)."""
        return tuple(float(v) for v in self._bounds)  # type: ignore[return-value]

    @property
    def max_obstacle_height(self) -> float:
        """Tallest obstacle, m (config, else the highest lidar hit seen from the home)."""
        return float(self._max_height)

    @property
    def control_rate_hz(self) -> float:
        """Control (and recording) rate, Hz."""
        return float(CONTROL_RATE_HZ)

    @property
    def time(self) -> float:
        """Simulated time since reset in s."""
        return self.step_count / CONTROL_RATE_HZ

    def sim_state(self) -> dict[str, NDArray[np.float64]]:
        """``qpos`` (7,) = world position + quaternion (w x y z), ``qvel`` (6,) = world velocity +
        FLU body rates, ``mocap_pos`` (K, 3) = marker world positions (hidden ones parked at
        (0, 0, -1000)): the MuJoCo env's layout, enough to re-render this instant."""
        pos, q, v, w = self.vehicle.state()
        return {"qpos": np.concatenate([pos, q]), "qvel": np.concatenate([v, w]),
                "mocap_pos": self.markers.parked_positions()}

    def restore_sim_state(self, state: dict[str, np.ndarray]) -> None:
        """Put the drone (at rest: velocities are not restored) and the markers where
        ``sim_state()`` recorded them."""
        qpos = np.asarray(state["qpos"], np.float64)
        marks = np.asarray(state["mocap_pos"], np.float64)
        if qpos.shape != (7,) or marks.shape != (self.n_markers, 3):
            raise ConfigError(f"sim state has qpos {qpos.shape} and mocap_pos {marks.shape}; this env needs "
                              f"(7,) and ({self.n_markers}, 3)")
        self.vehicle.teleport(qpos[:3], float(quaternion_yaw(qpos[3:])))
        for i, p in enumerate(marks):
            if p[2] < -500.0:
                self.hide_marker(i)
            else:
                self.set_marker(i, p)

    def _observation(self) -> dict[str, np.ndarray]:
        frame = self.render_frame()
        pos, q, v, w = self.vehicle.state()
        return {"image": frame.rgb, "depth": frame.depth,
                "state": np.concatenate([pos, q, v, w]).astype(np.float32)}

    def _info(self) -> dict[str, Any]:
        pos, q, v, _ = self.vehicle.state()
        info: dict[str, Any] = {
            "position": pos, "quaternion": q, "velocity": v, "yaw": float(quaternion_yaw(q)),
            "collision": bool(self.collided), "step": self.step_count, "time": self.time,
            "world_seed": None, "episode_seed": self.episode_seed,
            "weather": {"name": self.sim_weather[0], "intensity": self.sim_weather[1], "mode": "simulator",
                        "episode_seed": self.episode_seed, "step": self.step_count},
        }
        target = self.markers.positions()[0]
        if np.all(np.isfinite(target)):
            info["target"] = target
        return info
