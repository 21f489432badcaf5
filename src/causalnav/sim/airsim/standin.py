"""A stand-in for Cosys-AirSim: the RPC calls `AirSimEnv` makes, answered by a causalnav MuJoCo world.

The real ``cosysairsim`` client connects to it as to Unreal (msgpack-rpc over loopback,
:mod:`causalnav.sim.airsim.rpc`), so the AirSim backend, its settings checks and every pilot can
be run end to end without Unreal: in the tests, and by anyone trying the README's AirSim commands
(``python -m causalnav.sim.airsim standin``). Behind the calls a `CausalNavEnv` world lives on the
server's worker thread:

- frames: the vehicle frame's NED origin is the MuJoCo ground point ``origin`` (integer x, y, so
  the 1 m voxels line up), hence the AirSim env's world (ground_ned_z = 0) is MuJoCo's shifted by
  ``-origin``; scene objects are placed in the global frame, offset by the settings' vehicle X, Y, Z;
- motion: ``moveByVelocity`` sets the MuJoCo velocity controller (the same heading rule), and
  ``simContinueForTime(t)`` runs ``round(t * 200)`` physics steps, stopping at a contact as
  ``CausalNavEnv.step`` does; ``simSetVehiclePose`` puts the drone there at rest;
- camera: MuJoCo's renderer at the settings' capture size and field of view; Scene as RGB bytes,
  DepthPerspective from MuJoCo's depth, Segmentation as palette colours (markers: the ids set
  with ``simSetSegmentationObjectID``; other geoms: geom id + 1; sky: black);
- lidar: MuJoCo's (level, turning with the heading) plus the visible markers (Unreal's lidar hits
  cubes too), as points in the body-mounted sensor frame with labels;
- markers: spawned objects take the scene's MuJoCo marker slots in spawn order (their size is
  MuJoCo's, whatever the scale);
- weather: the Fog and Rain parameters apply causalnav's Fog-v0 and HeavyRain-v0 post-processes
  (a stand-in for Unreal's effects).

Unlike the real server: floats go out as float64 (the server's are float32) so frames can agree
with the MuJoCo env bit for bit; ``moveByVelocity`` answers at once (the server answers when the
command ends or is replaced); simulated time runs only when continued.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from causalnav.sim.airsim.rpc import RpcServer
from causalnav.sim.airsim.standin_world import StandInConfig, StandInWorld

__all__ = ["StandIn", "StandInConfig", "StandInWorld"]
T = TypeVar("T")


class StandIn:
    """The stand-in server: ``with StandIn(StandInConfig(...)) as sim: gym.make(..., address=sim.address)``.

    Args:
        config: what it simulates; host/port: where it listens (port 0: a free one).
    """

    def __init__(self, config: StandInConfig | None = None, host: str = "127.0.0.1", port: int = 0) -> None:
        self.config = config or StandInConfig()
        self.world: StandInWorld | None = None

        def make() -> dict[str, Callable[..., Any]]:
            self.world = StandInWorld(self.config)
            return self.world.handlers()

        def close() -> None:
            if self.world is not None:
                self.world.close()

        self.server = RpcServer(make, close, host=host, port=port)

    @property
    def address(self) -> str:
        """``"host:port"`` to give the env."""
        return self.server.address

    def start(self) -> str:
        """Build the world (on the worker thread) and listen; return the address."""
        return self.server.start()

    def stop(self) -> None:
        """Stop serving and free the world."""
        self.server.stop()

    def run(self, fn: Callable[[StandInWorld], T]) -> T:
        """``fn(world)`` on the worker thread, between RPC calls (to inspect the simulated side)."""
        world = self.world
        assert world is not None, "start() the stand-in first"
        return self.server.run(lambda: fn(world))

    def __enter__(self) -> StandIn:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def standin_settings(capture_size: int = 64, *, camera: bool = True, lidar: bool = True) -> str:
    """causalnav's shipped settings with the capture size set to ``capture_size`` px (small
    images keep the stand-in fast), and optionally without the camera or the lidar (to see the
    env's checks)."""
    import json

    from causalnav.sim.airsim.settings import shipped_settings

    data = json.loads(shipped_settings())
    vehicle = data["Vehicles"]["Drone1"]
    for entry in vehicle["Cameras"]["front_center"]["CaptureSettings"]:
        entry["Width"] = entry["Height"] = int(capture_size)
    if not camera:
        del vehicle["Cameras"]["front_center"]
    if not lidar:
        del vehicle["Sensors"]["Lidar"]
    return json.dumps(data, indent=2)
