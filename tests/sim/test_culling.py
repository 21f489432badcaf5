"""Tiled worlds and per-frame view-frustum culling: the frames, the lidar and old datasets unchanged."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import causalnav  # noqa: F401  (headless GL before mujoco)
from causalnav.analysis.rerender import Rerenderer, recorded_world_kwargs, reproduction_error
from causalnav.data.reader import open_dataset
from causalnav.errors import ConfigError, DataError
from causalnav.geometry import yaw_quaternion
from causalnav.sim.culling import CULLED_GROUP, STATIC_VISUAL_GROUP
from causalnav.sim.registry import DEFAULT_ENV_IDS, TILE_SIZE, WORLD_TILES
from causalnav.weather import WEATHER_NAMES, make_weather
from causalnav.worlds import WorldSpec, build_world

FIXTURES = Path(__file__).parent / "fixtures"
WORLDS = ("forest", "neighborhood")


def _pose(env: gym.Env, position: np.ndarray, yaw: float, pitch: float = 0.0) -> None:
    """Drone at `position` with heading `yaw` (and a nose-down `pitch`, rad); kinematics updated."""
    u = env.unwrapped
    q = yaw_quaternion(yaw)
    if pitch:
        qp = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
        out = np.empty(4)
        mujoco.mju_mulQuat(out, q, qp)
        q = out
    u.data.qpos[:3] = position
    u.data.qpos[3:7] = q
    mujoco.mj_forward(u.model, u.data)


def _states(env: gym.Env, n: int, seed: int) -> list[tuple[np.ndarray, float, float]]:
    rng = np.random.default_rng(seed)
    world = env.unwrapped.world
    return [(world.sample_free_position(rng, z_range=(1.0, 12.0)), float(rng.uniform(-math.pi, math.pi)),
             float(rng.uniform(-0.4, 0.4))) for _ in range(n)]


@pytest.fixture(scope="module", params=WORLDS)
def pair(request: pytest.FixtureRequest):
    """The default (tiled) env of a world, culled and unculled, in the same world."""
    envs = [gym.make(DEFAULT_ENV_IDS[request.param], image_size=128, cull=c) for c in (True, False)]
    for env in envs:
        env.reset(seed=3, options={"world_seed": 17})
    yield request.param, envs[0], envs[1]
    for env in envs:
        env.close()


@pytest.mark.parametrize("size", [pytest.param(32, marks=pytest.mark.slow), 64,
                                  pytest.param(128, marks=pytest.mark.slow)])
def test_culled_and_unculled_frames_are_bit_identical_under_every_weather(size: int) -> None:
    """Random states (positions, headings, pitches) of both worlds: RGB, depth and segmentation of
    the culled render equal the unculled render bit for bit, and so does every weather applied to
    them; and the culler did leave tiles out (else the check would say nothing)."""
    weathers = [make_weather(name) for name in WEATHER_NAMES]
    culled_share = []
    for world in WORLDS:
        culled, plain = (gym.make(DEFAULT_ENV_IDS[world], image_size=size, cull=c) for c in (True, False))
        try:
            for w, world_seed in enumerate((5, 29)):
                for env in (culled, plain):
                    env.reset(seed=w, options={"world_seed": world_seed})
                for k, (position, yaw, pitch) in enumerate(_states(plain, 5, 100 * w + size)):
                    frames = []
                    for env in (culled, plain):
                        _pose(env, position, yaw, pitch)
                        frames.append(env.unwrapped.render_frame(segmentation=True))
                    a, b = frames
                    where = f"{world} world {world_seed} state {k} at {size} px"
                    np.testing.assert_array_equal(a.rgb, b.rgb, err_msg=where)
                    np.testing.assert_array_equal(a.depth, b.depth, err_msg=where)
                    np.testing.assert_array_equal(a.seg, b.seg, err_msg=where)
                    for weather in weathers:
                        rng = [np.random.default_rng([7, k]) for _ in range(2)]
                        np.testing.assert_array_equal(weather.apply(a.rgb, a.depth, rng[0]),
                                                      weather.apply(b.rgb, b.depth, rng[1]),
                                                      err_msg=f"{where}, {weather.name}")
                    cam = culled.unwrapped.camera
                    culled_share.append(1.0 - cam.culler.visible(*cam.pose(culled.unwrapped.data)).mean())
        finally:
            culled.close()
            plain.close()
    assert np.mean(culled_share) > 0.4, f"culling left out only {np.mean(culled_share):.0%} of the tiles"


def test_culling_restores_the_geom_groups_and_leaves_out_tiles_behind_the_camera(pair) -> None:
    _, culled, _ = pair
    u = culled.unwrapped
    cam = u.camera
    ids = cam.culler.geom_ids
    assert len(ids) > 20, "the default world is tiled"
    position = np.array([0.0, 0.0, 3.0])
    _pose(culled, position, 0.0)
    keep = cam.culler.visible(*cam.pose(u.data))
    # a tile whose whole box lies behind the camera (x < 0 everywhere) is left out; one ahead is kept
    xs = cam.culler.corners[..., 0]
    behind = xs.max(axis=1) < position[0] - 1.0
    assert behind.any() and not keep[behind].any()
    centre = cam.culler.corners.mean(axis=1)  # a box whose centre is in view is kept
    ahead = ((centre[:, 0] > 5.0) & (np.abs(centre[:, 1]) < 0.5 * centre[:, 0])
             & (np.abs(centre[:, 2] - position[2]) < 0.5 * centre[:, 0]))
    assert ahead.any() and keep[ahead].all()
    u.render_frame()
    assert (u.model.geom_group[ids] == STATIC_VISUAL_GROUP).all()
    assert not (u.model.geom_group == CULLED_GROUP).any()


def test_lidar_hits_are_the_same_culled_unculled_tiled_and_whole_map() -> None:
    """The lidar sees only the hidden primitives: tiles and culling change none of its hits."""
    envs = [gym.make("causalnav/Forest-v1", image_size=32, cull=True),
            gym.make("causalnav/Forest-v1", image_size=32, cull=False),
            gym.make("causalnav/Forest-v0", image_size=32)]
    try:
        for env in envs:
            env.reset(seed=0, options={"world_seed": 8})
        for position, yaw, _ in _states(envs[0], 4, 2):
            scans = []
            for env in envs:
                _pose(env, position, yaw)
                env.unwrapped.render_frame()  # a culled render between sweeps must not leak into rays
                scans.append(env.unwrapped.lidar_scan())
            assert len(scans[0]) > 100
            for other in scans[1:]:
                np.testing.assert_array_equal(scans[0], other)
    finally:
        for env in envs:
            env.close()


def test_tiles_partition_the_whole_map_meshes() -> None:
    """Tiling cuts the same triangles into more meshes: per material, the tiles hold exactly the
    whole-map mesh's triangle count; obstacles are the same; every tile index is on the map."""
    whole = build_world(WorldSpec("neighborhood", seed=4, size=120.0, texture_size=64))
    tiled = build_world(WorldSpec("neighborhood", seed=4, size=120.0, texture_size=64, tile_size=TILE_SIZE))
    assert whole.n_triangles == tiled.n_triangles
    np.testing.assert_array_equal(whole.obstacles.pos, tiled.obstacles.pos)
    cols = math.ceil(120.0 / TILE_SIZE)
    tiles = {tiled.tile_of(obj) for obj in tiled.objects}
    assert all(0 <= ix < cols and 0 <= iy < cols for ix, iy in tiles)
    assert len(tiles) > cols  # spread over many tiles
    assert {whole.tile_of(obj) for obj in whole.objects} == {None}
    counts: dict[str, list[int]] = {"whole": [], "tiled": []}
    for name, world in (("whole", whole), ("tiled", tiled)):
        spec = mujoco.MjSpec()
        world.add_to(spec)
        model = spec.compile()
        faces: dict[str, int] = {}
        for g in np.nonzero(model.geom_group == 1)[0]:
            mat = model.material(model.geom_matid[g]).name
            faces[mat] = faces.get(mat, 0) + int(model.mesh_facenum[model.geom_dataid[g]])
        counts[name] = sorted(faces.items())
    assert counts["whole"] == counts["tiled"]


