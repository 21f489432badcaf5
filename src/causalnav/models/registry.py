"""The model registry: one entry per recurrent (or feed-forward) cell, filled by ``@register_model``.

A cell is registered with its own frozen config dataclass and a builder
``build(config, in_features) -> Cell``. :func:`causalnav.models.build_model` combines the shared
convolutional head with the registered cell into a :class:`~causalnav.models.policy.Policy`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from causalnav.errors import unknown_name

if TYPE_CHECKING:
    from causalnav.models.runner import Cell

__all__ = ["ModelSpec", "get_model_spec", "model_names", "register_model"]


@dataclass(frozen=True)
class ModelSpec:
    """What the registry knows about one model: the cell it puts after the conv head.

    Attributes:
        name: registry name saved in every artifact (``"ncp"``, ``"lstm"``, ...).
        config_cls: the cell's frozen config dataclass (all fields have defaults).
        build: ``build(config, in_features) -> Cell``.
        projected: True when the cell reads the 64 projected features (flatten, dropout 0.5,
            linear); False when it reads the flattened conv features directly (the ``cnn`` cell).
        description: one line for tables and ``--help``.
    """

    name: str
    config_cls: type
    build: Callable[[Any, int], Cell]
    projected: bool = True
    description: str = ""


_REGISTRY: dict[str, ModelSpec] = {}


def register_model(
    name: str, *, config: type, projected: bool = True, description: str = ""
) -> Callable[[Callable[[Any, int], Cell]], Callable[[Any, int], Cell]]:
    """Decorator registering ``build(config, in_features) -> Cell`` under ``name``."""

    def decorate(build: Callable[[Any, int], Cell]) -> Callable[[Any, int], Cell]:
        if name in _REGISTRY:
            raise RuntimeError(f"model {name!r} is registered twice")
        _REGISTRY[name] = ModelSpec(name, config, build, projected, description)
        return build

    return decorate


def get_model_spec(name: str) -> ModelSpec:
    """The registered model called ``name``; raises ConfigError listing the known names."""
    _ensure_loaded()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise unknown_name("model", name, _REGISTRY) from None


def model_names() -> tuple[str, ...]:
    """All registered model names, sorted."""
    _ensure_loaded()
    return tuple(sorted(_REGISTRY))


def _ensure_loaded() -> None:
    # The cells register themselves on import.
    import causalnav.models.cells  # noqa: F401
