"""Assemble the simulated scene: a world, the drone and the markers, compiled into one model.

`compile_scene(world, ...)` builds a fresh `mujoco.MjSpec`, lets the world add its geometry
(`World.add_to(spec, merged=...)`), adds the drone (`add_drone`) and the markers (`add_markers`),
sets the render options that keep frames fast and bit-identical (no anti-aliasing, no shadows) and
compiles it. The camera's near/far planes are the world's (`World.add_to` sets them).
"""

from __future__ import annotations

import copy
import ctypes
import ctypes.util
import gc
import sys
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Protocol

import mujoco

from causalnav.sim.drone import DroneConfig, DroneHandles, add_drone
from causalnav.sim.markers import MarkerConfig, add_markers

#: Smallest offscreen buffer, so a 256 px camera can always render the scene (preview, benchmark).
MIN_OFFSCREEN_PX = 256
#: Compiled worlds this process keeps for every env (see :class:`SceneCache`).
SHARED_WORLDS = 2


class SceneWorld(Protocol):
    """What the scene needs from a world (`causalnav.worlds.World` provides it)."""

    def add_to(self, mjspec: mujoco.MjSpec, merged: bool = True) -> None:
        """Add ground, visuals and hidden primitives to `mjspec`."""


@dataclass
class Scene:
    """A compiled scene: model and the ids of the drone."""

    model: mujoco.MjModel
    drone: DroneHandles


def compile_scene(world: SceneWorld, drone: DroneConfig, markers: MarkerConfig, max_image_size: int,
                  merged: bool = True) -> Scene:
    """Compile `world` + drone + markers into a model whose offscreen buffer fits `max_image_size` px."""
    spec = mujoco.MjSpec()
    spec.modelname = "causalnav"
    world.add_to(spec, merged=merged)
    add_drone(spec, drone)
    add_markers(spec, markers)
    size = max(int(max_image_size), MIN_OFFSCREEN_PX)
    spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, size)
    spec.visual.global_.offheight = max(spec.visual.global_.offheight, size)
    spec.visual.quality.offsamples = 0
    spec.visual.quality.shadowsize = 0
    model = spec.compile()
    return Scene(model=model, drone=DroneHandles.from_model(model))


def release_memory() -> None:
    """Collect garbage and hand freed heap pages back to the OS (glibc), after dropping a world.

    Worlds are tens of MB of small arrays; without the trim a long run of resets into new worlds
    keeps the freed pages and the process's resident memory creeps up.
    """
    gc.collect()
    if sys.platform.startswith("linux"):
        libc_name = ctypes.util.find_library("c")
        libc = ctypes.CDLL(libc_name) if libc_name else None
        if libc is not None and hasattr(libc, "malloc_trim"):
            libc.malloc_trim(0)


#: The compiled worlds of this process, shared by all its envs: key -> (World, pristine Scene).
_BUILT: OrderedDict[tuple[Any, ...], tuple[Any, Scene]] = OrderedDict()


def clear_shared_worlds() -> None:
    """Drop the compiled worlds this process shares between its envs."""
    _BUILT.clear()
    release_memory()


class SceneCache:
    """The last `size` compiled (World, Scene) pairs by world seed, built on demand.

    Building a world and compiling it takes most of a second; the envs of one process (an
    evaluation worker flies pilots at several image sizes, tasks and weathers, one env each) build
    each world once: the compiled scene is kept for the process (the last :data:`SHARED_WORLDS`)
    and every env gets its own copy of the model (about 20 ms), so that what one env sets on its
    model (a marker's size) never reaches another.

    Args:
        kind: world kind; world_kwargs: extra `WorldSpec` fields; the rest as for `compile_scene`.
    """

    def __init__(self, kind: str, world_kwargs: dict[str, Any], drone: DroneConfig, markers: MarkerConfig,
                 max_image_size: int, merged: bool = True, size: int = 2) -> None:
        self.kind, self.world_kwargs = kind, dict(world_kwargs)
        self.drone, self.markers = drone, markers
        self.max_image_size, self.merged, self.size = max_image_size, merged, size
        self._entries: OrderedDict[int, tuple[Any, Scene]] = OrderedDict()

    def _key(self, world_seed: int) -> tuple[Any, ...]:
        fields = tuple(sorted((k, repr(v)) for k, v in self.world_kwargs.items()))
        return (self.kind, fields, int(world_seed), self.drone, self.markers,
                max(int(self.max_image_size), MIN_OFFSCREEN_PX), self.merged)

    def _shared(self, world_seed: int) -> tuple[Any, Scene]:
        from causalnav.worlds import WorldSpec, build_world

        key = self._key(world_seed)
        if key in _BUILT:
            _BUILT.move_to_end(key)
            return _BUILT[key]
        world = build_world(WorldSpec(kind=self.kind, seed=world_seed, **self.world_kwargs))
        scene = compile_scene(world, self.drone, self.markers, self.max_image_size, merged=self.merged)
        _BUILT[key] = (world, scene)
        while len(_BUILT) > SHARED_WORLDS:
            _BUILT.popitem(last=False)
        return world, scene

    def get(self, world_seed: int) -> tuple[Any, Scene]:
        """(World, Scene) of `world_seed`, from the cache or freshly built (evicting the oldest)."""
        if world_seed in self._entries:
            self._entries.move_to_end(world_seed)
            return self._entries[world_seed]
        world, pristine = self._shared(world_seed)
        scene = Scene(model=copy.copy(pristine.model), drone=pristine.drone)
        self._entries[world_seed] = (world, scene)
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)
            release_memory()
        return world, scene

    def clear(self) -> None:
        """Drop every world this cache holds (the process's shared ones stay)."""
        self._entries.clear()
        release_memory()
