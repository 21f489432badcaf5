"""Simulator throughput: env.step with view-frustum culling against the unculled env (64 and 128
px), whether culled frames are bit-identical, env.step against a bare MuJoCo render of the same
world, merged vs per-geom visuals, the lidar sweep + voxel-map insert, render at 256 px, and the
memory of one env.

    python benchmarks/sim_throughput.py [--seed 0] [--seconds 2] [--weather Fog-v0] [--json]
    python benchmarks/sim_throughput.py --tiles 10,20,35,70   # culled render time against tile size
    python benchmarks/sim_throughput.py --seconds 0.05 --rounds 1 --states 3 --json   # tiny (the tests)

Every figure is measured in this run; the ratios compare measurements taken alternately (rounds of
each, median of the rounds), so a busy machine slows both sides alike. With ``--json`` the output
ends with one JSON line holding the figures by name.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import replace

import gymnasium as gym
import numpy as np

import causalnav  # noqa: F401  (headless GL before mujoco)
from causalnav.sim.camera import CameraRenderer
from causalnav.sim.registry import DEFAULT_ENV_IDS

#: The whole-map (-v0) env of each world: the reference of the figures measured before tiles.
WHOLE_MAP_ENV_IDS = {"forest": "causalnav/Forest-v0", "neighborhood": "causalnav/Neighborhood-v0"}
TARGETS = {"env_step_culled_vs_unculled_64": 2.5, "env_step_culled_vs_unculled_128": 2.5,
           "culled_frames_identical": 1.0, "env_step_vs_bare_render": 0.6, "merged_vs_per_geom": 2.0, "lidar_sweeps_per_s": 50.0, "env_rss_mb": 500.0}


def rate(fn: Callable[[], object], seconds: float) -> float:
    """Calls per second of `fn` over about `seconds` (after one warm-up call)."""
    fn()
    n, start = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds and n >= 5:
            return n / elapsed


def alternate(fns: dict[str, Callable[[], object]], seconds: float, rounds: int) -> dict[str, float]:
    """Median over `rounds` of each function's rate, the functions measured in turn."""
    runs: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            runs[k].append(rate(fn, seconds / rounds))
    return {k: statistics.median(v) for k, v in runs.items()}


def rss_mb() -> float:
    """Resident memory of this process in MB (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


class Hover:
    """Steps an env hovering while turning slowly (no collisions, the view keeps changing)."""

    def __init__(self, env: gym.Env, seed: int) -> None:
        self.env = env
        self.seed = seed
        self.env.reset(seed=seed)
        self.yaw = float(env.unwrapped.yaw)  # type: ignore[attr-defined]

    def __call__(self) -> None:
        self.yaw += 0.05
        _, _, term, trunc, _ = self.env.step(np.array([0.0, 0.0, 0.0, self.yaw], np.float32))
        if term or trunc:
            self.env.reset(seed=self.seed)


def random_states(env: gym.Env, n: int, seed: int) -> list[tuple[np.ndarray, float]]:
    """`n` free start positions (3,) with headings in the env's current world."""
    rng = np.random.default_rng(seed)
    world = env.unwrapped.world  # type: ignore[attr-defined]
    return [(world.sample_free_position(rng), float(rng.uniform(-np.pi, np.pi))) for _ in range(n)]


def pose(env: gym.Env, position: np.ndarray, yaw: float) -> None:
    """Put the drone of `env` at `position` facing `yaw` and recompute the kinematics."""
    import mujoco

    from causalnav.geometry import yaw_quaternion

    u = env.unwrapped
    u.data.qpos[:3] = position  # type: ignore[attr-defined]
    u.data.qpos[3:7] = yaw_quaternion(yaw)  # type: ignore[attr-defined]
    mujoco.mj_forward(u.model, u.data)  # type: ignore[attr-defined]


