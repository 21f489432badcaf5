"""causalnav.weather: camera weather as a post-process on RGB + metric depth.

One perturbation per module, each registered under a versioned id::

    from causalnav.weather import make_weather, frame_rng
    fog = make_weather("fog", intensity=0.5)           # alias of "Fog-v0"
    new_rgb = fog.apply(rgb, depth, frame_rng(episode_seed, step))

Weather never changes depth or the lidar. `WeatherWrapper` applies one to a Gymnasium env.
"""

from __future__ import annotations

# Registration order = WEATHER_NAMES order: the paper's weathers first, then the new ones.
from causalnav.weather import clear, fog, rain  # noqa: F401

# isort: split
from causalnav.weather import dusk, motion_blur, noise, snow  # noqa: F401

# isort: split
from causalnav.weather.base import FAR_DEPTH_M, Weather
from causalnav.weather.clear import Clear
from causalnav.weather.dusk import Dusk
from causalnav.weather.fog import Fog
from causalnav.weather.motion_blur import MotionBlur
from causalnav.weather.noise import SensorNoise
from causalnav.weather.rain import HeavyRain, LightRain, Rain
from causalnav.weather.registry import (
    WEATHER_NAMES,
    make_weather,
    register_weather,
    resolve_weather_name,
    weather_aliases,
    weather_from_dict,
)
from causalnav.weather.rng import frame_rng
from causalnav.weather.sheet import weather_sheet
from causalnav.weather.snow import Snow
from causalnav.weather.wrapper import WeatherWrapper

__all__ = [
    "FAR_DEPTH_M",
    "WEATHER_NAMES",
    "Clear",
    "Dusk",
    "Fog",
    "HeavyRain",
    "LightRain",
    "MotionBlur",
    "Rain",
    "SensorNoise",
    "Snow",
    "Weather",
    "WeatherWrapper",
    "frame_rng",
    "make_weather",
    "register_weather",
    "resolve_weather_name",
    "weather_aliases",
    "weather_from_dict",
    "weather_sheet",
]
