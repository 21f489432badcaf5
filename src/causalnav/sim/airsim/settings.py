"""The Cosys-AirSim settings the env depends on, checked when the env connects.

causalnav ships a ready settings file (:func:`settings_path`): a SimpleFlight multirotor
``Drone1`` spawned at the PlayerStart, a forward camera ``front_center`` capturing Scene,
DepthPerspective and Segmentation at 256 x 256 px with a 90 degree field of view (ours), and a
lidar ``Lidar`` with the paper's 16 x 360 rays and 45 m range (1 degree azimuth steps, -30 to +30
degrees elevation, 10 cm above the centre, two rotations per 20 Hz update so each sweep is read
whole). The env reads the settings the simulator actually runs with (``getSettingsString``) and
checks that the vehicle, the camera and the lidar it needs are there, naming what is missing.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from causalnav.errors import ConfigError

#: ``ImageType`` values of the images the env requests.
SCENE, DEPTH_PERSPECTIVE, SEGMENTATION = 0, 2, 5
IMAGE_TYPE_NAMES = {SCENE: "Scene", DEPTH_PERSPECTIVE: "DepthPerspective", SEGMENTATION: "Segmentation"}
#: ``SensorType`` of a lidar in the settings file.
LIDAR_SENSOR_TYPE = 6
#: AirSim's capture size and field of view when the settings give none.
DEFAULT_CAPTURE = (256, 144, 90.0)
#: Cosys-AirSim's lidar defaults (``LidarSimpleParams``) for the keys the env reads.
LIDAR_DEFAULTS: dict[str, float] = {"NumberOfChannels": 16, "Range": 100.0, "MeasurementsPerCycle": 512,
                                    "RotationsPerSecond": 10, "UpdateFrequency": 10,
                                    "VerticalFOVUpper": -15.0, "VerticalFOVLower": -45.0}
FIX = ("start Cosys-AirSim with causalnav's settings file (`python -m causalnav.sim.airsim settings` "
       "prints its path) or add it to yours")


def settings_path() -> Path:
    """Path of the settings file shipped with causalnav (pass it as ``-settings=<path>``)."""
    return Path(str(resources.files("causalnav.sim.airsim").joinpath("settings.json")))


def shipped_settings() -> str:
    """The text of the shipped settings file."""
    return settings_path().read_text(encoding="utf-8")


@dataclass(frozen=True)
class CameraSpec:
    """The forward camera: ``size`` px (square, all three image types), horizontal = vertical
    field of view ``fov_deg``, mount ``offset_ned`` (3,) m in the FRD body and ``rpy_deg``."""

    name: str
    size: int
    fov_deg: float
    offset_ned: tuple[float, float, float]
    rpy_deg: tuple[float, float, float]


@dataclass(frozen=True)
class LidarSpec:
    """The lidar: ``channels`` x ``measurements`` rays per sweep, ``range_m``, elevations
    ``vertical_fov_deg`` (low, high), mount ``offset_ned`` (3,) m in the FRD body."""

    name: str
    channels: int
    measurements: int
    range_m: float
    vertical_fov_deg: tuple[float, float]
    offset_ned: tuple[float, float, float]
    rotations_per_s: float
    update_hz: float


@dataclass(frozen=True)
class SimSettings:
    """What the env uses of the simulator's settings; ``sha256`` identifies the whole text."""

    vehicle: str
    vehicle_origin: tuple[float, float, float]
    camera: CameraSpec
    lidar: LidarSpec
    sha256: str


def _number(d: dict[str, Any], key: str, default: float) -> float:
    value = d.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"settings value {key}={value!r} must be a number")
    return default if math.isnan(float(value)) else float(value)


def _xyz(d: dict[str, Any], keys: tuple[str, str, str]) -> tuple[float, float, float]:
    return tuple(_number(d, k, 0.0) for k in keys)  # type: ignore[return-value]


def _capture(camera: dict[str, Any], defaults: dict[str, Any], image_type: int) -> tuple[int, int, float]:
    """(width, height, fov) of ``image_type``: the camera's entry, else CameraDefaults', else AirSim's."""
    for source in (camera, defaults):
        for entry in source.get("CaptureSettings", []) or []:
            if isinstance(entry, dict) and entry.get("ImageType") == image_type:
                w, h, fov = DEFAULT_CAPTURE
                return int(_number(entry, "Width", w)), int(_number(entry, "Height", h)), _number(entry, "FOV_Degrees", fov)
    return DEFAULT_CAPTURE


