"""Weather on the AirSim backend: the simulator's own effects (the paper's way) or our post-process.

``weather_mode="simulator"`` turns a causalnav weather id into Cosys-AirSim weather parameters
(``simSetWeatherParameter``, values in [0, 1], scaled by the intensity and clipped), so Unreal
renders fog and rain; ``weather_mode="postprocess"`` keeps the simulator clear and applies
causalnav's weather to the frames (``WeatherWrapper``), as on the MuJoCo worlds. The table below
is our choice of parameters for each id (the paper does not give its values); ids without an
Unreal counterpart (dusk, motion blur, sensor noise) exist only as post-processes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from causalnav.errors import ConfigError

WEATHER_MODES = ("simulator", "postprocess")

#: Cosys-AirSim ``WeatherParameter`` values.
RAIN, ROAD_WETNESS, SNOW, ROAD_SNOW, MAPLE_LEAF, ROAD_LEAF, DUST, FOG = range(8)
PARAMETER_NAMES = {RAIN: "Rain", ROAD_WETNESS: "Roadwetness", SNOW: "Snow", ROAD_SNOW: "RoadSnow",
                   MAPLE_LEAF: "MapleLeaf", ROAD_LEAF: "RoadLeaf", DUST: "Dust", FOG: "Fog"}

#: weather id -> parameter -> value at intensity 1.
SIM_WEATHER: dict[str, dict[int, float]] = {
    "Clear-v0": {},
    "Fog-v0": {FOG: 0.3},
    "LightRain-v0": {RAIN: 0.25, ROAD_WETNESS: 0.25},
    "HeavyRain-v0": {RAIN: 0.8, ROAD_WETNESS: 0.8, FOG: 0.1},
    "Snow-v0": {SNOW: 0.5, ROAD_SNOW: 0.5},
}


def sim_weather_params(name: str, intensity: float) -> dict[int, float]:
    """Every ``WeatherParameter`` -> its value for weather id/alias ``name`` at ``intensity``
    (parameters the weather does not use are 0, so switching weathers leaves nothing behind)."""
    from causalnav.weather import resolve_weather_name

    weather_id = resolve_weather_name(name)
    if weather_id not in SIM_WEATHER:
        raise ConfigError(
            f"weather {weather_id!r} has no Cosys-AirSim counterpart; simulator weathers: "
            f"{', '.join(SIM_WEATHER)}; use weather_mode='postprocess' to apply causalnav's {weather_id!r} "
            "to the frames instead"
        )
    if not intensity >= 0:
        raise ConfigError(f"weather intensity={intensity!r} must be >= 0")
    values = dict.fromkeys(PARAMETER_NAMES, 0.0)
    for param, value in SIM_WEATHER[weather_id].items():
        values[param] = min(1.0, value * float(intensity))
    return values


def describe(params: dict[int, float]) -> dict[str, float]:
    """Named, JSON-able form of a parameter dict (non-zero entries)."""
    return {PARAMETER_NAMES[p]: float(v) for p, v in sorted(params.items()) if v > 0}


def weather_frames(env: Any, weather: str, intensity: float = 1.0) -> dict[str, np.ndarray]:
    """The AirSim env's current view under ``weather`` both ways, for comparison on the same
    frame: ``{"simulator": Unreal's weather, "postprocess": causalnav's weather applied to the
    clear frame, "clear": the clear frame}``, uint8 (H, W, 3) each. The simulation stays paused
    in between, and the env's own weather is restored."""
    from causalnav.weather import frame_rng, make_weather

    u = env.unwrapped
    vehicle = u.vehicle
    try:
        u.sim.set_weather(sim_weather_params(weather, intensity))
        vehicle.changed()
        simulated = vehicle.camera_frame().rgb
        u.sim.set_weather(sim_weather_params("Clear-v0", 1.0))
        vehicle.changed()
        clear = vehicle.camera_frame()
    finally:
        u.sim.set_weather(sim_weather_params(*u.sim_weather))
        vehicle.changed()
    post = make_weather(weather, intensity).apply(clear.rgb, clear.depth, frame_rng(u.episode_seed or 0, u.step_count))
    return {"simulator": simulated, "postprocess": post, "clear": clear.rgb}
