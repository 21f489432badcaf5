"""The RPC link to a running Cosys-AirSim multirotor: every call the backend makes, in one class.

:class:`Simulator` wraps ``cosysairsim.MultirotorClient`` (imported only here, on first use) and
never hangs: the address is probed with a plain socket within ``connect_timeout_s``, the
handshake (``ping``, ``getServerVersion``, ``getMinRequiredClientVersion``) runs on a client whose
requests time out after ``connect_timeout_s``, and every later request after ``rpc_timeout_s``
(rpc-msgpack counts its timeouts in whole seconds). Failures raise :class:`SimulatorError`
naming the address and the call.

Positions here are NED (vehicle frame for the vehicle, global frame for scene objects), angles
in the simulator's units; :mod:`causalnav.sim.airsim.frames` converts.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import CausalnavError, ConfigError

DEFAULT_ADDRESS = "127.0.0.1:41451"
#: The environment variable that gives the simulator's address to ``gym.make`` and the CLI.
ADDRESS_ENV = "CAUSALNAV_AIRSIM_ADDRESS"
INSTALL_HINT = 'pip install -e ".[airsim]" (or pip install "cosysairsim==3.5.0")'
T = TypeVar("T")


class SimulatorError(CausalnavError):
    """The simulator is not there, speaks another API version, or failed a call."""


def import_client() -> ModuleType:
    """The ``cosysairsim`` module; ``ConfigError`` saying what to install when it is missing."""
    try:
        import cosysairsim
    except ImportError as err:
        raise ConfigError(
            f"causalnav/AirSim-v0 needs the Cosys-AirSim Python client, which is not installed ({err}): "
            f"{INSTALL_HINT}"
        ) from err
    return cosysairsim


def parse_address(address: str) -> tuple[str, int]:
    """``"host:port"`` -> (host, port); ``ConfigError`` for anything else."""
    host, sep, port = str(address).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"address={address!r} must be 'host:port', e.g. {DEFAULT_ADDRESS!r}")
    return host, int(port)


def _pose(airsim: ModuleType, pos: Sequence[float], quat: Sequence[float]) -> Any:
    """An ``airsim.Pose`` from NED position (3,) m and quaternion (4,) w x y z."""
    w, x, y, z = (float(v) for v in quat)
    return airsim.Pose(airsim.Vector3r(*(float(v) for v in pos)), airsim.Quaternionr(x, y, z, w))


def vec(v: Any) -> NDArray[np.float64]:
    """(3,) from an ``airsim.Vector3r``."""
    return np.array([v.x_val, v.y_val, v.z_val], dtype=np.float64)


def quat(q: Any) -> NDArray[np.float64]:
    """(4,) w x y z from an ``airsim.Quaternionr``."""
    return np.array([q.w_val, q.x_val, q.y_val, q.z_val], dtype=np.float64)


class Simulator:
    """A connected, version-checked Cosys-AirSim server driving the vehicle ``vehicle``.

    Args:
        address: ``"host:port"`` of the simulator's RPC server.
        connect_timeout_s: limit of the probe and of each handshake request, s.
        rpc_timeout_s: limit of every later request, s.
    """

    def __init__(self, address: str, connect_timeout_s: float = 5.0, rpc_timeout_s: float = 30.0) -> None:
        self.airsim = import_client()
        self.address = address
        host, port = parse_address(address)
        self.rpc_timeout_s = float(rpc_timeout_s)
        self.vehicle = ""
        try:
            socket.create_connection((host, port), timeout=connect_timeout_s).close()
        except OSError as err:
            raise SimulatorError(
                f"no simulator answers at {address} ({err}); start Cosys-AirSim with causalnav's settings "
                f"(see docs/guide/airsim.md) or give its address (address=... or {ADDRESS_ENV})"
            ) from err
        shake = self.airsim.MultirotorClient(host, port, timeout_value=max(1, math.ceil(connect_timeout_s)))
        try:
            self.client = shake
            self.call("ping", shake.ping)
            self.server_version = int(self.call("getServerVersion", shake.getServerVersion))
            self.min_client_version = int(self.call("getMinRequiredClientVersion", shake.getMinRequiredClientVersion))
        finally:
            self._detach(shake)
        self.client_version = int(self.airsim.MultirotorClient.getClientVersion())
        self.min_server_version = int(self.airsim.MultirotorClient.getMinRequiredServerVersion())
        if self.server_version < self.min_server_version or self.client_version < self.min_client_version:
            raise SimulatorError(
                f"the simulator at {address} speaks AirSim RPC API version {self.server_version} and needs "
                f"clients of version >= {self.min_client_version}; this client (cosysairsim "
                f"{getattr(self.airsim, '__version__', '?')}) speaks version {self.client_version} and needs "
                f"servers of version >= {self.min_server_version}: use the Cosys-AirSim build and the "
                "cosysairsim release that go together (causalnav pins cosysairsim==3.5.0)"
            )
        self.client = self.airsim.MultirotorClient(host, port, timeout_value=max(1, math.ceil(rpc_timeout_s)))

    @staticmethod
    def _detach(client: Any) -> None:
        """Close a client and stop its once-a-second timeout callback."""
        session = client.client
        session.close()
        session._loop.dettach_periodic_callback()  # rpc-msgpack leaves it running otherwise

    def call(self, what: str, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)``, re-raising any failure as ``SimulatorError`` naming ``what``."""
        try:
            return fn(*args)
        except CausalnavError:
            raise
        except Exception as err:  # msgpackrpc raises RPCError, TimeoutError, TransportError, ...
            raise SimulatorError(f"the simulator at {self.address} failed on {what}: {err}") from err

    def close(self) -> None:
        """Drop the connection (idempotent)."""
        if getattr(self, "client", None) is not None:
            self._detach(self.client)
            self.client = None

    # ----------------------------------------------------------------- session and clock
    def settings_string(self) -> str:
        """The settings JSON the simulator runs with (``getSettingsString``)."""
        return str(self.call("getSettingsString", self.client.getSettingsString))

    def take_control(self, vehicle: str) -> None:
        """Drive ``vehicle`` by API (``enableApiControl``, ``armDisarm``)."""
        self.vehicle = vehicle
        self.call("enableApiControl", self.client.enableApiControl, True, vehicle)
        self.call("armDisarm", self.client.armDisarm, True, vehicle)

    def pause(self, paused: bool) -> None:
        """``simPause``."""
        self.call("simPause", self.client.simPause, bool(paused))

    def is_paused(self) -> bool:
        """``simIsPaused``."""
        return bool(self.call("simIsPaused", self.client.simIsPause))

    def advance(self, seconds: float) -> None:
        """Run the paused simulation for ``seconds`` and wait until it is paused again
        (``simContinueForTime``, then ``simIsPaused`` until true, at most ``rpc_timeout_s``)."""
        self.call("simContinueForTime", self.client.simContinueForTime, float(seconds))
        deadline = time.monotonic() + self.rpc_timeout_s
        while not self.is_paused():
            if time.monotonic() > deadline:
                raise SimulatorError(f"the simulator at {self.address} did not pause again within "
                                     f"{self.rpc_timeout_s:g} s after simContinueForTime({seconds:g})")
            time.sleep(0.001)

    # ----------------------------------------------------------------- vehicle
    def set_pose(self, pos_ned: Sequence[float], quat_ned: Sequence[float]) -> None:
        """Teleport the vehicle (``simSetVehiclePose``, collisions ignored on the way)."""
        self.call("simSetVehiclePose", self.client.simSetVehiclePose, _pose(self.airsim, pos_ned, quat_ned),
                  True, self.vehicle)

    def kinematics(self) -> dict[str, NDArray[np.float64]]:
        """``simGetGroundTruthKinematics``: ``position`` (3,) NED m, ``orientation`` (4,) w x y z,
        ``linear_velocity`` (3,) NED m/s, ``angular_velocity`` (3,) FRD body rad/s."""
        k = self.call("simGetGroundTruthKinematics", self.client.simGetGroundTruthKinematics, self.vehicle)
        return {"position": vec(k.position), "orientation": quat(k.orientation),
                "linear_velocity": vec(k.linear_velocity), "angular_velocity": vec(k.angular_velocity)}

    def command(self, velocity_ned: Sequence[float], yaw_deg: float, duration_s: float) -> None:
        """``moveByVelocityAsync``: world (NED) velocity m/s, heading angle in degrees, for
        ``duration_s`` s of simulated time (the next command replaces it)."""
        a = self.airsim
        vx, vy, vz = (float(v) for v in velocity_ned)
        self.call("moveByVelocity", self.client.moveByVelocityAsync, vx, vy, vz, float(duration_s),
                  a.DrivetrainType.MaxDegreeOfFreedom, a.YawMode(False, float(yaw_deg)), self.vehicle)

    def collision(self) -> Any:
        """``simGetCollisionInfo`` (the server clears it on every read)."""
        return self.call("simGetCollisionInfo", self.client.simGetCollisionInfo, self.vehicle)

    # ----------------------------------------------------------------- sensors
    def images(self, camera: str, image_types: Sequence[int]) -> list[Any]:
        """``simGetImages``: uncompressed uint8 for Scene/Segmentation, float for depth types."""
        requests = [self.airsim.ImageRequest(camera, t, t in (1, 2), False) for t in image_types]
        return list(self.call("simGetImages", self.client.simGetImages, requests, self.vehicle))

    def lidar(self, name: str) -> Any:
        """``getLidarData``: the last whole sweep (points in the sensor's FRD frame)."""
        return self.call("getLidarData", self.client.getLidarData, name, self.vehicle)

    # ----------------------------------------------------------------- scene objects
    def assets(self) -> list[str]:
        """``simListAssets``."""
        return [str(a) for a in self.call("simListAssets", self.client.simListAssets)]

    def scene_objects(self, regex: str) -> list[str]:
        """``simListSceneObjects``."""
        return [str(a) for a in self.call("simListSceneObjects", self.client.simListSceneObjects, regex)]

    def spawn(self, name: str, asset: str, pos_global: Sequence[float], scale: float) -> str:
        """``simSpawnObject`` without physics; returns the name the simulator gave it."""
        a = self.airsim
        return str(self.call("simSpawnObject", self.client.simSpawnObject, name, asset,
                             _pose(a, pos_global, (1.0, 0.0, 0.0, 0.0)), a.Vector3r(scale, scale, scale),
                             False, False))

    def destroy(self, name: str) -> None:
        """``simDestroyObject``."""
        self.call("simDestroyObject", self.client.simDestroyObject, name)

    def move_object(self, name: str, pos_global: Sequence[float]) -> None:
        """``simSetObjectPose`` (teleport, upright)."""
        ok = self.call("simSetObjectPose", self.client.simSetObjectPose, name,
                       _pose(self.airsim, pos_global, (1.0, 0.0, 0.0, 0.0)), True)
        if ok is False:
            raise SimulatorError(f"the simulator at {self.address} could not move scene object {name!r} "
                                 "(simSetObjectPose returned false; is it movable?)")

    def set_segmentation_id(self, pattern: str, object_id: int) -> bool:
        """``simSetSegmentationObjectID`` for the meshes matching the regex ``pattern``
        (case-insensitive); whether any matched."""
        return bool(self.call("simSetSegmentationObjectID", self.client.simSetSegmentationObjectID, pattern,
                              int(object_id), True))

    def console(self, command: str) -> bool:
        """``simRunConsoleCommand`` (Unreal's console)."""
        return bool(self.call("simRunConsoleCommand", self.client.simRunConsoleCommand, command))

    def set_material(self, name: str, material: str) -> None:
        """``simSetObjectMaterial``."""
        if not self.call("simSetObjectMaterial", self.client.simSetObjectMaterial, name, material, 0):
            raise ConfigError(f"the simulator at {self.address} has no material {material!r} for {name!r}; "
                              "give marker_material=None or a material of your project")

    # ----------------------------------------------------------------- weather
    def set_weather(self, params: dict[int, float]) -> None:
        """``simEnableWeather`` (on when any value is > 0) and ``simSetWeatherParameter`` for each
        ``WeatherParameter`` value -> intensity in [0, 1]."""
        on = any(v > 0 for v in params.values())
        self.call("simEnableWeather", self.client.simEnableWeather, on)
        for param, value in params.items():
            self.call("simSetWeatherParameter", self.client.simSetWeatherParameter, int(param), float(value))
