"""Bad input at the simulator boundary: no server, a silent one, another API version, no client,
a settings file without the camera or lidar, a marker asset the scene lacks. Each fails fast with
a message naming what is wrong."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import pytest

from causalnav.errors import ConfigError
from causalnav.sim.airsim.client import SimulatorError
from causalnav.sim.airsim.standin import StandIn, StandInConfig, standin_settings

SIZE = 32
FAST = {"texture_size": 64}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_no_server_fails_fast_naming_the_address() -> None:
    address = f"127.0.0.1:{free_port()}"
    t = time.monotonic()
    with pytest.raises(SimulatorError, match=f"no simulator answers at {address}"):
        gym.make("causalnav/AirSim-v0", image_size=SIZE, address=address)
    assert time.monotonic() - t < 5.0  # refused at once (the rest is importing the client)


@pytest.fixture
def silent_server() -> Iterator[str]:
    """Accepts connections, never answers."""
    sock = socket.create_server(("127.0.0.1", 0))
    conns: list[socket.socket] = []
    stop = threading.Event()

    def accept() -> None:
        while not stop.is_set():
            try:
                conns.append(sock.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    yield f"127.0.0.1:{sock.getsockname()[1]}"
    stop.set()
    sock.close()
    for c in conns:
        c.close()


def test_a_server_that_never_answers_times_out(silent_server: str) -> None:
    t = time.monotonic()
    with pytest.raises(SimulatorError, match=f"the simulator at {silent_server} failed on ping: .*timed out"):
        gym.make("causalnav/AirSim-v0", image_size=SIZE, address=silent_server, connect_timeout_s=1.0)
    assert time.monotonic() - t < 6.0  # 1 s, counted by rpc-msgpack in whole seconds


@pytest.mark.parametrize(("server", "min_client", "match"), ids=["old-server", "new-server"], argvalues=[
    (3, 4, "speaks AirSim RPC API version 3 and needs clients of version >= 4; this client .* speaks "
           "version 4 and needs servers of version >= 4"),
    (5, 5, "speaks AirSim RPC API version 5 and needs clients of version >= 5; this client .* speaks version 4"),
])
def test_unsupported_api_versions_are_named(server: int, min_client: int, match: str) -> None:
    with StandIn(StandInConfig(world_kwargs=FAST, settings=standin_settings(SIZE), server_version=server,
                               min_client_version=min_client)) as sim:
        with pytest.raises(SimulatorError, match=match):
            gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address)


@pytest.mark.parametrize(("settings", "match"), [
    (standin_settings(SIZE, camera=False), "no camera 'front_center'"),
    (standin_settings(SIZE, lidar=False), "no lidar 'Lidar'"),
], ids=["no-camera", "no-lidar"])
def test_settings_without_camera_or_lidar_are_named(settings: str, match: str) -> None:
    with StandIn(StandInConfig(world_kwargs=FAST, settings=settings)) as sim:
        with pytest.raises(ConfigError, match=match):
            gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address)
        # the env let go of the simulator: a good env connects to the same server afterwards
        # (here it fails at the same check again, not on a dead connection)
        with pytest.raises(ConfigError, match=match):
            gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address)


def test_a_marker_asset_missing_from_the_scene_is_named() -> None:
    with StandIn(StandInConfig(world_kwargs=FAST, settings=standin_settings(SIZE), assets=("Sphere",))) as sim:
        with pytest.raises(ConfigError, match=r"marker asset 'Cube' \(target_asset\) is not in the scene's "
                                              r"asset registry .*1 assets: Sphere"):
            gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address)
        with pytest.raises(ConfigError, match="marker asset 'Cone'"):
            gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address, target_asset="Sphere",
                     blaze_asset="Cone")


def test_a_config_file_gives_gym_make_a_custom_map(tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    from causalnav.sim.airsim.config import CONFIG_ENV

    path = tmp_path / "map.json"
    path.write_text(json.dumps({"target_asset": "Sphere", "blaze_asset": "Sphere", "map_name": "test-map"}))
    monkeypatch.setenv(CONFIG_ENV, str(path))
    with StandIn(StandInConfig(world_kwargs=FAST, settings=standin_settings(SIZE), assets=("Sphere",))) as sim:
        env = gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address)
        try:
            assert env.unwrapped.world_info()["map_name"] == "test-map"
            assert env.unwrapped.config.target_asset == "Sphere"
        finally:
            env.close()
        path.write_text(json.dumps({"target_assett": "Sphere"}))
        with pytest.raises(ConfigError, match=r"unknown AirSimConfig field\(s\) \['target_assett'\]"):
            gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address)


def test_a_build_that_does_not_segment_spawned_markers_flies_but_gives_no_masks() -> None:
    import numpy as np

    with StandIn(StandInConfig(world_kwargs=FAST, settings=standin_settings(SIZE), segment_spawned=False)) as sim:
        env = gym.make("causalnav/AirSim-v0", image_size=SIZE, address=sim.address, task="static")
        try:
            _, info = env.reset(seed=2)
            env.step(np.array([1.0, 0.0, 0.0, info["yaw"]], np.float32))
            assert env.unwrapped.render_frame().rgb.shape == (SIZE, SIZE, 3)
            with pytest.raises(ConfigError, match="did not put the spawned markers into its instance segmentation"):
                env.unwrapped.render_frame(segmentation=True)
        finally:
            env.close()


def test_an_image_size_the_capture_cannot_give_is_refused() -> None:
    with StandIn(StandInConfig(world_kwargs=FAST, settings=standin_settings(SIZE))) as sim:
        with pytest.raises(ConfigError, match="captures 32 px, not a multiple of image_size=24"):
            gym.make("causalnav/AirSim-v0", image_size=24, address=sim.address)


def test_without_the_client_make_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "cosysairsim", None)  # `import cosysairsim` now raises ImportError
    with pytest.raises(ConfigError, match=r'needs the Cosys-AirSim Python client.*pip install -e "\.\[airsim\]"'):
        gym.make("causalnav/AirSim-v0")


def test_the_settings_file_path_is_printed_for_the_simulator() -> None:
    from causalnav.sim.airsim import settings_path

    out = subprocess.run([sys.executable, "-m", "causalnav.sim.airsim", "settings"], check=True, timeout=60,
                         capture_output=True, text=True).stdout.strip()
    assert out == str(settings_path()) and json.loads(settings_path().read_text())["SimMode"] == "Multirotor"


def test_importing_causalnav_does_not_import_the_client() -> None:
    code = ("import sys, causalnav, gymnasium as gym; import causalnav.sim.airsim;"
            "assert 'causalnav/AirSim-v0' in gym.registry;"
            "assert 'cosysairsim' not in sys.modules and 'msgpackrpc' not in sys.modules;"
            "assert 'mujoco' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_bad_config_values_raise_clear_errors() -> None:
    from causalnav.sim.airsim.config import AirSimConfig

    with pytest.raises(ConfigError, match="address='nowhere' must be 'host:port'"):
        AirSimConfig(address="nowhere")
    with pytest.raises(ConfigError, match="weather_mode='unreal'"):
        AirSimConfig(weather_mode="unreal")
    with pytest.raises(ConfigError, match="unknown AirSimConfig field"):
        AirSimConfig.from_dict({"adress": "127.0.0.1:1"})
    with pytest.raises(ConfigError, match="bounds"):
        AirSimConfig(bounds=(1.0, 0.0, 0.0, 1.0))