def read_settings(text: str, *, vehicle: str = "", camera: str = "front_center", lidar: str = "Lidar",
                  source: str = "the simulator") -> SimSettings:
    """Parse the settings JSON the simulator runs with and check what the env needs.

    ``vehicle=""`` takes the first vehicle of ``Vehicles``. Raises ``ConfigError`` naming the
    missing or unsuitable vehicle, camera or lidar.
    """
    try:
        data = json.loads(text)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"the settings of {source} are not valid JSON ({err}); {FIX}") from err
    if not isinstance(data, dict):
        raise ConfigError(f"the settings of {source} are not a JSON object; {FIX}")
    if data.get("SimMode") != "Multirotor":
        raise ConfigError(f"the settings of {source} have SimMode={data.get('SimMode')!r}; causalnav flies a "
                          f"multirotor: set \"SimMode\": \"Multirotor\" ({FIX})")
    vehicles = data.get("Vehicles") or {}
    if not isinstance(vehicles, dict) or not vehicles:
        raise ConfigError(f"the settings of {source} define no vehicle under Vehicles; {FIX}")
    name = vehicle or next(iter(vehicles))
    if name not in vehicles:
        raise ConfigError(f"the settings of {source} have no vehicle {name!r}; vehicles: {sorted(vehicles)}")
    v = vehicles[name]
    if any(_number(v, k, 0.0) != 0.0 for k in ("Roll", "Pitch", "Yaw")):
        raise ConfigError(f"vehicle {name!r} spawns rotated (Roll/Pitch/Yaw in the settings of {source}); "
                          "causalnav needs them 0 (reset(options={'yaw': ...}) turns the drone)")
    cameras = v.get("Cameras") or {}
    if camera not in cameras:
        raise ConfigError(
            f"the settings of {source} have no camera {camera!r} under Vehicles.{name}.Cameras (cameras: "
            f"{sorted(cameras)}); the env needs its CaptureSettings for Scene (0), DepthPerspective (2) and "
            f"Segmentation (5), square and of one size; {FIX}")
    cam = cameras[camera]
    sizes = {t: _capture(cam, data.get("CameraDefaults") or {}, t) for t in IMAGE_TYPE_NAMES}
    if len(set(sizes.values())) != 1 or any(w != h for w, h, _ in sizes.values()):
        listed = ", ".join(f"{IMAGE_TYPE_NAMES[t]} {w}x{h} FOV {fov:g}" for t, (w, h, fov) in sizes.items())
        raise ConfigError(f"camera {camera!r} of {source} captures {listed}; causalnav needs square images "
                          "of one size and field of view for the three types (set Width = Height and "
                          "FOV_Degrees in each CaptureSettings entry)")
    size, _, fov = sizes[SCENE]
    sensors = v.get("Sensors") or {}
    if lidar not in sensors:
        raise ConfigError(
            f"the settings of {source} have no lidar {lidar!r} under Vehicles.{name}.Sensors (sensors: "
            f"{sorted(sensors)}); the env reads its sweeps (SensorType 6, 16 channels x 360, 45 m); {FIX}")
    lid = sensors[lidar]
    if lid.get("SensorType") != LIDAR_SENSOR_TYPE or not lid.get("Enabled", False):
        raise ConfigError(f"sensor {lidar!r} of vehicle {name!r} in the settings of {source} is not an enabled "
                          f"lidar (SensorType {lid.get('SensorType')!r}, Enabled {lid.get('Enabled')!r}); "
                          "set \"SensorType\": 6 and \"Enabled\": true")
    if lid.get("External", False):
        raise ConfigError(f"lidar {lidar!r} of {source} is External; causalnav needs it mounted on the vehicle")
    spec = LidarSpec(
        name=lidar, channels=int(_number(lid, "NumberOfChannels", LIDAR_DEFAULTS["NumberOfChannels"])),
        measurements=int(_number(lid, "MeasurementsPerCycle", LIDAR_DEFAULTS["MeasurementsPerCycle"])),
        range_m=_number(lid, "Range", LIDAR_DEFAULTS["Range"]),
        vertical_fov_deg=(_number(lid, "VerticalFOVLower", LIDAR_DEFAULTS["VerticalFOVLower"]),
                          _number(lid, "VerticalFOVUpper", LIDAR_DEFAULTS["VerticalFOVUpper"])),
        offset_ned=_xyz(lid, ("X", "Y", "Z")),
        rotations_per_s=_number(lid, "RotationsPerSecond", LIDAR_DEFAULTS["RotationsPerSecond"]),
        update_hz=_number(lid, "UpdateFrequency", LIDAR_DEFAULTS["UpdateFrequency"]),
    )
    if spec.channels < 1 or spec.measurements < 1 or not spec.range_m > 0:
        raise ConfigError(f"lidar {lidar!r} of {source} has {spec.channels} channels x {spec.measurements} "
                          f"measurements and range {spec.range_m} m; all must be positive")
    return SimSettings(
        vehicle=name, vehicle_origin=_xyz(v, ("X", "Y", "Z")),
        camera=CameraSpec(name=camera, size=int(size), fov_deg=float(fov), offset_ned=_xyz(cam, ("X", "Y", "Z")),
                          rpy_deg=_xyz(cam, ("Roll", "Pitch", "Yaw"))),
        lidar=spec, sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
    )
