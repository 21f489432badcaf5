"""`AirSimConfig`: everything the AirSim env needs to know beyond the simulator's settings file."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from causalnav.errors import ConfigError, DataError, check_fields
from causalnav.sim.airsim.client import DEFAULT_ADDRESS, parse_address
from causalnav.sim.airsim.weather import WEATHER_MODES
from causalnav.sim.contract import TARGET_SIZE_M

#: Where hidden markers are parked, world m (as in the MuJoCo env: far below the ground).
HIDDEN_POSITION = (0.0, 0.0, -1000.0)
#: The environment variable naming a JSON file of `AirSimConfig` fields (read by ``gym.make``).
CONFIG_ENV = "CAUSALNAV_AIRSIM_CONFIG"


def config_file(path: str | None) -> dict[str, Any]:
    """The `AirSimConfig` fields in the JSON file at ``path`` ({} for None or ""); unknown fields
    raise ``ConfigError``, an unreadable file ``DataError``."""
    if not path:
        return {}
    import json

    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError) as err:
        raise DataError(f"{CONFIG_ENV}={path!r} is not a readable JSON file of AirSimConfig fields ({err})") from err
    if not isinstance(data, dict):
        raise DataError(f"{CONFIG_ENV}={path!r} must hold a JSON object of AirSimConfig fields")
    check_fields(AirSimConfig, data)
    return data


def _positive(owner: str, name: str, value: Any, allow_zero: bool = False) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise ConfigError(f"{owner}.{name}={value!r} must be a {'non-negative' if allow_zero else 'positive'} number")


@dataclass(frozen=True)
class AirSimConfig:
    """Connection, flight, start and marker settings of ``causalnav/AirSim-v0``.

    Attributes:
        address: ``"host:port"`` of the Cosys-AirSim RPC server.
        vehicle: vehicle name in the settings file ("" = its first vehicle).
        camera: the forward camera's name; lidar: the lidar sensor's name.
        connect_timeout_s: limit of reaching the server and of the handshake, s.
        rpc_timeout_s: limit of any later request, s.
        weather_mode: ``"simulator"`` (Unreal's fog/rain, the paper's way) or ``"postprocess"``
            (causalnav's weather on clear frames, as on the MuJoCo worlds).
        max_speed, max_vertical_speed: command limits, m/s (the MuJoCo drone's).
        max_yaw_rate: the heading set point moves toward the commanded yaw by at most this, rad/s
            (the MuJoCo controller's rule, so both backends turn alike).
        command_duration_s: how long each velocity command lasts in simulated time, s (longer
            than a step: the next command replaces it).
        settle_s: after a teleport the drone hovers this long (so the lidar sweeps from the new
            place) and is put back exactly, s; 0 skips it.
        lidar_wait_s: at connection, simulated time to wait for the lidar's first sweep, s.
        start_height: (low, high) start altitude above the ground, m.
        start_clearance: free radius around a seeded start in the lidar map, m.
        start_radius: seeded starts lie within this distance of ``home``, m.
        start_attempts: candidate starts tried per reset.
        home: world (x, y) m of the point the lidar map for seeded starts is swept from, at the
            middle start height (None: the vehicle's spawn, x = y = 0).
        ground_z: NED z of the ground below the vehicle's spawn, m (None: the median height of
            the lidar hits below the spawn).
        bounds: (xmin, xmax, ymin, ymax) world m of the flyable area (None: the square the
            lidar reaches from ``home``).
        max_obstacle_height: tallest obstacle, m (None: the highest lidar hit seen from ``home``).
        map_name: a label of the Unreal map, stored with every episode.
        target_asset, blaze_asset: assets (``simListAssets``) spawned as the target cube and
            as hiking blazes.
        asset_size: edge of those assets at scale 1, m (Unreal's basic cube: 1 m).
        marker_material: material given to every marker (``simSetObjectMaterial``), or None.
        n_blazes, target_size, blaze_size: the marker set (as ``MarkerConfig``), sizes in m.
        segmentation_id: the target's segmentation colour index; blaze ``k`` gets ``+ k``.
    """

    address: str = DEFAULT_ADDRESS
    vehicle: str = ""
    camera: str = "front_center"
    lidar: str = "Lidar"
    connect_timeout_s: float = 5.0
    rpc_timeout_s: float = 30.0
    weather_mode: str = "simulator"
    max_speed: float = 5.0
    max_vertical_speed: float = 2.0
    max_yaw_rate: float = 2.5
    command_duration_s: float = 0.1
    settle_s: float = 0.1
    lidar_wait_s: float = 3.0
    start_height: tuple[float, float] = (1.5, 3.0)
    start_clearance: float = 1.5
    start_radius: float = 20.0
    start_attempts: int = 64
    home: tuple[float, float] | None = None
    ground_z: float | None = None
    bounds: tuple[float, float, float, float] | None = None
    max_obstacle_height: float | None = None
    map_name: str = ""
    target_asset: str = "Cube"
    blaze_asset: str = "Cube"
    asset_size: float = 1.0
    marker_material: str | None = None
    n_blazes: int = 6
    target_size: float = TARGET_SIZE_M
    blaze_size: float = TARGET_SIZE_M
    segmentation_id: int = 2_700_000

    def __post_init__(self) -> None:
        owner = type(self).__name__
        parse_address(self.address)
        for name in ("camera", "lidar", "target_asset", "blaze_asset"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ConfigError(f"{owner}.{name}={getattr(self, name)!r} must be a non-empty name")
        if self.weather_mode not in WEATHER_MODES:
            raise ConfigError(f"{owner}.weather_mode={self.weather_mode!r}; allowed: {', '.join(WEATHER_MODES)}")
        for name in ("connect_timeout_s", "rpc_timeout_s", "max_speed", "max_vertical_speed", "max_yaw_rate",
                     "command_duration_s", "lidar_wait_s", "start_clearance", "start_radius", "asset_size",
                     "target_size", "blaze_size"):
            _positive(owner, name, getattr(self, name))
        _positive(owner, "settle_s", self.settle_s, allow_zero=True)
        if self.command_duration_s <= 0.05:
            raise ConfigError(f"{owner}.command_duration_s={self.command_duration_s!r} must outlast a 50 ms step")
        lo, hi = (float(v) for v in self.start_height)
        if not 0.3 <= lo <= hi:
            raise ConfigError(f"{owner}.start_height={self.start_height!r} must be (low, high) m with 0.3 <= low <= high")
        object.__setattr__(self, "start_height", (lo, hi))
        for name in ("start_attempts", "n_blazes", "segmentation_id"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < (1 if name == "start_attempts" else 0):
                raise ConfigError(f"{owner}.{name}={value!r} must be a non-negative integer"
                                  + (" >= 1" if name == "start_attempts" else ""))
        if self.segmentation_id + self.n_blazes >= 2_744_000:
            raise ConfigError(f"{owner}.segmentation_id={self.segmentation_id} + n_blazes exceeds the "
                              "2,744,000 colours of Cosys-AirSim's segmentation palette")
        self._tuple("home", 2)
        self._tuple("bounds", 4)
        if self.bounds is not None and not (self.bounds[0] < self.bounds[1] and self.bounds[2] < self.bounds[3]):
            raise ConfigError(f"{owner}.bounds={self.bounds!r} must be (xmin, xmax, ymin, ymax) with min < max")
        if self.ground_z is not None and not math.isfinite(self.ground_z):
            raise ConfigError(f"{owner}.ground_z={self.ground_z!r} must be a finite NED z in m or None")
        if self.max_obstacle_height is not None:
            _positive(owner, "max_obstacle_height", self.max_obstacle_height)

    def _tuple(self, name: str, n: int) -> None:
        value = getattr(self, name)
        if value is None:
            return
        try:
            out = tuple(float(v) for v in value)
        except (TypeError, ValueError) as err:
            raise ConfigError(f"{type(self).__name__}.{name}={value!r} must be {n} numbers (m) or None") from err
        if len(out) != n or not all(math.isfinite(v) for v in out):
            raise ConfigError(f"{type(self).__name__}.{name}={value!r} must be {n} finite numbers (m) or None")
        object.__setattr__(self, name, out)

    @property
    def n_markers(self) -> int:
        """K, the number of markers (target + blazes)."""
        return 1 + self.n_blazes

    def to_dict(self) -> dict[str, Any]:
        """JSON-able settings (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> AirSimConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ConfigError`` naming them."""
        check_fields(cls, d)
        return cls(**d)
