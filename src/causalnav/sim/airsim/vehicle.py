"""`AirSimVehicle`: the drone as the simulator shows it, in causalnav's world frame.

It owns the link (:class:`~causalnav.sim.airsim.client.Simulator`), the frame conversion and a
cache of what the sensors last reported (kinematics, lidar sweep, camera frame), dropped whenever
what they see may have changed (time advanced, a teleport, a marker moved): one
``simGetGroundTruthKinematics``, ``getLidarData`` or ``simGetImages`` per state at most.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from causalnav.geometry import yaw_quaternion
from causalnav.sim.airsim.client import Simulator, quat, vec
from causalnav.sim.airsim.config import AirSimConfig
from causalnav.sim.airsim.frames import NedFrame, sensor_points_to_vehicle
from causalnav.sim.airsim.scene import MARKER_PREFIX, decode_frame
from causalnav.sim.airsim.settings import DEPTH_PERSPECTIVE, SCENE, SEGMENTATION, SimSettings
from causalnav.sim.contract import CONTROL_RATE_HZ, Frame


class AirSimVehicle:
    """Motion and sensing of the settings' vehicle, world frame in and out.

    Args:
        sim: the connected simulator; settings: its checked settings; config: the env's config;
        image_size: side of the frames handed out, px.
    """

    def __init__(self, sim: Simulator, settings: SimSettings, config: AirSimConfig, image_size: int) -> None:
        self.sim, self.settings, self.config, self.image_size = sim, settings, config, int(image_size)
        self.frame = NedFrame(0.0 if config.ground_z is None else config.ground_z, settings.vehicle_origin)
        #: names of scene objects whose lidar hits and collisions are ignored (the markers)
        self.is_marker: Callable[[str], bool] = lambda name: name.startswith(MARKER_PREFIX)
        self._version = 0
        self._cache: dict[str, tuple[int, Any]] = {}

    def changed(self) -> None:
        """Forget what the sensors reported (call after anything that changes what they see)."""
        self._version += 1

    def _cached(self, key: str, make: Callable[[], Any]) -> Any:
        hit = self._cache.get(key)
        if hit is None or hit[0] != self._version:
            hit = (self._version, make())
            self._cache[key] = hit
        return hit[1]

    # ----------------------------------------------------------------- motion
    def teleport_ned(self, pos_ned: NDArray[np.float64], yaw: float) -> None:
        """Put the drone at rest at vehicle-frame NED ``pos_ned`` (3,) m, heading ``yaw`` (world rad).

        With ``settle_s > 0`` it hovers there that long (so the lidar sweeps from the new place)
        and is put back exactly; collisions on the way are cleared."""
        q_ned = self.frame.quaternion_to_ned(yaw_quaternion(yaw))
        self.sim.set_pose(pos_ned, q_ned)
        if self.config.settle_s > 0:
            self.sim.command((0.0, 0.0, 0.0), self.frame.yaw_to_ned_deg(yaw), self.config.command_duration_s)
            self.sim.advance(self.config.settle_s)
            self.sim.set_pose(pos_ned, q_ned)
        self.sim.collision()
        self.changed()

    def teleport(self, pos: NDArray[np.float64], yaw: float) -> None:
        """Put the drone at rest at world ``pos`` (3,) m with heading ``yaw`` rad."""
        self.teleport_ned(self.frame.to_ned(pos), yaw)

    def fly(self, velocity: NDArray[np.float64], yaw_setpoint: float) -> bool:
        """Command world ``velocity`` (3,) m/s and heading ``yaw_setpoint`` rad, advance one 50 ms
        step; return whether the drone hit something other than a marker."""
        self.sim.command(self.frame.vector_to_ned(velocity), self.frame.yaw_to_ned_deg(yaw_setpoint),
                         self.config.command_duration_s)
        self.sim.advance(1.0 / CONTROL_RATE_HZ)
        self.changed()
        hit = self.sim.collision()
        return bool(hit.has_collided) and not self.is_marker(str(hit.object_name))

    def hover(self, seconds: float) -> None:
        """Hold position (zero velocity, heading 0) for ``seconds`` of simulated time."""
        self.sim.command((0.0, 0.0, 0.0), 0.0, self.config.command_duration_s)
        self.sim.advance(seconds)
        self.changed()

    # ----------------------------------------------------------------- state
    def kinematics(self) -> dict[str, NDArray[np.float64]]:
        """The simulator's ground-truth kinematics (NED, see `Simulator.kinematics`)."""
        return self._cached("kinematics", self.sim.kinematics)  # type: ignore[no-any-return]

    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """World position (3,) m, quaternion (4,) w x y z, velocity (3,) m/s, FLU body rates (3,) rad/s."""
        k = self.kinematics()
        f = self.frame
        return (f.to_world(k["position"]), f.quaternion_to_world(k["orientation"]),
                f.vector_to_world(k["linear_velocity"]), f.vector_to_world(k["angular_velocity"]))

    # ----------------------------------------------------------------- sensors
    def lidar_ned(self) -> NDArray[np.float64]:
        """Vehicle-frame NED hits (M, 3) m of the last whole sweep; misses (zeros, label
        ``out_of_range``) and hits on markers dropped."""
        data = self.sim.lidar(self.settings.lidar.name)
        pts = np.asarray(data.point_cloud, dtype=np.float64).reshape(-1, 3)
        keep = np.any(pts != 0.0, axis=1)
        labels = list(data.groundtruth or [])
        if len(labels) == pts.shape[0]:
            names = {lab: lab != "out_of_range" and not self.is_marker(str(lab)) for lab in set(labels)}
            keep &= np.fromiter((names[lab] for lab in labels), dtype=bool, count=len(labels))
        k = self.kinematics()
        return sensor_points_to_vehicle(pts[keep], vec(data.pose.position), quat(data.pose.orientation),
                                        k["position"], k["orientation"])

    def lidar_world(self) -> NDArray[np.float64]:
        """The same hits in world m, (M, 3)."""
        return self._cached("lidar", lambda: self.frame.to_world(self.lidar_ned()))  # type: ignore[no-any-return]

    def camera_frame(self, segmentation: bool = False) -> Frame:
        """The camera's view at ``image_size`` px (simulator weather included, ours not)."""
        def grab() -> Frame:
            types = (SCENE, DEPTH_PERSPECTIVE, SEGMENTATION) if segmentation else (SCENE, DEPTH_PERSPECTIVE)
            return decode_frame(self.sim.images(self.settings.camera.name, types), self.image_size,
                                self.settings.camera.fov_deg)

        return self._cached("frame-seg" if segmentation else "frame", grab)  # type: ignore[no-any-return]