@pytest.mark.parametrize("tile", [0.0, -5.0, 200.0, float("nan"), "20"])
def test_bad_tile_sizes_are_refused_with_the_allowed_range(tile: object) -> None:
    with pytest.raises(ConfigError, match=r"tile_size must be a number of metres in \(0, 140\]"):
        WorldSpec("forest", seed=0, tile_size=tile)  # type: ignore[arg-type]


def test_world_versions_refuse_a_tile_size_of_the_other_version() -> None:
    with pytest.raises(ConfigError, match=r"Forest-v0 builds its visuals with tile_size=None.*use causalnav/Forest-v1"):
        gym.make("causalnav/Forest-v0", world_kwargs={"tile_size": 10.0})
    with pytest.raises(ConfigError, match=r"Neighborhood-v1.*use causalnav/Neighborhood-v0"):
        gym.make("causalnav/Neighborhood-v1", world_kwargs={"tile_size": None})
    env = gym.make("causalnav/Forest-v1", image_size=32, world_kwargs={"tile_size": 35.0})
    env.reset(seed=0)
    assert env.unwrapped.world.spec.tile_size == 35.0
    env.close()


@pytest.mark.parametrize("name", ["v0-static-forest-32", "v0-static-neighborhood-32"])
def test_a_dataset_recorded_before_tiles_re_renders_to_its_recorded_frames(name: str) -> None:
    """Datasets recorded before the change (committed fixtures) name the -v0 worlds, which keep the
    whole-map meshes: every record re-renders to its recorded image, bit for bit."""
    ds = open_dataset(FIXTURES / name)
    slot = ds.entries[0].slot
    attrs = ds.attrs(slot)
    assert attrs["env_id"].endswith("-v0") and "tile_size" not in attrs["world"]
    records = np.arange(ds.entries[0].length)
    with Rerenderer(ds) as rr:
        frames = rr.render(slot, records)
        assert rr._env_for(slot).world.spec.tile_size is None
    np.testing.assert_array_equal(frames.rgb, ds.read(slot, "image"))
    assert reproduction_error(ds, slot, frames) == 0.0
    assert frames.target_mask.any()


