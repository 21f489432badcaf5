"""The stand-in Cosys-AirSim shared by the AirSim backend's tests (a MuJoCo forest behind real RPC).

``aligned`` gives what makes `causalnav/AirSim-v0` on the stand-in see the MuJoCo env's world in
the same frame: the stand-in's origin (the MuJoCo point of the vehicle's spawn), the AirSim-side
bounds and obstacle height of that world, and ``ground_z=0`` (the stand-in's ground is at NED 0).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

import causalnav  # noqa: F401  (headless rendering before mujoco loads)
from causalnav.sim.airsim.standin import StandIn, StandInConfig, standin_settings

SIZE = 32
WORLD_SEED = 3
WORLD_KWARGS = {"texture_size": 64}


@dataclass(frozen=True)
class Aligned:
    """The stand-in's world as the AirSim env sees it."""

    address: str
    origin: np.ndarray  # (3,) MuJoCo world m of the AirSim world's origin
    kwargs: dict[str, Any]  # gym.make kwargs: address, bounds, max_obstacle_height, ground_z
    world_seed: int = WORLD_SEED
    world_kwargs: dict[str, Any] | None = None


@pytest.fixture(scope="session")
def standin() -> Iterator[StandIn]:
    with StandIn(StandInConfig(world="forest", world_seed=WORLD_SEED, world_kwargs=WORLD_KWARGS,
                               settings=standin_settings(SIZE))) as server:
        yield server


@pytest.fixture(scope="session")
def aligned(standin: StandIn) -> Aligned:
    origin, bounds, height = standin.run(
        lambda w: (w.origin.copy(), tuple(w.env.world.bounds), float(w.env.world.max_obstacle_height)))
    shifted = (bounds[0] - origin[0], bounds[1] - origin[0], bounds[2] - origin[1], bounds[3] - origin[1])
    return Aligned(address=standin.address, origin=origin, world_kwargs=WORLD_KWARGS,
                   kwargs={"address": standin.address, "bounds": shifted, "max_obstacle_height": height,
                           "ground_z": 0.0})
