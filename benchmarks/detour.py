"""Detour: does `static-detour` demand vision where `static` does not? Baselines on both tasks.

For each world and seed ``seed0 .. seed0+n-1`` the same start (the seed fixes the world and the
drone's start) is flown on the plain ``static`` task (the baseline) and on ``static-detour``
by three pilots through :func:`causalnav.tasks.rollout`: ``straight`` (blind, straight at the
target's true position), the ``expert`` (the ceiling) and ``forward`` under the ``free``
protocol (what a network that ignores its image does). Envs are made as
``gymnasium.make(env_id, image_size=..., task=..., max_episode_steps=1200)`` (the expert's 60 s
timeout). A start whose placement fails (``outcome.steps == 0``, a reason in
``PLACEMENT_FAILURES``) is not flown; success rates are over the placed starts, with 95% Wilson
intervals. The detour task meets its aim when ``straight`` fails at least half of its starts
and the expert succeeds in at least 85%.

``--json`` ends with one JSON line: ``<task>_placement_rate_<world>``,
``<task>_{straight,expert,forward}_success_<world>`` (``<task>`` = ``static`` or ``detour``),
their ``_n`` (placed starts) and ``_ci`` (Wilson interval), the pooled ``..._all`` figures, and
``straight_success_ratio_<world>`` (detour over static: the baseline).

    python benchmarks/detour.py                 # 20 seeds per world (~8 min on 2 cores)
    python benchmarks/detour.py --quick --json  # 4 seeds per world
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

TASKS = {"static": "static", "detour": "static-detour"}
PILOTS = ("straight", "expert", "forward")
MAX_STEPS = 1200  # 60 s at 20 Hz: the expert's timeout

_ENVS: dict[tuple[str, str, int], Any] = {}


def _env(world: str, task: str, image_size: int) -> Any:
    """One env per (world, task, image size) and worker process (reused across seeds)."""
    key = (world, task, image_size)
    if key not in _ENVS:
        import gymnasium as gym

        _ENVS[key] = gym.make(ENV_IDS[world], image_size=image_size, task=TASKS[task],
                              max_episode_steps=MAX_STEPS)
    return _ENVS[key]


def fly(job: tuple[str, int, int]) -> list[tuple[str, str, int, str, str, int, float]]:
    """Both tasks, every pilot, one start: rows (task, world, seed, pilot, reason, steps, s)."""
    import causalnav  # noqa: F401  (headless rendering before mujoco loads)
    from causalnav.expert import ExpertPilot
    from causalnav.pilots import ForwardPilot, StraightPilot
    from causalnav.tasks import rollout
    from causalnav.tasks.rollout import PLACEMENT_FAILURES

    world, seed, image_size = job
    rows = []
    for task in TASKS:
        env = _env(world, task, image_size)
        for name in PILOTS:
            pilot = {"straight": StraightPilot, "expert": ExpertPilot,
                     "forward": lambda: ForwardPilot("free", 2.0)}[name]()
            t0 = time.perf_counter()
            out = rollout(env, pilot, seed=seed)
            rows.append((task, world, seed, name, out.reason, out.steps, time.perf_counter() - t0))
            if out.steps == 0:
                if out.reason not in PLACEMENT_FAILURES:
                    raise RuntimeError(f"{task} {world} seed {seed}: ended before the first step "
                                       f"with {out.reason!r}, which is no placement failure")
                rows[-1] = (task, world, seed, "placement", out.reason, 0, rows[-1][6])
                break  # the placement is the same for every pilot
    return rows


def main() -> None:
    from causalnav.evaluation.stats import wilson_interval

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="starts per world")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--worlds", nargs="+", default=sorted(ENV_IDS), choices=sorted(ENV_IDS))
    parser.add_argument("--image-size", type=int, default=32)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="4 seeds per world")
    parser.add_argument("--json", action="store_true", help="end with one JSON line of the figures")
    args = parser.parse_args()
    n_seeds = 4 if args.quick else args.seeds
    if n_seeds < 1:
        parser.error(f"--seeds {n_seeds}: give at least 1")

    jobs = [(w, args.seed + k, args.image_size) for k in range(n_seeds) for w in args.worlds]
    t0 = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            rows = [r for chunk in pool.map(fly, jobs) for r in chunk]
    else:
        rows = [r for job in jobs for r in fly(job)]
    wall = time.perf_counter() - t0

    figures: dict[str, Any] = {"seeds_per_world": n_seeds, "first_seed": args.seed,
                               "image_size": args.image_size, "max_episode_steps": MAX_STEPS,
                               "wall_s": round(wall, 1)}

    def rate(k: int, n: int) -> str:
        lo, hi = wilson_interval(k, n)
        return f"{k:>3}/{n:<3} {k / max(n, 1):>4.0%} [{lo:.2f}, {hi:.2f}]"

    def record(key: str, k: int, n: int) -> None:
        lo, hi = wilson_interval(k, n)
        figures[key] = round(k / n, 4) if n else None
        figures[f"{key}_n"] = n
        figures[f"{key}_ci"] = [round(lo, 4), round(hi, 4)]

    print(f"detour benchmark: {n_seeds} seeds per world from {args.seed}, {args.image_size}px, "
          f"{MAX_STEPS} steps max, {wall:.0f} s; success over placed starts [95% Wilson]")
    for world in [*args.worlds, "all"]:
        print(f"\n{world}")
        print(f"{'task':<15} {'placed':<25} {'straight':<25} {'expert':<25} {'forward':<25}")
        for task in TASKS:
            cell = [r for r in rows if r[0] == task and (world == "all" or r[1] == world)]
            starts = {(r[1], r[2]) for r in cell}
            failed = Counter(r[4] for r in cell if r[3] == "placement")
            placed = len(starts) - sum(failed.values())
            record(f"{task}_placement_rate_{world}", placed, len(starts))
            line = f"{TASKS[task]:<15} {rate(placed, len(starts)):<25} "
            for pilot in PILOTS:
                flown = [r for r in cell if r[3] == pilot]
                ok = sum(r[4] == "ok" for r in flown)
                record(f"{task}_{pilot}_success_{world}", ok, len(flown))
                figures[f"{task}_{pilot}_reasons_{world}"] = dict(Counter(r[4] for r in flown))
                line += f"{rate(ok, len(flown)):<25} "
            print(line.rstrip())
            if failed:
                print(f"{'':<15} placement failures: "
                      + ", ".join(f"{k} {v}" for k, v in failed.most_common()))
        s, d = figures[f"static_straight_success_{world}"], figures[f"detour_straight_success_{world}"]
        e = figures[f"detour_expert_success_{world}"]
        if s and d is not None:
            figures[f"straight_success_ratio_{world}"] = round(d / s, 4)
            print(f"straight success, detour / static: {d / s:.2f}")
        if d is not None and e is not None:
            met = d <= 0.5 and e >= 0.85
            print(f"aim (straight fails >= 50%, expert succeeds >= 85% on static-detour): "
                  f"{'met' if met else 'NOT met'}")
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
