"""What the RPC link costs: ``causalnav/AirSim-v0`` on the stand-in against the MuJoCo env it wraps.

    python benchmarks/airsim_rpc.py            # table
    python benchmarks/airsim_rpc.py --json     # table, then one JSON line with the figures
    python benchmarks/airsim_rpc.py --quick    # fewer steps
    python benchmarks/airsim_rpc.py --steps 3 --sizes 32 --json   # tiny (the tests)

Both envs fly the same world, start and commands in the same run; the stand-in (a MuJoCo world
behind a loopback msgpack-rpc server, in this process) renders and sweeps what the MuJoCo env
does, so the ratio ``airsim_vs_mujoco`` is the price of the client, the protocol and the frame
conversions (6-7 calls per step: command, continue, paused?, collision, kinematics, images; the
lidar when read). ``ping_ms`` is one bare round trip. A real Cosys-AirSim adds Unreal's rendering.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

import causalnav  # noqa: F401  (headless GL before mujoco)


def measure(size: int, steps: int) -> dict[str, float]:
    """Steps/s (lidar read every step, as the expert does) of both envs at ``size`` px."""
    import gymnasium as gym

    from causalnav.sim.airsim.standin import StandIn, StandInConfig, standin_settings
    from causalnav.sim.env import CausalNavEnv

    kw = {"texture_size": 64}
    with StandIn(StandInConfig(world_seed=3, world_kwargs=kw, settings=standin_settings(size))) as sim:
        origin = sim.run(lambda w: w.origin.copy())
        air = gym.make("causalnav/AirSim-v0", image_size=size, address=sim.address, ground_z=0.0,
                       max_episode_steps=10**6)
        mj = CausalNavEnv("forest", image_size=size, world_kwargs=kw)
        try:
            _, info = air.reset(seed=1)
            start = info["position"]
            out: dict[str, float] = {}
            for name, env, opts in (("mujoco", mj, {"world_seed": 3, "start": start + origin, "yaw": 0.0}),
                                    ("airsim", air, {"start": start, "yaw": 0.0})):
                env.reset(seed=1, options=opts)
                t = time.perf_counter()
                for k in range(steps):
                    env.step(np.array([0.5, 0.3 * np.sin(k / 5), 0.0, 0.2 * np.sin(k / 9)], np.float32))
                    env.unwrapped.lidar_scan()
                out[f"{name}_steps_per_s"] = steps / (time.perf_counter() - t)
            client = air.unwrapped.sim
            t = time.perf_counter()
            for _ in range(200):
                client.client.ping()
            out["ping_ms"] = (time.perf_counter() - t) / 200 * 1e3
        finally:
            air.close()
            mj.close()
    out["airsim_vs_mujoco"] = out["airsim_steps_per_s"] / out["mujoco_steps_per_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="end with one JSON line of the figures")
    parser.add_argument("--quick", action="store_true", help="fewer steps (40)")
    parser.add_argument("--steps", type=int, default=None, help="steps per env and size (default 200)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[32, 128], help="image sizes, px")
    args = parser.parse_args()
    steps = args.steps if args.steps is not None else 40 if args.quick else 200
    if steps < 1:
        parser.error(f"--steps {steps}: give at least 1")
    figures: dict[str, Any] = {}
    print(f"{'image':>6} {'MuJoCo env steps/s':>19} {'AirSim-v0 steps/s':>18} {'ratio':>6} {'ping ms':>8}")
    for size in args.sizes:
        r = measure(size, steps)
        print(f"{size:>4}px {r['mujoco_steps_per_s']:>19.1f} {r['airsim_steps_per_s']:>18.1f} "
              f"{r['airsim_vs_mujoco']:>6.2f} {r['ping_ms']:>8.2f}")
        figures.update({f"{k}_{size}px": round(v, 4) for k, v in r.items()})
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
