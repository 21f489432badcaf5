"""causalnav on Cosys-AirSim: ``causalnav/AirSim-v0``, the env contract over AirSim's RPC API.

Importing this package is light (no ``cosysairsim``, no mujoco): the client is imported when an
env connects (``pip install -e ".[airsim]"``). Modules: `frames` (NED <-> z-up, the one place),
`settings` (the shipped settings file and its checks), `client` (every RPC call), `config`,
`scene` (markers, frames), `start` (ground, home map, seeded starts), `weather`, `env`; and the
stand-in simulator for running without Unreal: `standin` on `rpc`.

``python -m causalnav.sim.airsim settings`` prints the shipped settings file's path;
``python -m causalnav.sim.airsim standin`` serves the stand-in on 127.0.0.1:41451.
"""

from __future__ import annotations

from causalnav.sim.airsim.settings import settings_path

__all__ = ["settings_path"]
