"""Closed-loop flight speed: a network flying the env against the env stepped alone.

    python benchmarks/closed_loop.py            # table
    python benchmarks/closed_loop.py --json     # table, then one JSON line with the figures
    python benchmarks/closed_loop.py --quick    # fewer steps and episodes
    python benchmarks/closed_loop.py --steps 5 --repeats 1 --trials 2 --eval-rounds 1 --size 32 --json  # tiny

Figures:
- ``closed_loop_steps_per_s``: one process, 64 px (``--size``), fog, an ``ncp`` policy (the
  paper's sizes, untrained weights: the speed does not depend on them) choosing every action
  through the rollout loop's pilot (frame -> policy step -> action -> env.step) on the default
  world (``causalnav/Forest-v1``: tiled visuals, culled per frame);
- ``env_steps_per_s``: ``env.step`` alone with a constant action on the same env, world, start
  and weather, in the same run; ``closed_loop_vs_env_step`` is their ratio;
- ``unculled_env_steps_per_s``: the baseline of the culling, ``env.step`` alone on the same
  world with ``cull=False``; ``closed_loop_vs_unculled_env`` = the policy flying the culled env
  against it (target >= 2.2);
- ``episodes_per_min_2w``: a whole ``evaluate`` of the same policy on static fog with 2 worker
  processes (worlds built, trials flown, records written), and ``episodes_per_min_1w`` (this
  process); their ratio ``evaluate_2w_vs_1w_cold`` counts the start of the 2 workers (spawn,
  imports, first world: seconds) against a warm process;
- ``evaluate_2w_vs_1w`` (goal >= 1.6): the same evaluation on started workers
  (``episodes_per_min_{1w,2w}_warm``), 1 and 2 workers alternately over ``--eval-rounds`` rounds
  on the same new seeds (every world built once on each side), as a pipeline stage runs them
  (one pool for the stage: :func:`causalnav.parallel.worker_pool`); ``records_identical_1w_2w``:
  the policy's records of those rounds are the same with 1 and 2 workers;
- ``cpu_share_2_vs_1``: the CPU work 2 worker processes get over 1 process in the same time, right
  after (pure-Python spinning): the ceiling of ``evaluate_2w_vs_1w`` on this machine now. Near 1
  on a machine shared with other sessions (Linux autogroup scheduling gives a session one share
  however many processes it has); 2 on an idle one.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import causalnav  # noqa: F401  (headless GL before mujoco)

SIZE, WEATHER = 64, "Fog-v0"
ENV_ID = "causalnav/Forest-v1"


def flight_spec(size: int = SIZE) -> Any:
    from causalnav.models import FlightSpec

    return FlightSpec(speed=2.0, yaw="target", yaw_rate=1.0, control_rate_hz=20.0, task="static",
                      world="forest", image_size=size)


def steps_per_s(steps: int, repeats: int, size: int = SIZE, model: str = "ncp") -> dict[str, float]:
    """Median steps/s of the policy loop, the bare env loop and the bare unculled env loop,
    interleaved."""
    import gymnasium as gym
    import torch

    from causalnav.models import build_model
    from causalnav.pilots import PolicyPilot

    torch.set_num_threads(1)
    torch.manual_seed(0)
    pilot = PolicyPilot(build_model(model, size), flight_spec(size), "paper", name=model)
    envs = [gym.make(ENV_ID, image_size=size, weather=WEATHER, task="static", max_episode_steps=10**6, cull=c)
            for c in (True, False)]
    env, unculled = envs
    obs, info = env.reset(seed=3)
    unculled.reset(seed=3)
    start = {k: v.copy() for k, v in env.unwrapped.sim_state().items()}
    hover = np.array([0.0, 0.0, 0.0, info["yaw"]], dtype=np.float32)
    loops, bare, plain = [], [], []

    def restart(e: Any) -> None:
        e.unwrapped.restore_sim_state(start)
        e.unwrapped.collided = False

    def bare_rate(e: Any) -> float:
        restart(e)
        t0 = time.perf_counter()
        for _ in range(steps):
            e.step(hover)
        return steps / (time.perf_counter() - t0)

    try:
        for _ in range(repeats):
            restart(env)
            pilot.reset(env.unwrapped, obs, info)
            o, i = obs, info
            t0 = time.perf_counter()
            for _ in range(steps):
                o, _, term, trunc, i = env.step(pilot.act(o, i))
                if term or trunc:  # a collision: start over from the same state
                    restart(env)
            loops.append(steps / (time.perf_counter() - t0))
            bare.append(bare_rate(env))
            plain.append(bare_rate(unculled))
    finally:
        for e in envs:
            e.close()
    return {"closed_loop_steps_per_s": float(np.median(loops)), "env_steps_per_s": float(np.median(bare)),
            "unculled_env_steps_per_s": float(np.median(plain))}


def episodes_per_min(run: Path, trials: int, workers: int, out: Path, seed: int = 0) -> float:
    from causalnav.evaluation import EvalConfig, evaluate

    t0 = time.perf_counter()
    evaluate(EvalConfig(pilots=(str(run),), cells=("static-fog",), trials=trials, workers=workers,
                        out=out, progress=False, time_limit_s=30.0, seed=seed))
    return 60.0 * trials / (time.perf_counter() - t0)


def spin(seconds: float) -> int:
    """Pure-Python work done in ``seconds`` of wall time (a CPU-share probe)."""
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(10_000):
            n += 1
    return n


def cpu_share_2_vs_1(seconds: float = 2.0) -> float:
    """Work of 2 worker processes (started as evaluation starts them) over the work of this one
    process in the same wall time: 2 on an idle 2-core machine. Under Linux's autogroup
    scheduling the processes of one session share one CPU share, so on a machine busy with other
    sessions it is near 1, and no number of workers can make evaluation faster."""
    from causalnav.parallel import run_jobs, worker_pool

    with worker_pool(2):
        list(run_jobs(spin, [0.1, 0.1], workers=2))  # started
        one = spin(seconds)
        two = sum(run_jobs(spin, [seconds, seconds], workers=2))
    return two / one


def warm_episodes_per_min(run: Path, trials: int, rounds: int, out: Path) -> dict[str, float]:
    """Episodes/min of 1 and 2 workers on started workers (2 worker processes held open by
    ``worker_pool`` and warmed up on other seeds; 1 worker = this process, warmed up too),
    alternately, round after round, each round both on the same new seeds (so every world is
    built once on each side). Medians over the rounds."""
    import statistics

    from causalnav.evaluation import read_records
    from causalnav.evaluation.folders import RECORDS_FILE
    from causalnav.parallel import worker_pool

    def records(folder: Path) -> list[dict[int, dict[str, Any]]]:
        return [read_records(f.parent) for f in sorted(folder.rglob(RECORDS_FILE))]

    one, two, same = [], [], True
    with worker_pool(2):
        episodes_per_min(run, 2, 1, out / "warm-1w", seed=10_000)
        episodes_per_min(run, 2, 2, out / "warm-2w", seed=10_001)
        for r in range(rounds):
            one.append(episodes_per_min(run, trials, 1, out / f"1w-{r}", seed=1000 * (r + 1)))
            two.append(episodes_per_min(run, trials, 2, out / f"2w-{r}", seed=1000 * (r + 1)))
            same = same and records(out / f"1w-{r}") == records(out / f"2w-{r}") != []
    return {"episodes_per_min_1w_warm": statistics.median(one), "episodes_per_min_2w_warm": statistics.median(two),
            "records_identical_1w_2w": same}


def save_untrained_run(root: Path, size: int = SIZE) -> Path:
    """A run folder holding an untrained ncp (the checkpoint format of causalnav train)."""
    import torch

    from causalnav.models import build_model
    from causalnav.models.run import CKPT_KEY

    torch.manual_seed(0)
    policy = build_model("ncp", size)
    run = root / "static-forest" / "ncp" / "seed0"
    run.mkdir(parents=True)
    spec = flight_spec(size)
    meta = {"model": "ncp", "image_size": size, "model_config": policy.config.to_dict(),
            "train_config": {"seed": 0},
            "dataset": {"task": "static", "world": "forest", "speed": spec.speed, "yaw": spec.yaw,
                        "yaw_rate": spec.yaw_rate, "control_rate_hz": spec.control_rate_hz}}
    state = {f"policy.{k}": v for k, v in policy.state_dict().items()}
    torch.save({"state_dict": state, CKPT_KEY: meta}, run / "best.ckpt")
    return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    parser.add_argument("--quick", action="store_true", help="fewer steps and episodes")
    parser.add_argument("--size", type=int, default=SIZE, help="image size, px")
    parser.add_argument("--steps", type=int, default=None, help="steps per timed loop (300; --quick 100)")
    parser.add_argument("--repeats", type=int, default=None, help="interleaved repeats (5; --quick 2)")
    parser.add_argument("--trials", type=int, default=None, help="evaluate trials per run (6; --quick 2)")
    parser.add_argument("--eval-rounds", type=int, default=2, help="alternating 1w/2w rounds on started workers")
    args = parser.parse_args(argv)
    steps, repeats, trials = (100, 2, 2) if args.quick else (300, 5, 6)
    steps, repeats, trials = (d if v is None else v for v, d in ((args.steps, steps), (args.repeats, repeats),
                                                               (args.trials, trials)))
    if min(steps, repeats, trials, args.eval_rounds) < 1:
        parser.error(f"--steps {steps} --repeats {repeats} --trials {trials}: give at least 1 each")
    figures: dict[str, Any] = {"image_size": args.size, "weather": WEATHER, "policy": "ncp", "env_id": ENV_ID}
    figures.update(steps_per_s(steps, repeats, args.size))
    figures["closed_loop_vs_env_step"] = figures["closed_loop_steps_per_s"] / figures["env_steps_per_s"]
    figures["closed_loop_vs_unculled_env"] = figures["closed_loop_steps_per_s"] / figures["unculled_env_steps_per_s"]
    with tempfile.TemporaryDirectory() as tmp:
        run = save_untrained_run(Path(tmp) / "runs", args.size)
        figures["episodes_per_min_1w"] = episodes_per_min(run, trials, 1, Path(tmp) / "e1")
        figures["episodes_per_min_2w"] = episodes_per_min(run, trials, 2, Path(tmp) / "e2")
        figures.update(warm_episodes_per_min(run, trials, args.eval_rounds, Path(tmp) / "warm"))
    figures["cpu_share_2_vs_1"] = cpu_share_2_vs_1()
    figures["evaluate_2w_vs_1w_cold"] = figures["episodes_per_min_2w"] / figures["episodes_per_min_1w"]
    figures["evaluate_2w_vs_1w"] = figures["episodes_per_min_2w_warm"] / figures["episodes_per_min_1w_warm"]
    print(f"Closed loop at {args.size}x{args.size}, {WEATHER}, {ENV_ID}, ncp policy, 1 torch thread")
    print(f"  {'env.step alone, unculled env (baseline)':<44}{figures['unculled_env_steps_per_s']:>8.1f} steps/s  1.00x")
    print(f"  {'env.step alone, culled env':<44}{figures['env_steps_per_s']:>8.1f} steps/s"
          f"  {figures['env_steps_per_s'] / figures['unculled_env_steps_per_s']:.2f}x")
    print(f"  {'policy flying the culled env':<44}{figures['closed_loop_steps_per_s']:>8.1f} steps/s"
          f"  {figures['closed_loop_vs_unculled_env']:.2f}x (target >= 2.2); "
          f"{figures['closed_loop_vs_env_step']:.2f}x its own env.step")
    print(f"  evaluate static-fog, {trials} trials: {figures['episodes_per_min_1w']:.1f} episodes/min with 1 "
          f"worker, {figures['episodes_per_min_2w']:.1f} with 2 "
          f"({figures['evaluate_2w_vs_1w_cold']:.2f}x; the 2 workers start in the timing, 1 worker is this "
          "process)")
    print(f"  the same on started workers, {args.eval_rounds} alternating rounds: "
          f"{figures['episodes_per_min_1w_warm']:.1f} episodes/min with 1 worker, "
          f"{figures['episodes_per_min_2w_warm']:.1f} with 2 ({figures['evaluate_2w_vs_1w']:.2f}x, goal >= 1.6)")
    print(f"  CPU work of 2 worker processes over 1 process right now: {figures['cpu_share_2_vs_1']:.2f}x "
          "(2 on an idle 2-core machine; near 1 when other sessions keep the cores busy)")
    if args.json:
        print(json.dumps({k: float(f"{v:.6g}") if isinstance(v, float) else v for k, v in figures.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
