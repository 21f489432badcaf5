"""Registry: ids, CLI aliases, parameter overrides and the errors for bad names and values."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.weather import (
    WEATHER_NAMES,
    Fog,
    HeavyRain,
    LightRain,
    Weather,
    make_weather,
    register_weather,
    resolve_weather_name,
)


def test_paper_weathers_and_at_least_two_new_ones_are_registered() -> None:
    names = list(WEATHER_NAMES)
    assert names[:4] == ["Clear-v0", "Fog-v0", "LightRain-v0", "HeavyRain-v0"]
    assert len(names) >= 6
    assert all(n.endswith("-v0") for n in names)


@pytest.mark.parametrize(
    ("alias", "expected"),
    [
        ("clear", "Clear-v0"),
        ("fog", "Fog-v0"),
        ("light-rain", "LightRain-v0"),
        ("heavy-rain", "HeavyRain-v0"),
        ("HEAVY_RAIN", "HeavyRain-v0"),
        ("snow", "Snow-v0"),
        ("dusk", "Dusk-v0"),
        ("noise", "SensorNoise-v0"),
        ("motion-blur", "MotionBlur-v0"),
        ("Fog-v0", "Fog-v0"),
    ],
)
def test_aliases_resolve(alias: str, expected: str) -> None:
    assert resolve_weather_name(alias) == expected
    assert make_weather(alias).name == expected


def test_make_weather_builds_the_registered_class_with_intensity() -> None:
    fog = make_weather("fog", intensity=0.5)
    assert isinstance(fog, Fog) and fog.intensity == 0.5
    assert fog.beta == pytest.approx(0.5 * 3.912 / fog.visibility_m)
    assert isinstance(make_weather("light-rain"), LightRain)
    assert isinstance(make_weather("heavy-rain"), HeavyRain)
    assert make_weather("heavy-rain").streaks > make_weather("light-rain").streaks


def test_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="unknown weather 'drizzle'") as err:
        make_weather("drizzle")
    for name in ("Fog-v0", "HeavyRain-v0", "heavy-rain", "fog"):
        assert name in str(err.value)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), True, "1"])
def test_bad_intensity_is_rejected(bad: object) -> None:
    with pytest.raises(ConfigError, match="intensity"):
        make_weather("fog", intensity=bad)  # type: ignore[arg-type]


def test_parameter_overrides_and_their_errors() -> None:
    assert make_weather("fog", visibility_m=30.0).visibility_m == 30.0
    with pytest.raises(ConfigError, match=r"has no setting 'visibilty'.*visibility_m"):
        make_weather("fog", visibilty=30.0)
    with pytest.raises(ConfigError, match=r"Fog\.visibility_m must be a finite number > 0"):
        make_weather("fog", visibility_m=0.0)
    with pytest.raises(ConfigError, match="airlight"):
        make_weather("fog", airlight=(300, 0, 0))
    with pytest.raises(ConfigError, match="drop_depth_m"):
        make_weather("heavy-rain", drop_depth_m=(5.0, 1.0))
    with pytest.raises(ConfigError, match="samples"):
        make_weather("motion-blur", samples=1)
    with pytest.raises(ConfigError, match="tint"):
        make_weather("dusk", tint=(1.0, 2.0, 0.5))
    with pytest.raises(ConfigError, match="stuck_pixels"):
        make_weather("noise", stuck_pixels=1.5)
    with pytest.raises(ConfigError, match="layer_depths_m"):
        make_weather("snow", layer_depths_m=(1.0, -2.0))


def test_configs_are_frozen_and_hashable() -> None:
    fog = make_weather("fog")
    with pytest.raises(AttributeError):
        fog.intensity = 2.0  # type: ignore[misc]
    assert hash(fog) == hash(make_weather("Fog-v0"))
    assert make_weather("dusk", tint=[1.0, 0.9, 0.8]).tint == (1.0, 0.9, 0.8)


def test_duplicate_registration_is_refused() -> None:
    with pytest.raises(ConfigError, match="already registered"):

        @register_weather("Fog-v0")
        @dataclass(frozen=True)
        class OtherFog(Weather):
            def _render(
                self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator
            ) -> np.ndarray:
                return rgb.copy()

    with pytest.raises(ConfigError, match="alias 'fog' is already used"):

        @register_weather("Fog-v9", aliases=("fog",))
        @dataclass(frozen=True)
        class OtherFog2(Weather):
            def _render(
                self, rgb: np.ndarray, depth: np.ndarray, rng: np.random.Generator
            ) -> np.ndarray:
                return rgb.copy()

    assert "Fog-v9" not in WEATHER_NAMES


def test_weather_from_dict_rejects_foreign_descriptions() -> None:
    from causalnav.weather import weather_from_dict

    with pytest.raises(ConfigError, match="must be a dict with a 'name'"):
        weather_from_dict({"intensity": 1.0})
    with pytest.raises(ConfigError, match="unknown weather 'Hail-v0'"):
        weather_from_dict({"name": "Hail-v0"})
    with pytest.raises(ConfigError, match="has no setting 'streaks'"):
        weather_from_dict({"name": "Fog-v0", "streaks": 3})