def frames_identical(world: str, sizes: tuple[int, ...], states: int, seed: int) -> tuple[int, int]:
    """(states whose culled and unculled RGB + depth + segmentation agree bit for bit, states
    compared) over `states` random states of 3 world seeds per image size."""
    same = total = 0
    for size in sizes:
        culled = gym.make(DEFAULT_ENV_IDS[world], image_size=size, cull=True)
        plain = gym.make(DEFAULT_ENV_IDS[world], image_size=size, cull=False)
        for w in range(3):
            for env in (culled, plain):
                env.reset(seed=seed, options={"world_seed": seed + w})
            for position, yaw in random_states(plain, states // 3, seed + 17 * w):
                a, b = [], []
                for env, out in ((culled, a), (plain, b)):
                    pose(env, position, yaw)
                    out.append(env.unwrapped.render_frame(segmentation=True))  # type: ignore[attr-defined]
                fa, fb = a[0], b[0]
                same += bool(np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth, fb.depth)
                             and np.array_equal(fa.seg, fb.seg))
                total += 1
        culled.close()
        plain.close()
    return same, total


def culling_rates(world: str, size: int, seconds: float, rounds: int, seed: int,
                  weather: str) -> dict[str, float]:
    """env.step rates (hovering, turning) of the culled -v1 env, the same env unculled, and the
    whole-map -v0 env, measured alternately."""
    v0 = WHOLE_MAP_ENV_IDS[world]
    envs = {"culled": gym.make(DEFAULT_ENV_IDS[world], weather=weather, image_size=size, cull=True),
            "unculled": gym.make(DEFAULT_ENV_IDS[world], weather=weather, image_size=size, cull=False),
            "v0": gym.make(v0, weather=weather, image_size=size, cull=False)}
    steps = {k: Hover(e, seed) for k, e in envs.items()}
    out = alternate(steps, seconds, rounds)
    for e in envs.values():
        e.close()
    return out


def flight_states(env: gym.Env, n: int, seed: int) -> Iterator[None]:
    """Pose `env` (a static-task env) `n` times as a flight sees the forest: a start of episode
    seed ``seed + i`` (each its own world), moved a random part of the way to its target and facing
    it. Such views look across the map, where random states often face its edge. A seed whose
    reset places no target (the task's placement failed: no ``"target"`` in ``info``) is skipped
    for the next one; after ``10 * n + 10`` seeds without ``n`` placed starts this raises."""
    rng = np.random.default_rng(seed)
    placed = tried = 0
    while placed < n:
        if tried >= 10 * n + 10:
            raise RuntimeError(f"flight_states: only {placed} of {tried} static-task resets from seed "
                               f"{seed} placed a target; try another --seed or fewer --states")
        _, info = env.reset(seed=seed + tried)
        tried += 1
        if "target" not in info:  # a placement failure: no target to face
            continue
        placed += 1
        start, target = np.asarray(info["position"], float), np.asarray(info["target"], float)
        position = start + rng.uniform(0.0, 0.8) * (target - start)
        position[2] = start[2]
        pose(env, position, float(np.arctan2(*(target - position)[1::-1])))
        yield


def random_views(env: gym.Env, n: int, seed: int) -> Iterator[None]:
    """Pose `env` at the `n` states of `random_states`, one after the other."""
    for position, yaw in random_states(env, n, seed):
        pose(env, position, yaw)
        yield


def draw_without(env: gym.Env, hidden: np.ndarray, drone: bool, sky: bool) -> None:
    """Draw and read one frame of `env`'s camera with the static visuals `hidden` (a mask over its
    culler's geoms) left out, the drone's own parts drawn only if `drone`, the sky only if `sky`;
    the model's geom groups are restored afterwards."""
    import mujoco

    from causalnav.sim.culling import CULLED_GROUP

    u = env.unwrapped
    cam = u.camera  # type: ignore[attr-defined]
    culler, groups = cam.culler, u.model.geom_group  # type: ignore[attr-defined]
    saved = groups.copy()
    groups[culler.geom_ids[hidden]] = CULLED_GROUP
    if not drone:
        groups[culler.own_ids] = CULLED_GROUP
    cam._update_scene(u.data)  # type: ignore[attr-defined]
    groups[:] = saved
    cam._scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = int(sky)  # type: ignore[attr-defined]
    mujoco.mjr_render(cam._rect, cam._scene, cam._ctx)  # type: ignore[attr-defined]
    mujoco.mjr_readPixels(cam._rgb, cam._zbuf, cam._rect, cam._ctx)  # type: ignore[attr-defined]


