"""Simulator throughput: env.step against a bare MuJoCo render of the same world, merged vs per-geom
visuals, the lidar sweep + voxel-map insert, render at 256 px, and the memory of one env.

    python benchmarks/sim_throughput.py [--seed 0] [--seconds 2] [--weather Fog-v0] [--json]

Every figure is measured in this run; the ratios compare measurements taken alternately (rounds of
each, median of the rounds), so a busy machine slows both sides alike. With ``--json`` the output
ends with one JSON line holding the figures by name.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from dataclasses import replace

import gymnasium as gym
import numpy as np

import causalnav  # noqa: F401  (headless GL before mujoco)
from causalnav.sim.camera import CameraRenderer

TARGETS = {"env_step_vs_bare_render": 0.6, "merged_vs_per_geom": 2.0, "lidar_sweeps_per_s": 50.0, "env_rss_mb": 500.0}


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
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    import mujoco  # after causalnav, which selects the headless GL backend

    env_id = {"forest": "causalnav/Forest-v0", "neighborhood": "causalnav/Neighborhood-v0"}[args.world]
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
    rates = physics_rates(model, data, base._scene.drone, 0.5)  # type: ignore[attr-defined]
    physics = fig["base"]
    env.close()

    results = {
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
