"""The grid ray caster gives MuJoCo's distances: every primitive type, any orientation, real worlds."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from causalnav.sim.drone import DroneConfig
from causalnav.sim.env import CausalNavEnv
from causalnav.sim.lidar import Lidar, LidarConfig
from causalnav.sim.markers import MarkerConfig
from causalnav.sim.scene import compile_scene

TYPES = (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_ELLIPSOID,
         mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_BOX)


@dataclass
class PrimitiveWorld:
    """60 hidden primitives of every type at random positions, sizes and orientations, plus the ground."""

    seed: int = 0

    def add_to(self, mjspec: mujoco.MjSpec, merged: bool = True) -> None:
        rng = np.random.default_rng(self.seed)
        mjspec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[50, 50, 0.1], group=0)
        for i in range(60):
            quat = rng.normal(size=4)
            quat = quat / np.linalg.norm(quat) if i % 3 else np.array([1.0, 0, 0, 0])
            mjspec.worldbody.add_geom(type=TYPES[i % len(TYPES)], size=rng.uniform(0.2, 2.0, 3).tolist(),
                                      pos=[*rng.uniform(-25, 25, 2), rng.uniform(0.0, 8.0)], quat=quat.tolist(),
                                      group=3)


def compare(model: mujoco.MjModel, data: mujoco.MjData, body: int, yaw: float, config: LidarConfig) -> int:
    grid = Lidar(model, config, body)
    ref = Lidar(model, LidarConfig(**{**config.__dict__, "backend": "mujoco", "threads": 1}), body)
    d1, g1 = (x.copy() for x in grid.distances(data, yaw))
    d2, g2 = (x.copy() for x in ref.distances(data, yaw))
    grid.close()
    ref.close()
    assert grid._grid is not None  # the grid path really ran
    assert np.allclose(d1, d2, atol=1e-9, rtol=0)
    assert np.array_equal(g1, g2)
    return int((d1 >= 0).sum())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_primitive_type_matches_mj_multiray(seed: int) -> None:
    scene = compile_scene(PrimitiveWorld(seed), DroneConfig(), MarkerConfig(n_blazes=0), 64)
    data = mujoco.MjData(scene.model)
    rng = np.random.default_rng(seed)
    h = scene.drone
    for k in range(4):
        data.qpos[h.qpos_adr:h.qpos_adr + 3] = [*rng.uniform(-20, 20, 2), rng.uniform(0.5, 9.0)]
        mujoco.mj_forward(scene.model, data)
        cfg = LidarConfig(channels=(12, 1, 16, 7)[k], azimuth_steps=(180, 360, 97, 360)[k],
                          vertical_fov_deg=((-40.0, 40.0), (-5.0, -5.0), (-90.0, 90.0), (-15.0, 30.0))[k])
        hits = compare(scene.model, data, h.body_id, rng.uniform(-np.pi, np.pi), cfg)
        assert hits > 0


@pytest.mark.parametrize("world", ["forest", "neighborhood"])
def test_real_worlds_match_mj_multiray(world: str) -> None:
    env = CausalNavEnv(world=world, image_size=32, world_kwargs={"texture_size": 64})
    for seed in (1, 2):
        env.reset(seed=seed)
        hits = compare(env.model, env.data, env._scene.drone.body_id, env.yaw, LidarConfig())
        assert hits > 1000
    env.close()


def test_mj_multiray_on_two_threads_gives_the_one_thread_hits_and_does_not_crash() -> None:
    """The "mujoco" backend on 2 threads (each casting on its own MjData: mj_multiRay's scratch
    memory lives on the MjData's stack) gives the hits of 1 thread, sweep after sweep."""
    env = CausalNavEnv(world="forest", image_size=32, world_kwargs={"texture_size": 64})
    env.reset(seed=1)
    body = env._scene.drone.body_id
    one, two = (Lidar(env.model, LidarConfig(backend="mujoco", threads=t), body) for t in (1, 2))
    try:
        assert two._pool is not None
        rng = np.random.default_rng(0)
        for k in range(60):
            env.data.qpos[:2] += rng.uniform(-0.5, 0.5, 2)
            mujoco.mj_forward(env.model, env.data)
            d1, g1 = (x.copy() for x in one.distances(env.data, 0.1 * k))
            d2, g2 = (x.copy() for x in two.distances(env.data, 0.1 * k))
            np.testing.assert_array_equal(d1, d2)
            np.testing.assert_array_equal(g1, g2)
        assert (d1 >= 0).sum() > 1000
    finally:
        one.close()
        two.close()
        env.close()
