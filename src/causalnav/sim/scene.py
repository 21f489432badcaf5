"""Assemble the simulated scene: a world, the drone and the markers, compiled into one model.

`compile_scene(world, ...)` builds a fresh `mujoco.MjSpec`, lets the world add its geometry
(`World.add_to(spec, merged=...)`), adds the drone (`add_drone`) and the markers (`add_markers`),
sets the render options that keep frames fast and bit-identical (no anti-aliasing, no shadows) and
compiles it. The camera's near/far planes are the world's (`World.add_to` sets them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco

from causalnav.sim.drone import DroneConfig, DroneHandles, add_drone
from causalnav.sim.markers import MarkerConfig, add_markers

#: Smallest offscreen buffer, so a 256 px camera can always render the scene (preview, benchmark).
MIN_OFFSCREEN_PX = 256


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