def test_rerendering_refuses_a_recorded_world_of_another_version() -> None:
    ds = open_dataset(FIXTURES / "v0-static-forest-32")
    attrs = dict(ds.attrs(ds.entries[0].slot))
    attrs["world"] = {**attrs["world"], "tile_size": 20.0}
    with pytest.raises(DataError, match=r"tile_size=20\.0.*causalnav/Forest-v0.*tile_size=None.*Forest-v1"):
        recorded_world_kwargs(attrs, "the dataset")
    assert recorded_world_kwargs(ds.attrs(ds.entries[0].slot), "x") == {
        "world_kwargs": {k: v for k, v in attrs["world"].items() if k not in ("kind", "seed", "tile_size")}}


@pytest.mark.slow
def test_new_datasets_record_the_tiled_world_and_re_render(tmp_path: Path) -> None:
    """A collection on the default world records `-v1` and its tile size, and re-renders exactly."""
    from causalnav.data.collect import CollectConfig, collect

    out = collect(CollectConfig(task="static", world="forest", episodes=1, seed=1, image_size=32,
                                weather="clear", out=tmp_path / "ds", workers=1, progress=False))
    ds = open_dataset(out)
    slot = ds.entries[0].slot
    attrs = ds.attrs(slot)
    assert attrs["env_id"] == "causalnav/Forest-v1"
    assert attrs["world"]["tile_size"] == WORLD_TILES["causalnav/Forest-v1"]
    rows = np.linspace(0, ds.entries[0].length - 1, 6).astype(int)
    with Rerenderer(ds) as rr:
        frames = rr.render(slot, rows)
    np.testing.assert_array_equal(frames.rgb, ds.read(slot, "image")[rows])


@pytest.mark.slow
def test_frames_do_not_depend_on_the_rasteriser_thread_count(tmp_path: Path) -> None:
    """Worker processes render with ``LP_NUM_THREADS=1`` (causalnav.parallel): the same frames as
    Mesa's default thread count."""
    import subprocess
    import sys

    script = tmp_path / "frames.py"
    script.write_text(
        "import sys, numpy as np, gymnasium as gym, causalnav\n"
        "e = gym.make('causalnav/Forest-v1', image_size=64); e.reset(seed=0, options={'world_seed': 3})\n"
        "frames = []\n"
        "for k in range(6):\n"
        "    e.step(np.array([1.0, 0.3, 0.1, 0.5 * k], np.float32)); f = e.unwrapped.render_frame()\n"
        "    frames += [f.rgb, f.depth]\n"
        "np.savez(sys.argv[1], *frames)\n")
    import os

    outs = []
    for threads in ("1", "3"):
        out = tmp_path / f"t{threads}.npz"
        env = {**os.environ, "LP_NUM_THREADS": threads}
        subprocess.run([sys.executable, str(script), str(out)], check=True, env=env, timeout=300)
        outs.append(np.load(out))
    assert all(np.array_equal(outs[0][k], outs[1][k]) for k in outs[0])


def test_the_drone_parts_its_camera_cannot_see_are_left_out_and_those_it_sees_are_drawn() -> None:
    """The forward camera sees none of the drone's own parts: all its visual geoms are left out of
    every frame. A camera mounted 1 m behind the hull sees the hull: it is kept, and its culled
    frames still equal the unculled ones (the hull in them)."""
    from causalnav.sim.drone import DroneConfig

    env = gym.make(DEFAULT_ENV_IDS["forest"], image_size=64)
    env.reset(seed=0, options={"world_seed": 5})
    u = env.unwrapped
    body = u.model.cam_bodyid[u.camera.camera_id]
    visual = np.nonzero((u.model.geom_bodyid == body) & (u.model.geom_group == 2))[0]
    assert len(visual) >= 5 and set(u.camera.culler.own_ids) == set(visual)
    env.close()
    behind = DroneConfig(camera_offset=(-1.0, 0.0, 0.15))
    culled, plain = (gym.make(DEFAULT_ENV_IDS["forest"], image_size=64, cull=c, drone=behind) for c in (True, False))
    try:
        for env in (culled, plain):
            env.reset(seed=0, options={"world_seed": 5})
        u = culled.unwrapped
        hull = u.model.geom("drone_hull").id
        assert hull not in u.camera.culler.own_ids
        frames = [e.unwrapped.render_frame(segmentation=True) for e in (culled, plain)]
        assert (frames[0].seg == hull).any()  # the hull shows
        np.testing.assert_array_equal(frames[0].rgb, frames[1].rgb)
        np.testing.assert_array_equal(frames[0].seg, frames[1].seg)
    finally:
        culled.close()
        plain.close()
