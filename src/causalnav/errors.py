"""Errors a user can act on. Library code raises these; the CLI prints the message and exits 2.

Each message names the bad value and says what is allowed or what to do.
"""

from __future__ import annotations


class CausalnavError(Exception):
    """Base class of the errors caused by the user's input, not by a bug."""


class ConfigError(CausalnavError, ValueError):
    """A setting, name or argument has a value that is not allowed."""


class DataError(CausalnavError):
    """A file or folder on disk is missing, foreign or corrupt."""


def unknown_name(kind: str, name: str, known: object) -> ConfigError:
    """Build the error for an unknown registry name, listing the known ones."""
    listed = ", ".join(sorted(str(k) for k in known))  # type: ignore[attr-defined]
    return ConfigError(f"unknown {kind} {name!r}; known {kind}s: {listed}")


def check_fields(cls: type, keys: object, *, exclude: tuple[str, ...] = ()) -> None:
    """Raise ``ConfigError`` when ``keys`` hold names that are not fields of dataclass ``cls``.

    Used by every ``from_dict`` so a typo in a stored or hand-written config names itself:
    ``unknown WorldSpec field(s) ['colour']; known: [...]``.
    """
    import dataclasses

    known = {f.name for f in dataclasses.fields(cls)} - set(exclude)  # type: ignore[arg-type]
    unknown = sorted(set(keys) - known)  # type: ignore[call-overload]
    if unknown:
        raise ConfigError(f"unknown {cls.__name__} field(s) {unknown}; known: {sorted(known)}")