def render_breakdown(world: str, size: int, states: int, seed: int, flights: bool = False) -> dict[str, float]:
    """Median ms of one culled frame (draw + read) over random states (or, with `flights`, over
    views from the static task's flights, see `flight_states`), and of the same frame with parts
    left out, measured alternately per state: where a frame's time goes, and what the optional
    level of detail could win at most (every tile farther than 25 or 40 m left out)."""
    env = gym.make(DEFAULT_ENV_IDS[world], image_size=size, cull=True, task="static" if flights else None)
    env.reset(seed=seed)
    times: dict[str, list[float]] = {k: [] for k in ("culled", "unculled", "no_world", "no_sky_no_world",
                                                     "near_40m", "near_25m", "drone_drawn")}
    for _ in flight_states(env, states, seed) if flights else random_views(env, states, seed + 1):
        u = env.unwrapped
        cam = u.camera  # type: ignore[attr-defined]
        culler = cam.culler  # a flight view may be in another world: its own culler
        reach = np.linalg.norm(culler.half_axes, axis=2).sum(axis=1)  # a bound on each box's radius
        pos, rot = cam.pose(u.data)  # type: ignore[attr-defined]
        keep = culler.visible(pos, rot)
        far = np.linalg.norm(culler.centres - pos, axis=1) - reach
        hide = {"culled": ~keep, "unculled": np.zeros_like(keep), "no_world": np.ones_like(keep),
                "no_sky_no_world": np.ones_like(keep), "near_40m": ~keep | (far > 40.0),
                "near_25m": ~keep | (far > 25.0), "drone_drawn": ~keep}
        for name in times:
            args = (env, hide[name], name in ("drone_drawn", "unculled"), name != "no_sky_no_world")
            draw_without(*args)
            runs = []
            for _ in range(5):
                start = time.perf_counter()
                draw_without(*args)
                runs.append(time.perf_counter() - start)
            times[name].append(1000.0 * statistics.median(runs))
    env.close()
    return {k: statistics.median(v) for k, v in times.items()}


def tile_sweep(world: str, tiles: list[float], size: int, seconds: float, rounds: int, seed: int) -> None:
    """Print env.step rates of the culled and unculled env for each tile size (and whole-map)."""
    print(f"tile size sweep, {world}, {size} px, hovering at seed {seed} (steps/s, alternating rounds)")
    for tile in tiles:
        envs = {c: gym.make(DEFAULT_ENV_IDS[world], image_size=size, cull=c == "culled",
                            world_kwargs={"tile_size": tile}) for c in ("culled", "unculled")}
        r = alternate({k: Hover(e, seed) for k, e in envs.items()}, seconds, rounds)
        geoms = int((envs["culled"].unwrapped.model.geom_group == 1).sum())  # type: ignore[attr-defined]
        print(f"  tile {tile:6.1f} m  {geoms:4d} visual geoms  culled {r['culled']:7.1f}  unculled "
              f"{r['unculled']:7.1f}  ratio {r['culled'] / r['unculled']:.2f}")
        for e in envs.values():
            e.close()


