"""Registry of weathers by versioned id (``"Fog-v0"``) plus short CLI aliases (``"fog"``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, KeysView
from typing import Any, TypeVar

from causalnav.errors import ConfigError, unknown_name
from causalnav.weather.base import Weather

W = TypeVar("W", bound=type[Weather])

_WEATHERS: dict[str, type[Weather]] = {}
_ALIASES: dict[str, str] = {}

#: Registered weather ids, in registration order (a live view of the registry's keys).
WEATHER_NAMES: KeysView[str] = _WEATHERS.keys()


def _key(alias: str) -> str:
    return alias.strip().lower().replace("_", "-")


def register_weather(name: str, aliases: tuple[str, ...] = ()) -> Callable[[W], W]:
    """Class decorator: register a `Weather` subclass under the versioned id ``name``.

    ``aliases`` are short names for the CLI (``"heavy-rain"``); aliases and ids are matched
    case-insensitively with ``_`` and ``-`` treated alike.
    """

    def decorate(cls: W) -> W:
        if not (isinstance(cls, type) and issubclass(cls, Weather)):
            raise TypeError(f"@register_weather({name!r}) must decorate a Weather subclass")
        if name in _WEATHERS:
            raise ConfigError(f"weather {name!r} is already registered by {_WEATHERS[name]}")
        for alias in (name, *aliases):
            if _key(alias) in _ALIASES:
                raise ConfigError(
                    f"weather alias {alias!r} is already used by {_ALIASES[_key(alias)]}"
                )
        cls.name = name
        _WEATHERS[name] = cls
        for alias in (name, *aliases):
            _ALIASES[_key(alias)] = name
        return cls

    return decorate


def weather_aliases() -> dict[str, str]:
    """Map of every accepted name (ids and aliases, normalised) to its weather id."""
    return dict(_ALIASES)


def resolve_weather_name(name: str) -> str:
    """Return the registered id for an id or alias; raise `ConfigError` listing the known ones."""
    if not isinstance(name, str) or _key(name) not in _ALIASES:
        known = [*_WEATHERS, *(a for a in _ALIASES if a not in {_key(n) for n in _WEATHERS})]
        raise unknown_name("weather", str(name), known)
    return _ALIASES[_key(name)]


def make_weather(name: str, intensity: float = 1.0, **params: Any) -> Weather:
    """Build the weather registered as ``name`` (an id like ``"Fog-v0"`` or an alias like ``"fog"``).

    Args:
        name: registered id or alias (see `WEATHER_NAMES` and `weather_aliases`).
        intensity: 0 leaves images unchanged, 1 is the registered look; must be >= 0.
        params: overrides of the weather's own fields (e.g. ``visibility_m=30.0`` for fog).

    Raises:
        ConfigError: unknown name, bad intensity, or unknown/bad field.
    """
    cls = _WEATHERS[resolve_weather_name(name)]
    fields = {f.name for f in dataclasses.fields(cls)} - {"intensity"}
    unknown = sorted(set(params) - fields)
    if unknown:
        allowed = ", ".join(sorted(fields)) or "none"
        raise ConfigError(
            f"weather {cls.name!r} has no setting {unknown[0]!r}; its settings are: {allowed}"
        )
    return cls(intensity=intensity, **params)


def weather_from_dict(d: dict[str, Any]) -> Weather:
    """Rebuild a weather from `Weather.to_dict` output (as stored in datasets)."""
    if not isinstance(d, dict) or "name" not in d:
        raise ConfigError(f"a weather description must be a dict with a 'name'; got {d!r}")
    params = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if k != "name"}
    return make_weather(d["name"], **params)
