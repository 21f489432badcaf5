"""`World.occupied` agrees with what MuJoCo's ray caster sees in group 3, and free sampling."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.worlds import World
from causalnav.worlds.geometry import matrix_to_quat, rotation_zy
from causalnav.worlds.obstacles import BOX, CAPSULE, CYLINDER, ELLIPSOID, SPHERE, ObstacleList

EPS = 0.004  # metres either side of a ray's hit point
CUTOFF = 60.0  # metres, ray length


def _rays(model: mujoco.MjModel, origins: np.ndarray, n_dir: int, rng: np.random.Generator
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cast ``n_dir`` random rays from each origin against ground + hidden primitives."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    group = np.array([1, 0, 0, 1, 0, 0], dtype=np.uint8)
    all_o, all_v, all_d = [], [], []
    for o in origins:
        v = rng.normal(size=(n_dir, 3))
        v[:, 2] *= 0.4  # mostly sideways, as the drone's lidar
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        gid = np.zeros(n_dir, dtype=np.int32)
        dist = np.zeros(n_dir)
        mujoco.mj_multiRay(model, data, o, v.ravel(), group, 1, -1, gid, dist, None, n_dir,
                            CUTOFF)
        all_o.append(np.repeat(o[None], n_dir, 0))
        all_v.append(v)
        # multiRay culls geoms beyond the cutoff, so a farther 'hit' is not the first one
        all_d.append(np.where((gid >= 0) & (dist <= CUTOFF), dist, np.inf))
    return np.concatenate(all_o), np.concatenate(all_v), np.concatenate(all_d)


def test_occupied_agrees_with_mujoco_rays(world: World, model: mujoco.MjModel) -> None:
    rng = np.random.default_rng(0)
    origins = np.stack([world.sample_free_position(rng, (0.5, 8.0), 0.05) for _ in range(25)])
    o, v, d = _rays(model, origins, 120, rng)
    hit = np.isfinite(d)
    assert hit.mean() > 0.5  # the world is cluttered enough to test anything
    # every point before the first hit is free; just past it is inside something
    before = o[hit] + v[hit] * (d[hit, None] - EPS) * rng.uniform(0.02, 1.0, (hit.sum(), 1))
    before_edge = o[hit] + v[hit] * (d[hit, None] - EPS)
    after = o[hit] + v[hit] * (d[hit, None] + EPS)
    assert not world.occupied(before).any()
    assert not world.occupied(before_edge).any()
    assert world.occupied(after).mean() > 0.995  # grazing hits of thin parts may exit again
    # rays that hit nothing within 60 m cross only free space
    miss = o[~hit] + v[~hit] * rng.uniform(0.0, CUTOFF, ((~hit).sum(), 1))
    assert not world.occupied(miss).any()


def test_occupied_is_vectorised_and_handles_many_points(world: World) -> None:
    rng = np.random.default_rng(1)
    xmin, xmax, ymin, ymax = world.bounds
    pts = np.stack([rng.uniform(xmin, xmax, 20_000), rng.uniform(ymin, ymax, 20_000),
                    rng.uniform(-1.0, 10.0, 20_000)], 1)
    occ = world.occupied(pts)
    assert occ.shape == (20_000,) and occ.dtype == bool
    assert np.all(occ[pts[:, 2] < 0])
    assert 0.0 < occ[pts[:, 2] >= 0].mean() < 0.5
    # inflating never frees a point, and frees fewer points the larger it is
    occ1 = world.occupied(pts, margin=1.0)
    assert np.all(occ1[occ]) and occ1.sum() > occ.sum()


def test_margin_inflates_each_primitive_type() -> None:
    obs = ObstacleList()
    rot = rotation_zy(0.4, 0.9)
    q = matrix_to_quat(rot)
    obs.add(SPHERE, [0, 0, 5], [1.0], "rock")
    obs.add(CAPSULE, [10, 0, 5], [0.5, 2.0], "crown", quat=q)
    obs.add(ELLIPSOID, [20, 0, 5], [2.0, 1.0, 0.5], "bush", quat=q)
    obs.add(CYLINDER, [30, 0, 5], [0.5, 2.0], "trunk", quat=q)
    obs.add(BOX, [40, 0, 5], [1.0, 2.0, 0.5], "house", quat=q)
    prims = obs.build()
    # along the local x axis of each primitive, the surface is at its first size (or radius)
    surf = np.array([1.0, 0.5, 2.0, 0.5, 1.0])
    axis = np.vstack([[1.0, 0, 0], rot[:, 0], rot[:, 0], rot[:, 0], rot[:, 0]])
    for margin in (0.0, 0.3):
        inside = prims.pos + axis * (surf + margin - 1e-6)[:, None]
        outside = prims.pos + axis * (surf + margin + 1e-3)[:, None]
        np.testing.assert_array_equal(prims.contains(inside, margin), [True] * 5)
        np.testing.assert_array_equal(prims.contains(outside, margin), [False] * 5)
    # capsule ends are round, cylinder ends are flat
    cap, cyl = prims.pos[1], prims.pos[3]
    near_axis, corner = rot[:, 2] * 2.3 + rot[:, 0] * 0.1, rot[:, 2] * 2.3 + rot[:, 0] * 0.45
    np.testing.assert_array_equal(prims.contains(np.stack([cap + near_axis, cap + corner])),
                                  [True, False])
    np.testing.assert_array_equal(
        prims.contains(np.stack([cyl + rot[:, 2] * 1.95 + rot[:, 0] * 0.45, cyl + near_axis])),
        [True, False])


def test_sample_free_position_is_free_seeded_and_in_bounds(world: World) -> None:
    a = world.sample_free_position(np.random.default_rng(3), (1.5, 3.0), 1.5)
    b = world.sample_free_position(3, (1.5, 3.0), 1.5)
    np.testing.assert_array_equal(a, b)
    pts = np.stack([world.sample_free_position(np.random.default_rng(s)) for s in range(30)])
    assert pts.shape == (30, 3)
    assert not world.occupied(pts, margin=1.5).any()
    assert np.all((pts[:, 2] >= 1.5) & (pts[:, 2] <= 3.0))
    xmin, xmax, ymin, ymax = world.bounds
    assert np.all((pts[:, 0] > xmin) & (pts[:, 0] < xmax) & (pts[:, 1] > ymin) & (pts[:, 1] < ymax))
    assert len({tuple(p) for p in pts}) == 30


def test_no_free_position_raises_config_error(world: World) -> None:
    with pytest.raises(ConfigError, match=r"no free start position in world .*lower density or change seed"):
        world.sample_free_position(0, z_range=(0.2, 0.4), clearance=1.0)
    with pytest.raises(ConfigError, match="z_range"):
        world.sample_free_position(0, z_range=(3.0, 1.0))
    with pytest.raises(ConfigError, match="margin must be >= 0"):
        world.occupied(np.zeros((1, 3)), margin=-1.0)
    with pytest.raises(ConfigError, match=r"shape \(N, 3\)"):
        world.occupied(np.zeros((4, 2)))


def test_occupied_agrees_with_mujoco_contacts(world: World) -> None:
    """A small free sphere touches something in MuJoCo exactly where `occupied` says so."""
    spec = mujoco.MjSpec()
    world.add_to(spec)
    probe = spec.worldbody.add_body(name="probe")
    probe.add_freejoint()
    radius = 0.02
    probe.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], contype=1,
                   conaffinity=1, group=4)
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(5)
    # points near obstacles (around the primitives' centres) and anywhere in the world
    lo, hi = world.obstacles.aabb()
    j = rng.integers(0, len(world.obstacles), 1500)
    near = rng.uniform(lo[j] - 0.5, hi[j] + 0.5)
    xmin, xmax, ymin, ymax = world.bounds
    anywhere = np.stack([rng.uniform(xmin, xmax, 500), rng.uniform(ymin, ymax, 500),
                         rng.uniform(-0.5, 6.0, 500)], 1)
    pts = np.concatenate([near, anywhere])
    inner, outer = world.occupied(pts, 0.0), world.occupied(pts, 2 * radius)
    clear = inner == outer  # not within the probe's size of a surface
    touching = np.zeros(len(pts), dtype=bool)
    for i in np.nonzero(clear)[0]:
        data.qpos[:3] = pts[i]
        data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        mujoco.mj_forward(model, data)
        touching[i] = data.ncon > 0
    assert clear.sum() > 1800 and inner[clear].sum() > 300
    np.testing.assert_array_equal(touching[clear], inner[clear])