def physics_rates(model: object, data: object, handles: object, seconds: float) -> dict[int, tuple[float, float]]:
    """Per physics rate: (control steps/s of controller + physics alone, |v - 1 m/s| at 1 s after a step command)."""
    import mujoco

    from causalnav.sim.controller import VelocityController
    from causalnav.sim.drone import DroneConfig

    out = {}
    saved = model.opt.timestep  # type: ignore[attr-defined]
    start = data.qpos.copy()  # type: ignore[attr-defined]
    for hz in (200, 500):
        cfg = DroneConfig(physics_rate_hz=hz)
        model.opt.timestep = cfg.timestep  # type: ignore[attr-defined]
        ctl = VelocityController(cfg, handles)  # type: ignore[arg-type]

        def control_step(ctl: VelocityController = ctl, cfg: DroneConfig = cfg) -> None:
            ctl.set_command(np.array([1.0, 0.0, 0.0]), 0.0, 0.0)
            for _ in range(cfg.substeps):
                ctl.apply(model, data)  # type: ignore[arg-type]
                mujoco.mj_step(model, data)

        mujoco.mj_resetData(model, data)
        data.qpos[:] = start  # type: ignore[attr-defined]
        data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]  # type: ignore[attr-defined]
        mujoco.mj_forward(model, data)
        ctl.reset(0.0)
        for _ in range(20):
            control_step()
        err = float(np.linalg.norm(data.qvel[:3] - [1.0, 0.0, 0.0]))  # type: ignore[attr-defined]
        out[hz] = (rate(control_step, seconds), err)
    model.opt.timestep = saved  # type: ignore[attr-defined]
    mujoco.mj_resetData(model, data)
    data.qpos[:] = start  # type: ignore[attr-defined]
    mujoco.mj_forward(model, data)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="forest")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--weather", default="Fog-v0", help="weather applied in the env.step figure")
    parser.add_argument("--seconds", type=float, default=2.0, help="measuring time per figure")
    parser.add_argument("--rounds", type=int, default=8, help="interleaved rounds per figure (median)")
    parser.add_argument("--states", type=int, default=60, help="random states per image size in the frame check")
    parser.add_argument("--tiles", default=None, help="comma-separated tile sizes (m): only run the tile sweep")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    import mujoco  # after causalnav, which selects the headless GL backend

    if args.tiles:
        for size in (64, 128):
            tile_sweep(args.world, [float(t) for t in args.tiles.split(",")], size, args.seconds, args.rounds,
                       args.seed)
        return
    cull = {size: culling_rates(args.world, size, 2 * args.seconds, args.rounds, args.seed, args.weather)
            for size in (64, 128)}
    same = [frames_identical(w, (32, 64, 128), args.states, args.seed) for w in ("forest", "neighborhood")]
    parts = render_breakdown(args.world, 64, args.states, args.seed)
    flight = render_breakdown(args.world, 64, args.states, args.seed, flights=True)
    identical = sum(s for s, _ in same) / sum(n for _, n in same)
    env_id = WHOLE_MAP_ENV_IDS[args.world]
    env = gym.make(env_id, weather=args.weather, image_size=128)
    step = Hover(env, args.seed)
    base = env.unwrapped
    for _ in range(20):
        step()
    rss_one_env = rss_mb()
    for k in range(1, 9):  # new worlds: memory must not creep
        env.reset(seed=args.seed + k)
    rss_after_worlds = rss_mb()
    step.env.reset(seed=args.seed)
    model, data = base.model, base.data  # type: ignore[attr-defined]

    bare = mujoco.Renderer(model, 128, 128)
    option = mujoco.MjvOption()
    option.geomgroup[3] = option.geomgroup[4] = 0
    camera = base.camera.camera  # type: ignore[attr-defined]
    rgb = np.zeros((128, 128, 3), np.uint8)

    def bare_render() -> None:
        bare.update_scene(data, camera, option)
        bare.render(out=rgb)

    per_geom = gym.make(env_id, weather=args.weather, image_size=128, merged=False)
    step_per_geom = Hover(per_geom, args.seed)
    n_geom = (int(model.ngeom), int(per_geom.unwrapped.model.ngeom))  # type: ignore[attr-defined]

    from causalnav.planning.voxel_map import VoxelMap

    voxels = VoxelMap(voxel_size=1.0, capacity=100_000, inflation=1)
    n_points = [0]

    def lidar_sweep() -> None:
        points = base.lidar_scan()  # type: ignore[attr-defined]
        voxels.insert(points)
        n_points[0] = len(points)

    def lidar_only() -> None:
        base.lidar_scan()  # type: ignore[attr-defined]

    # the same sweep through MuJoCo's own mj_multiRay (the reference the grid caster is tested against)
    from causalnav.sim.lidar import Lidar

    grid_lidar = base.lidar  # type: ignore[attr-defined]
    multiray = Lidar(grid_lidar.model, replace(grid_lidar.config, backend="mujoco"), grid_lidar.exclude_body)

    def lidar_multiray() -> None:
        multiray.scan(data, 0.0)

    turn = [0.0]

    def base_step() -> None:  # the unwrapped env: physics + RGB/depth, no weather
        turn[0] += 0.05
        base.step(np.array([0.0, 0.0, 0.0, turn[0]], np.float32))

    fig = alternate({"env": step, "bare": bare_render, "per_geom": step_per_geom, "base": base_step},
                    4 * args.seconds, args.rounds)
    lid = alternate({"sweep": lidar_sweep, "lidar": lidar_only, "multiray": lidar_multiray},
                    2 * args.seconds, args.rounds)
    per_geom.close()
    bare.close()

    # 256 px: RGB + depth + segmentation in two passes, on the merged world
    cam256 = CameraRenderer(model, 256, base.camera.camera_id)  # type: ignore[attr-defined]
    r256 = alternate({"rgbd": lambda: cam256.render(data), "rgbds": lambda: cam256.render(data, segmentation=True)},
                     args.seconds, args.rounds)
    cam256.close()
    rates = physics_rates(model, data, base._scene.drone, min(0.5, args.seconds))  # type: ignore[attr-defined]
    physics = fig["base"]
    env.close()

    results = {
        **{f"env_steps_per_s_culled_{n}": cull[n]["culled"] for n in cull},
        **{f"env_steps_per_s_unculled_{n}": cull[n]["unculled"] for n in cull},
        **{f"env_steps_per_s_v0_{n}": cull[n]["v0"] for n in cull},
        **{f"env_step_culled_vs_unculled_{n}": cull[n]["culled"] / cull[n]["unculled"] for n in cull},
        **{f"env_step_culled_vs_v0_{n}": cull[n]["culled"] / cull[n]["v0"] for n in cull},
        "culled_frames_identical": identical,
        "culled_frames_compared": sum(n for _, n in same),
        **{f"frame_ms_64_{k}": v for k, v in parts.items()},
        **{f"flight_frame_ms_64_{k}": v for k, v in flight.items()},
        "env_steps_per_s_128": fig["env"],
        "bare_render_fps_128": fig["bare"],
        "env_step_vs_bare_render": fig["env"] / fig["bare"],
        "per_geom_env_steps_per_s_128": fig["per_geom"],
        "merged_vs_per_geom": fig["env"] / fig["per_geom"],
        "lidar_sweeps_per_s": lid["sweep"],
        "lidar_only_sweeps_per_s": lid["lidar"],
        "lidar_points_per_sweep": n_points[0],
        "lidar_mj_multiray_sweeps_per_s": lid["multiray"],
        "rgb_depth_fps_256": r256["rgbd"],
        "rgb_depth_seg_fps_256": r256["rgbds"],
        "base_env_steps_per_s_128_no_weather": physics,
        "env_rss_mb": rss_one_env,
        "env_rss_mb_after_8_new_worlds": rss_after_worlds,
        "physics_control_steps_per_s_200hz": rates[200][0],
        "physics_control_steps_per_s_500hz": rates[500][0],
        "velocity_error_at_1s_200hz": rates[200][1],
        "velocity_error_at_1s_500hz": rates[500][1],
        "geoms_merged": n_geom[0],
        "geoms_per_geom": n_geom[1],
    }
    rows = [
        *((f"env.step {n} px, {DEFAULT_ENV_IDS[args.world]} culled / unculled / -v0 whole-map",
           f"{c['culled']:.1f} / {c['unculled']:.1f} / {c['v0']:.1f} steps/s") for n, c in cull.items()),
        *((f"  culled / unculled at {n} px", f"{c['culled'] / c['unculled']:.2f} (target >= 2.5); "
           f"culled / -v0 {c['culled'] / c['v0']:.2f}") for n, c in cull.items()),
        ("culled frames bit-identical (RGB, depth, seg; 32/64/128 px, both worlds)",
         f"{identical:.3f} of {results['culled_frames_compared']} states (target 1.0)"),
        ("one 64 px frame, random states: culled / unculled",
         f"{parts['culled']:.2f} / {parts['unculled']:.2f} ms ({parts['unculled'] / parts['culled']:.2f}x)"),
        ("  the culled frame with the drone's own parts drawn", f"{parts['drone_drawn']:.2f} ms"),
        ("  without the world's visuals / also without the sky", f"{parts['no_world']:.2f} / {parts['no_sky_no_world']:.2f} ms"),
        ("  tiles beyond 40 / 25 m left out too (what LOD wins at most)",
         f"{parts['near_40m']:.2f} / {parts['near_25m']:.2f} ms"),
        ("one 64 px frame, flight views (static task, facing the target): culled / unculled",
         f"{flight['culled']:.2f} / {flight['unculled']:.2f} ms ({flight['unculled'] / flight['culled']:.2f}x)"),
        ("  without the world's visuals; tiles beyond 40 / 25 m left out too",
         f"{flight['no_world']:.2f}; {flight['near_40m']:.2f} / {flight['near_25m']:.2f} ms"),
        ("env.step 128 px (physics + RGB/depth + " + args.weather + ")", f"{results['env_steps_per_s_128']:.1f} steps/s"),
        ("bare MuJoCo render 128 px RGB (mujoco.Renderer), same world", f"{results['bare_render_fps_128']:.1f} fps"),
        ("  env.step / bare render", f"{results['env_step_vs_bare_render']:.2f} (target >= 0.6)"),
        (f"env.step, one geom per object ({n_geom[1]} vs {n_geom[0]} geoms)", f"{results['per_geom_env_steps_per_s_128']:.1f} steps/s"),
        ("  merged / per-geom", f"{results['merged_vs_per_geom']:.2f} (target >= 2)"),
        ("lidar 16x360 + VoxelMap.insert", f"{results['lidar_sweeps_per_s']:.1f} sweeps/s (target >= 50)"),
        ("  lidar alone", f"{results['lidar_only_sweeps_per_s']:.1f} sweeps/s, {n_points[0]} points"),
        ("  lidar alone through mj_multiRay", f"{results['lidar_mj_multiray_sweeps_per_s']:.1f} sweeps/s"),
        ("256 px RGB + depth", f"{results['rgb_depth_fps_256']:.1f} fps"),
        ("256 px RGB + depth + segmentation", f"{results['rgb_depth_seg_fps_256']:.1f} fps"),
        ("base env.step 128 px, no weather wrapper", f"{physics:.1f} steps/s"),
        *((f"controller + physics at {hz} Hz (no render)", f"{r:.0f} control steps/s, |v - 1 m/s| at 1 s = {e:.3f} m/s")
          for hz, (r, e) in rates.items()),
        ("process RSS with one env", f"{rss_one_env:.0f} MB (target < 500)"),
        ("  after resets into 8 new worlds", f"{rss_after_worlds:.0f} MB"),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"sim throughput, world {args.world} seed {args.seed}")
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    if args.json:
        print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in results.items()}))


if __name__ == "__main__":
    main()
