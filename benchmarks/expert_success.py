"""Expert success: the fraction of attempted episodes the expert keeps, per task and world.

Each attempt is one `fly_expert_episode(env_id, task, seed)` with seeds ``seed0 .. seed0+n-1``;
an attempt is kept when the task succeeded (no collision, no timeout, target reachable). The
table lists the kept fraction and the discard reasons; ``--json`` ends with one JSON line
holding ``expert_success_<task>_<world>`` for every cell, ``expert_success_static_clear`` (static
task, clear weather, all worlds pooled), the reason counts and the mean steps per kept episode.

    python benchmarks/expert_success.py --episodes 20 --tasks static chase --worlds forest
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from causalnav.sim.registry import DEFAULT_ENV_IDS

ENV_IDS = {w: DEFAULT_ENV_IDS[w] for w in ("forest", "neighborhood")}


def attempt(args: tuple[str, str, int, int, str]) -> tuple[str, str, int, str, int, float]:
    """One expert episode: (task, world, seed, reason, steps, seconds)."""
    import causalnav  # noqa: F401  (headless rendering before mujoco loads)
    from causalnav.data.record import fly_expert_episode

    task, world, seed, image_size, weather = args
    t0 = time.perf_counter()
    res = fly_expert_episode(ENV_IDS[world], task, seed, weather=weather, image_size=image_size)
    return task, world, seed, res.reason, res.steps, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10, help="attempts per task and world")
    parser.add_argument("--tasks", nargs="+", default=["static", "occlusion", "chase", "hiking"])
    parser.add_argument("--worlds", nargs="+", default=["forest", "neighborhood"], choices=sorted(ENV_IDS))
    parser.add_argument("--seed", type=int, default=1000, help="first episode seed")
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--weather", default="Clear-v0")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--json", action="store_true", help="end with one JSON line of the figures")
    args = parser.parse_args()

    jobs = [(t, w, args.seed + k, args.image_size, args.weather)
            for t in args.tasks for w in args.worlds for k in range(args.episodes)]
    t0 = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(attempt, jobs))
    else:
        results = [attempt(j) for j in jobs]
    wall = time.perf_counter() - t0

    figures: dict[str, Any] = {"episodes_per_cell": args.episodes, "weather": args.weather,
                               "image_size": args.image_size, "wall_s": round(wall, 1)}
    print(f"expert success, {args.episodes} attempts per cell, weather {args.weather}, "
          f"{args.image_size}px, {wall:.0f} s")
    print(f"{'task':<10} {'world':<13} {'kept':>6} {'steps/kept':>10} {'s/attempt':>9}  discard reasons")
    for task in args.tasks:
        for world in args.worlds:
            cell = [r for r in results if r[0] == task and r[1] == world]
            reasons = Counter(r[3] for r in cell)
            kept = [r for r in cell if r[3] == "ok"]
            rate = len(kept) / len(cell)
            steps = sum(r[4] for r in kept) / max(1, len(kept))
            secs = sum(r[5] for r in cell) / len(cell)
            others = ", ".join(f"{k} {v}" for k, v in reasons.most_common() if k != "ok") or "-"
            print(f"{task:<10} {world:<13} {rate:>6.0%} {steps:>10.0f} {secs:>9.1f}  {others}")
            figures[f"expert_success_{task}_{world}"] = rate
            figures[f"reasons_{task}_{world}"] = dict(reasons)
            figures[f"steps_per_kept_{task}_{world}"] = round(steps, 1)
    static = [r for r in results if r[0] == "static"]
    if static and args.weather in ("Clear-v0", "clear"):
        figures["expert_success_static_clear"] = sum(r[3] == "ok" for r in static) / len(static)
        print(f"static, clear weather, all worlds: {figures['expert_success_static_clear']:.0%} kept "
              "(target >= 90%)")
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
