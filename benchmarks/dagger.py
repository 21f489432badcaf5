"""DAgger flight speed: the learner flying under the expert's shadow against the expert's own
collection, the same episodes, in the same run.

    python benchmarks/dagger.py            # table
    python benchmarks/dagger.py --json     # table, then one JSON line with the figures
    python benchmarks/dagger.py --quick    # fewer episodes
    python benchmarks/dagger.py --episodes 1 --image-size 32 --json   # tiny (the tests)

Figures (one process, 64 px, the default forest, the static task, ``ncp`` at the paper's sizes
with untrained weights: the speed does not depend on them):
- ``collect_records_per_s``: the expert alone recording its episodes
  (:func:`causalnav.data.record.record_expert_flight`, the flight of ``causalnav collect``);
- ``dagger_labelled_records_per_s``: a DAgger round's flight of the same seeds
  (:class:`~causalnav.expert.shadow.ShadowedFlight`: the expert plans and labels every step,
  the learner runs every step, the expert flies a share ``--beta`` of the periods), counting
  the labelled records written;
- ``dagger_vs_collect``: their ratio (target >= 0.7). Both keep the env (built once) and count
  resets, planning, rendering and recording; the learner's flights end at its crashes, so they
  are shorter and the per-episode reset weighs more in them.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from typing import Any

import numpy as np

import causalnav  # noqa: F401  (headless GL before mujoco)

SIZE, ENV_ID = 64, "causalnav/Forest-v1"


def learner(size: int) -> Any:
    import torch

    from causalnav.models import FlightSpec, build_model
    from causalnav.pilots import PolicyPilot

    torch.manual_seed(0)
    spec = FlightSpec(speed=2.0, yaw="velocity", yaw_rate=1.0, control_rate_hz=20.0, task="static",
                      world="forest", image_size=size)
    return PolicyPilot(build_model("ncp", size), spec, "free", name="ncp")


def measure(episodes: int, beta: float, size: int = SIZE) -> dict[str, float]:
    import torch

    from causalnav.data.record import record_expert_flight, record_flight
    from causalnav.expert import ExpertConfig, ShadowedFlight
    from causalnav.sim import make_env

    torch.set_num_threads(1)
    expert = ExpertConfig(yaw="velocity")
    env = make_env(ENV_ID, task="static", image_size=size, max_steps=600)
    pilot = learner(size)
    out: dict[str, float] = {}
    try:
        env.reset(seed=0)  # build the world outside the timings
        seeds = list(range(episodes))
        start, records = time.perf_counter(), 0
        for seed in seeds:
            result = record_expert_flight(env, ENV_ID, seed, expert=expert, image_size=size)
            records += result.steps
        out["collect_records_per_s"] = records / (time.perf_counter() - start)
        out["collect_records"] = records
        start, labelled, records = time.perf_counter(), 0, 0
        for seed in seeds:
            shadow = ShadowedFlight(expert, pilot, beta=beta, seed=seed)
            result = record_flight(env, ENV_ID, seed, shadow, image_size=size, keep="any")
            if result.episode is not None:
                labelled += int(result.episode["labelled"].sum())
                records += result.episode.length
        out["dagger_labelled_records_per_s"] = labelled / (time.perf_counter() - start)
        out["dagger_records"] = records
        out["dagger_labelled"] = labelled
    finally:
        env.close()
    out["dagger_vs_collect"] = out["dagger_labelled_records_per_s"] / out["collect_records_per_s"]
    return out


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--beta", type=float, default=0.5, help="the expert's share of control (round 1)")
    parser.add_argument("--quick", action="store_true", help="3 episodes")
    parser.add_argument("--image-size", type=int, default=SIZE, help=f"px (default {SIZE})")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    figures = measure(3 if args.quick else args.episodes, args.beta, args.image_size)
    print(f"CPU: {cpu_name()}, one process, {args.image_size} px, beta {args.beta}")
    for key, value in figures.items():
        print(f"  {key:32s} {value:10.2f}")
    print(f"dagger_vs_collect = {figures['dagger_vs_collect']:.2f} (target >= 0.7)")
    if args.json:
        print(json.dumps({k: round(float(v), 4) for k, v in figures.items()}))


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
