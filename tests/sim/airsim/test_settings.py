"""The shipped Cosys-AirSim settings file and the checks the env runs on the simulator's settings."""

from __future__ import annotations

import json

import pytest

from causalnav.errors import ConfigError
from causalnav.sim.airsim.settings import read_settings, settings_path, shipped_settings
from causalnav.sim.airsim.standin import standin_settings
from causalnav.sim.lidar import LidarConfig


def test_shipped_settings_match_the_paper_and_the_mujoco_env() -> None:
    assert settings_path().is_file()
    s = read_settings(shipped_settings())
    assert s.vehicle == "Drone1" and s.vehicle_origin == (0.0, 0.0, 0.0)
    assert s.camera.name == "front_center" and s.camera.size == 256 and s.camera.fov_deg == 90.0
    assert s.camera.offset_ned == (0.17, 0.0, 0.0)  # the MuJoCo drone's camera offset
    lidar = LidarConfig()  # the MuJoCo lidar: the paper's 16 x 360 rays, 45 m
    assert (s.lidar.channels, s.lidar.measurements, s.lidar.range_m) == (lidar.channels, lidar.azimuth_steps, 45.0)
    assert s.lidar.vertical_fov_deg == lidar.vertical_fov_deg
    assert s.lidar.offset_ned == (0.0, 0.0, -lidar.offset_z)
    raw = json.loads(shipped_settings())["Vehicles"]["Drone1"]["Sensors"]["Lidar"]
    assert raw["HorizontalFOVEnd"] - raw["HorizontalFOVStart"] == 359  # 1 degree steps, no duplicate ray
    assert raw["LimitPoints"] is False  # Cosys-AirSim caps a sweep at 5,000 points otherwise
    assert raw["RotationsPerSecond"] == 2 * raw["UpdateFrequency"] == 40  # a whole sweep per update


@pytest.mark.parametrize(("text", "match"), [
    (standin_settings(camera=False), "no camera 'front_center' under Vehicles.Drone1.Cameras"),
    (standin_settings(lidar=False), "no lidar 'Lidar' under Vehicles.Drone1.Sensors"),
    ("{not json", "not valid JSON"),
    (json.dumps({"SimMode": "Car", "Vehicles": {}}), "SimMode='Car'"),
    (json.dumps({"SimMode": "Multirotor"}), "no vehicle"),
], ids=["no-camera", "no-lidar", "not-json", "car", "no-vehicle"])
def test_missing_parts_are_named(text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        read_settings(text)


def test_unsuitable_camera_and_lidar_are_named() -> None:
    data = json.loads(standin_settings(64))
    drone = data["Vehicles"]["Drone1"]
    drone["Cameras"]["front_center"]["CaptureSettings"][1]["Width"] = 32  # depth not square / not 64
    with pytest.raises(ConfigError, match="square images of one size"):
        read_settings(json.dumps(data))
    data = json.loads(standin_settings(64))
    data["Vehicles"]["Drone1"]["Sensors"]["Lidar"]["Enabled"] = False
    with pytest.raises(ConfigError, match="not an enabled lidar"):
        read_settings(json.dumps(data))
    with pytest.raises(ConfigError, match="no vehicle 'Other'"):
        read_settings(standin_settings(), vehicle="Other")
    with pytest.raises(ConfigError, match="no lidar 'Lidar2'"):
        read_settings(standin_settings(), lidar="Lidar2")
