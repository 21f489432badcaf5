"""`CausalNavEnv`: the quadrotor in a procedural world as a Gymnasium environment.

Observation ``{"image": uint8 (H, W, 3), "depth": float32 (H, W) m, "state": float32 (13,)}``
with state = position (3, world m), quaternion (4, w x y z), linear velocity (3, world m/s),
angular velocity (3, body rad/s). Action ``float32 (4,) = (vx, vy, vz, yaw)``: world-frame velocity
command in m/s (clipped to the speed limits) and the heading target in rad, held for one 50 ms
control step. Weather and the time limit are wrappers (see `causalnav.sim.registry`).

Seeding only through ``reset(seed=...)``: the episode seed derives the world seed (unless
``options={"world_seed": ...}``), the start pose and the task's random stream. Compiled worlds are
cached, so resets into the same world are cheap.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from causalnav.errors import ConfigError
from causalnav.geometry import quaternion_yaw, yaw_quaternion
from causalnav.sim.camera import CameraRenderer, validate_image_size
from causalnav.sim.contract import Frame, Task, check_action
from causalnav.sim.controller import VelocityController
from causalnav.sim.drone import DroneConfig
from causalnav.sim.lidar import Lidar, LidarConfig
from causalnav.sim.markers import MarkerConfig, Markers
from causalnav.sim.scene import Scene, SceneCache
from causalnav.tasks.protocol import make_task

#: Sub-streams of the episode seed: `default_rng([episode_seed, stream])`.
WORLD_STREAM, START_STREAM, TASK_STREAM = 0, 1, 2
#: Compiled worlds kept per env (each holds its textures and meshes).
WORLD_CACHE_SIZE = 2
SIM_STATE_KEYS = ("qpos", "qvel", "mocap_pos")


def derive_world_seed(episode_seed: int) -> int:
    """World seed (non-negative int < 2**31) used for an episode seed when none is given."""
    return int(np.random.SeedSequence([int(episode_seed), WORLD_STREAM]).generate_state(1)[0] & 0x7FFFFFFF)


def _check_seed(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 0 <= int(value) < 2**63:
        raise ConfigError(f"{name}={value!r} must be a non-negative integer below 2**63")
    return int(value)


class CausalNavEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """The drone in a world of kind `world` with a forward camera of `image_size` px.

    Args:
        world: world kind (`causalnav.worlds.WORLD_KINDS`, e.g. "forest", "neighborhood").
        image_size: camera resolution in px (positive, even).
        task: None for free flight, a registered task name, or a `Task` object.
        drone, lidar, markers: configs of the drone, the lidar and the marker set.
        world_kwargs: extra `WorldSpec` fields (size, density, texture_size).
        merged: build static visuals merged into one mesh per material (and tile, when
            ``world_kwargs["tile_size"]`` is set; False: one geom per object).
        cull: leave out of each frame the static visuals outside the camera's view (the same
            pixels, bit for bit, for less work); False draws every geom (the reference).
        camera: False renders no observation: ``image`` and ``depth`` are all zeros, for pilots
            that never read them (the expert, the blind baselines); ``render_frame`` still renders.
            The attribute ``camera_on`` switches it between episodes.
        start_height: (low, high) start altitude range in m.
        start_clearance: free radius around the start position in m.
        render_mode: None or "rgb_array" (`render()` returns the clear camera image).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012
    #: ``reset(options={"world_seed": ...})`` picks one of the seeded worlds (see ``FlightEnv``)
    procedural_world = True

    def __init__(self, world: str = "forest", image_size: int = 128, task: str | Task | None = None,
                 drone: DroneConfig | None = None, lidar: LidarConfig | None = None,
                 markers: MarkerConfig | None = None, world_kwargs: dict[str, Any] | None = None,
                 merged: bool = True, cull: bool = True, camera: bool = True, start_height: tuple[float, float] = (1.5, 3.0),
                 start_clearance: float = 1.5, render_mode: str | None = None) -> None:
        from causalnav.worlds import WORLD_KINDS, WorldSpec

        if world not in WORLD_KINDS:
            from causalnav.errors import unknown_name

            raise unknown_name("world", world, WORLD_KINDS)
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode={render_mode!r}; allowed: None, 'rgb_array'")
        self.world_kind = world
        self.image_size = validate_image_size(image_size)
        self.drone_config = drone or DroneConfig()
        self.lidar_config = lidar or LidarConfig()
        self.marker_config = markers or MarkerConfig()
        self.world_kwargs = dict(world_kwargs or {})
        WorldSpec(kind=world, seed=0, **self.world_kwargs)  # validate the fields now
        self.merged = bool(merged)
        self.cull = bool(cull)
        self.camera_on = bool(camera)
        lo, hi = (float(v) for v in start_height)
        if not 0.3 <= lo <= hi:
            raise ConfigError(f"start_height={start_height!r} must be (low, high) m with 0.3 <= low <= high")
        if not (math.isfinite(start_clearance) and start_clearance >= 0.3):
            raise ConfigError(f"start_clearance={start_clearance!r} must be a distance >= 0.3 m")
        self.start_height = (lo, hi)
        self.start_clearance = float(start_clearance)
        self.render_mode = render_mode
        self.task: Task | None = None if task is None else make_task(task)
        cfg = self.drone_config
        self.action_space = gym.spaces.Box(
            low=np.array([-cfg.max_speed, -cfg.max_speed, -cfg.max_vertical_speed, -math.pi], np.float32),
            high=np.array([cfg.max_speed, cfg.max_speed, cfg.max_vertical_speed, math.pi], np.float32),
            dtype=np.float32,
        )
        n = self.image_size
        self.observation_space = gym.spaces.Dict({
            "image": gym.spaces.Box(0, 255, (n, n, 3), np.uint8),
            "depth": gym.spaces.Box(0.0, np.inf, (n, n), np.float32),
            "state": gym.spaces.Box(-np.inf, np.inf, (13,), np.float32),
        })
        self._cache = SceneCache(world, self.world_kwargs, self.drone_config, self.marker_config, self.image_size,
                                 merged=self.merged, size=WORLD_CACHE_SIZE)
        self._scene: Scene | None = None
        self._camera: CameraRenderer | None = None
        self._lidar: Lidar | None = None
        self.world: Any = None
        self.world_seed: int | None = None
        self.episode_seed: int | None = None
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.step_count = 0
        self.collided = False

    # ----------------------------------------------------------------- world handling
    @property
    def target_geom_id(self) -> int:
        """Geom id of the target cube (marker 0), as found in segmentation images."""
        return int(self._require().markers.geom_ids[0])

    @property
    def world_spec(self) -> Any:
        """`WorldSpec` of the current world."""
        return self._require().world.spec if hasattr(self.world, "spec") else None

    def _require(self) -> CausalNavEnv:
        if self.data is None:
            raise RuntimeError("call reset() before using the env")
        return self

    def _load_world(self, world_seed: int) -> None:
        if world_seed == self.world_seed and self.data is not None:
            return
        world, scene = self._cache.get(world_seed)
        self._close_sensors()
        self.world, self._scene, self.world_seed = world, scene, world_seed
        self.model = scene.model
        self.data = mujoco.MjData(scene.model)
        self._camera = CameraRenderer(scene.model, self.image_size, scene.drone.camera_id, cull=self.cull)
        self._lidar = Lidar(scene.model, self.lidar_config, scene.drone.body_id)
        self.markers = Markers(scene.model, self.marker_config)
        self.controller = VelocityController(self.drone_config, scene.drone)

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode: build (or reuse) the world, place the drone at a free start, reset the task.

        options: ``{"world_seed": int}`` fixes the world independently of `seed`;
        ``{"start": (x, y, z), "yaw": rad}`` fixes the start pose.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"world_seed", "start", "yaw"}
        if unknown:
            raise ConfigError(f"unknown reset option(s) {sorted(unknown)}; allowed: world_seed, start, yaw")
        if seed is not None:
            self.episode_seed = _check_seed("seed", seed)
        else:
            self.episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        if "world_seed" in options:
            world_seed = _check_seed("world_seed", options["world_seed"])
        else:
            world_seed = derive_world_seed(self.episode_seed)
        self._load_world(world_seed)
        model, data = self.model, self.data
        assert model is not None and data is not None
        mujoco.mj_resetData(model, data)
        rng = np.random.default_rng([self.episode_seed, START_STREAM])
        if "start" in options:
            start = np.asarray(options["start"], np.float64)
            if start.shape != (3,) or not np.all(np.isfinite(start)):
                raise ConfigError(f"reset option start={options['start']!r} must be 3 finite world coordinates in m")
        else:
            try:
                start = np.asarray(self.world.sample_free_position(
                    rng, z_range=self.start_height, clearance=self.start_clearance), np.float64)
            except ConfigError as err:
                raise ConfigError(
                    f"reset(seed={self.episode_seed}): world seed {world_seed} gives no free start position "
                    f"({err}); try another seed or a lower world density"
                ) from err
        yaw = float(options.get("yaw", rng.uniform(-math.pi, math.pi)))
        if not math.isfinite(yaw):
            raise ConfigError(f"reset option yaw={yaw!r} must be a finite angle in rad")
        h = self._scene.drone  # type: ignore[union-attr]
        data.qpos[h.qpos_adr:h.qpos_adr + 3] = start
        data.qpos[h.qpos_adr + 3:h.qpos_adr + 7] = yaw_quaternion(yaw)
        self.markers.hide_all(data)
        self.markers.reset_sizes(self.model)  # a task sets its own (static: target_size)
        self.controller.reset(yaw)
        self.step_count = 0
        self.collided = False
        mujoco.mj_forward(model, data)
        if self.task is not None:
            self.task.reset(self, np.random.default_rng([self.episode_seed, TASK_STREAM]))
            mujoco.mj_forward(model, data)
        info = self._info()
        if self.task is not None and hasattr(self.task, "info"):
            info.update(self.task.info())  # the same entries as after each step
        return self._observation(), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Hold the command `action` (vx, vy, vz m/s world, yaw rad) for one control step (50 ms)."""
        self._require()
        act = check_action(action)
        model, data = self.model, self.data
        assert model is not None and data is not None
        h = self._scene.drone  # type: ignore[union-attr]
        current_yaw = quaternion_yaw(data.qpos[h.qpos_adr + 3:h.qpos_adr + 7])
        self.controller.set_command(act[:3], float(act[3]), current_yaw)
        gid = h.collision_geom_id
        collided = False
        for _ in range(self.drone_config.substeps):
            self.controller.apply(model, data)
            mujoco.mj_step(model, data)
            if data.ncon and (data.contact.geom[:data.ncon] == gid).any():
                collided = True
                break
        self.step_count += 1
        self.collided = self.collided or collided
        reward, terminated, extra = 0.0, False, {}
        if self.task is not None:
            reward, terminated, extra = self.task.step(self)
            mujoco.mj_forward(model, data)
        info = self._info()
        info.update(extra)
        return self._observation(), float(reward), bool(terminated or collided), False, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """The clear camera image uint8 (H, W, 3) when ``render_mode="rgb_array"``, else None."""
        if self.render_mode != "rgb_array":
            return None
        return self.render_frame().rgb

    def _close_sensors(self) -> None:
        if self._camera is not None:
            self._camera.close()
        self._camera = None
        if self._lidar is not None:
            self._lidar.close()
        self._lidar = None

    def close(self) -> None:
        """Free the renderer, the lidar threads and the cached worlds."""
        self._close_sensors()
        self._cache.clear()
        self.data = None
        self.model = None
        self.world_seed = None

    # ----------------------------------------------------------------- sensors and markers
    def render_frame(self, segmentation: bool = False) -> Frame:
        """Render the current state without weather: `Frame(rgb, depth, seg)` at `image_size` px."""
        self._require()
        assert self._camera is not None
        return self._camera.render(self.data, segmentation=segmentation)

    @property
    def camera(self) -> CameraRenderer:
        """The forward camera renderer (``size``, ``intrinsics()``)."""
        self._require()
        assert self._camera is not None
        return self._camera

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera's world position (3,) m and orientation (3, 3) (columns: x right, y up,
        z backward; MuJoCo's convention, see :mod:`causalnav.geometry`)."""
        return self.camera.pose(self.data)

    def camera_settings(self) -> dict[str, Any]:
        """The camera as stored with every episode: ``fovy_deg``, ``pos`` (3,) m and ``quat`` (4,)
        w x y z in the body frame (MuJoCo's camera convention)."""
        model, cam = self._require().model, self.camera.camera_id
        return {"fovy_deg": float(model.cam_fovy[cam]),  # type: ignore[union-attr]
                "pos": [float(v) for v in model.cam_pos[cam]],  # type: ignore[union-attr]
                "quat": [float(v) for v in model.cam_quat[cam]]}  # type: ignore[union-attr]

    def world_info(self) -> dict[str, Any]:
        """The current world as stored with every episode (``WorldSpec.to_dict()``)."""
        return self._require().world.spec.to_dict()  # type: ignore[no-any-return]

    def lidar_origin(self) -> np.ndarray:
        """Where the lidar's rays start, (3,) world m."""
        return self.lidar.origin(self.data)

    def lidar_scan(self) -> np.ndarray:
        """One lidar sweep from the drone: world-frame hit points (M, 3) in m (misses dropped)."""
        return self.lidar.scan(self.data, self.yaw)

    @property
    def lidar(self) -> Lidar:
        """The lidar of the current world (directions, raw distances)."""
        self._require()
        assert self._lidar is not None
        return self._lidar

    def set_marker(self, index: int, pos: np.ndarray) -> None:
        """Show marker `index` (0 = target cube, 1.. = hiking blazes) at world position `pos` (3,) m."""
        self._require()
        self.markers.set(self.data, index, pos)
        mujoco.mj_kinematics(self.model, self.data)

    def set_marker_size(self, index: int, edge: float) -> None:
        """Make marker `index` a cube of `edge` m (until the next reset, which restores the
        marker config's sizes)."""
        self._require()
        self.markers.set_size(self.model, index, edge)

    def hide_marker(self, index: int) -> None:
        """Hide marker `index`."""
        self._require()
        self.markers.hide(self.data, index)
        mujoco.mj_kinematics(self.model, self.data)

    def marker_positions(self) -> np.ndarray:
        """Positions (K, 3) in m of all markers, NaN rows for hidden ones."""
        self._require()
        return self.markers.positions(self.data)

    @property
    def n_markers(self) -> int:
        """K, the number of markers (target + blazes)."""
        return self.marker_config.count

    # ----------------------------------------------------------------- state
    @property
    def position(self) -> np.ndarray:
        """Drone position (3,) world m."""
        h = self._require()._scene.drone  # type: ignore[union-attr]
        return self.data.qpos[h.qpos_adr:h.qpos_adr + 3].copy()  # type: ignore[union-attr]

    @property
    def yaw(self) -> float:
        """Drone heading in rad."""
        h = self._require()._scene.drone  # type: ignore[union-attr]
        return quaternion_yaw(self.data.qpos[h.qpos_adr + 3:h.qpos_adr + 7])  # type: ignore[union-attr]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the flyable area, world m."""
        return tuple(self._require().world.bounds)  # type: ignore[return-value]

    @property
    def max_obstacle_height(self) -> float:
        """Height of the tallest obstacle, m (hiking scales its blaze heights to it)."""
        return float(self._require().world.max_obstacle_height)

    @property
    def control_rate_hz(self) -> float:
        """Control (and recording) rate, Hz: one step lasts ``1 / control_rate_hz`` s."""
        return float(self.drone_config.control_rate_hz)

    @property
    def time(self) -> float:
        """Simulated time since reset in s."""
        return self.step_count * self.drone_config.control_dt

    def sim_state(self) -> dict[str, np.ndarray]:
        """Copies of qpos (nq,), qvel (nv,) and mocap_pos (K, 3): enough to re-render this instant."""
        self._require()
        d = self.data
        return {"qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "mocap_pos": d.mocap_pos.copy()}  # type: ignore[union-attr]

    def restore_sim_state(self, state: dict[str, np.ndarray]) -> None:
        """Set the simulator to a state from `sim_state()` (same world and marker set) and recompute kinematics."""
        self._require()
        d = self.data
        assert d is not None
        for key in SIM_STATE_KEYS:
            if key not in state:
                raise ConfigError(f"sim state lacks {key!r}; it needs {SIM_STATE_KEYS}")
            value = np.asarray(state[key], np.float64)
            target = getattr(d, key)
            if value.shape != target.shape:
                raise ConfigError(
                    f"sim state {key} has shape {value.shape}, this env needs {target.shape} "
                    "(was it recorded with another marker set?)"
                )
            target[...] = value
        self.markers.sync_from(d)
        mujoco.mj_forward(self.model, d)

    def _observation(self) -> dict[str, np.ndarray]:
        assert self._camera is not None and self.data is not None
        n = self.image_size
        if self.camera_on:
            frame = self._camera.render(self.data)
            image, depth = frame.rgb, frame.depth
        else:
            image, depth = np.zeros((n, n, 3), np.uint8), np.zeros((n, n), np.float32)
        d = self.data
        h = self._scene.drone  # type: ignore[union-attr]
        state = np.concatenate([d.qpos[h.qpos_adr:h.qpos_adr + 7], d.qvel[h.qvel_adr:h.qvel_adr + 6]])
        return {"image": image, "depth": depth, "state": state.astype(np.float32)}

    def _info(self) -> dict[str, Any]:
        d = self.data
        assert d is not None
        h = self._scene.drone  # type: ignore[union-attr]
        quat = d.qpos[h.qpos_adr + 3:h.qpos_adr + 7].copy()
        info: dict[str, Any] = {
            "position": d.qpos[h.qpos_adr:h.qpos_adr + 3].copy(),
            "quaternion": quat,
            "velocity": d.qvel[h.qvel_adr:h.qvel_adr + 3].copy(),
            "yaw": quaternion_yaw(quat),
            "collision": bool(self.collided),
            "step": self.step_count,
            "time": self.time,
            "world_seed": self.world_seed,
            "episode_seed": self.episode_seed,
        }
        if self.markers.visible[0]:
            info["target"] = d.mocap_pos[self.markers.mocap_ids[0]].copy()
        return info
