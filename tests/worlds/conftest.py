"""Shared fixtures for the world tests: small real worlds compiled by MuJoCo once per session."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import pytest

import causalnav  # noqa: F401  (MUJOCO_GL before mujoco)
from causalnav.worlds import World, WorldSpec, build_world


def compile_world(world: World, merged: bool = True, camera: bool = True) -> mujoco.MjModel:
    """The world in a fresh MjSpec, with a mocap camera body ``cam`` looking along +x."""
    spec = mujoco.MjSpec()
    spec.visual.quality.offsamples = 0
    world.add_to(spec, merged=merged)
    if camera:
        body = spec.worldbody.add_body(name="cam", pos=[0, 0, 2], mocap=True)
        body.add_camera(name="fpv", pos=[0, 0, 0], xyaxes=[0, -1, 0, 0, 0, 1], fovy=90)
    return spec.compile()


@pytest.fixture(scope="session", name="compile_world")
def compile_world_fixture() -> Callable[..., mujoco.MjModel]:
    return compile_world


@pytest.fixture(scope="session", params=["forest", "neighborhood"])
def world(request: pytest.FixtureRequest) -> World:
    return build_world(WorldSpec(request.param, seed=5, size=120.0, texture_size=64))


@pytest.fixture(scope="session")
def model(world: World) -> mujoco.MjModel:
    return compile_world(world)
