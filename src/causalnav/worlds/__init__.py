"""causalnav.worlds: seeded procedural worlds (WorldSpec -> geometry + occupancy truth).

``build_world(WorldSpec("forest", seed=3))`` returns a :class:`World`; ``World.add_to(mjspec)``
puts it into a ``mujoco.MjSpec``. Registered kinds: ``forest`` (Forest-v0) and
``neighborhood`` (Neighborhood-v0).
"""

from __future__ import annotations

import causalnav  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from causalnav.worlds import forest as _forest  # noqa: F401  (registers "forest")
from causalnav.worlds import neighborhood as _neighborhood  # noqa: F401  (registers it)
from causalnav.worlds.obstacles import CATEGORIES, Obstacles
from causalnav.worlds.registry import (
    WORLD_IDS,
    WORLD_KINDS,
    build_world,
    kind_for_id,
    register_world,
)
from causalnav.worlds.spec import WorldSpec
from causalnav.worlds.world import HIDDEN_GROUP, VISUAL_GROUP, World

__all__ = [
    "CATEGORIES",
    "HIDDEN_GROUP",
    "VISUAL_GROUP",
    "WORLD_IDS",
    "WORLD_KINDS",
    "Obstacles",
    "World",
    "WorldSpec",
    "build_world",
    "kind_for_id",
    "register_world",
]
