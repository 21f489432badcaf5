"""Registry of world kinds: ``@register_world("forest")`` and ``build_world(spec)``."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from causalnav.errors import ConfigError, unknown_name

if TYPE_CHECKING:
    from causalnav.worlds.spec import WorldSpec
    from causalnav.worlds.world import World

WorldBuilder = Callable[["WorldSpec"], "World"]

#: Registered world kinds -> builder. Filled by ``@register_world``.
WORLD_KINDS: dict[str, WorldBuilder] = {}

#: Versioned world ids (as used in env ids and tables) -> kind.
WORLD_IDS: dict[str, str] = {}


def register_world(kind: str, *world_ids: str) -> Callable[[WorldBuilder], WorldBuilder]:
    """Register a builder ``spec -> World`` under ``kind`` and its versioned ids (``Forest-v0``:
    visuals merged over the whole map, ``Forest-v1``: per tile; see ``WorldSpec.tile_size``)."""

    def deco(fn: WorldBuilder) -> WorldBuilder:
        if kind in WORLD_KINDS:
            raise ConfigError(f"world kind {kind!r} is already registered")
        WORLD_KINDS[kind] = fn
        for world_id in world_ids:
            WORLD_IDS[world_id] = kind
        return fn

    return deco


def kind_for_id(world_id: str) -> str:
    """``"Forest-v0"`` -> ``"forest"``; a plain kind is returned unchanged."""
    if world_id in WORLD_KINDS:
        return world_id
    if world_id not in WORLD_IDS:
        raise unknown_name("world id", world_id, list(WORLD_IDS) + list(WORLD_KINDS))
    return WORLD_IDS[world_id]


def build_world(spec: WorldSpec) -> World:
    """Generate the world a spec describes (deterministic: same spec, same world)."""
    if spec.kind not in WORLD_KINDS:
        raise unknown_name("world kind", spec.kind, WORLD_KINDS)
    return WORLD_KINDS[spec.kind](spec)
