"""What a preset costs, projected from per-item costs measured here (default: the paper preset).

    python benchmarks/paper_cost.py                  # table: per-item costs, then the projection
    python benchmarks/paper_cost.py --json           # ... then one JSON line with the figures
    python benchmarks/paper_cost.py --preset quick --quick
    python benchmarks/paper_cost.py --preset smoke --quick --steps 20 --repeats 1 --threads 1 --json  # tiny

Measured in this run, at the preset's image size and at 64 px (the baseline; every cost is also
printed as a ratio against its 64 px twin):
- ``expert_s_per_record``: the expert collecting static forest episodes, 1 process (sim step,
  lidar, planner, render, Zarr write), and the mean records per episode of each preset task
  (flown at 64 px: the expert's flight does not depend on the image size);
- ``closed_loop_s_per_step``: an ``ncp`` policy flying the env in fog (frame -> step -> action);
- ``train_s_per_batch_<model>``: one fwd+bwd+Adam step on 8 windows of 64 frames, CPU, with
  ``--threads`` torch threads (``benchmarks/models.py``'s step).

The projection counts the preset's work from its plan (the datasets, runs and evaluations that
``causalnav reproduce`` would make): episodes x records x expert cost; training batches per epoch
from the records (window and stride of the preset; the default split fractions of collection) plus
validation windows at a third of a training step; closed-loop trials (the weather-blind baselines
fly once per task, as ``evaluate`` does) x records per episode x step cost, taking a trial as
long as the expert's episode (failed flights end sooner: an upper bound). Sim work is divided by
the preset's workers, training by nothing: one device, CPU figures; a GPU's speed-up on training
is not measured here.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import causalnav  # noqa: F401  (headless GL before mujoco)

BASE = 64
VAL_COST = 1 / 3  # a forward pass (no grad) against a fwd+bwd+Adam step


def expert_cost(task: str, episodes: int, size: int, out: Path) -> dict[str, float]:
    from causalnav.data.collect import CollectConfig, collect
    from causalnav.data.info import dataset_summary

    t0 = time.perf_counter()
    collect(CollectConfig(task=task, world="forest", episodes=episodes, seed=7, image_size=size,
                          workers=1, out=out, progress=False))
    seconds = time.perf_counter() - t0
    s = dataset_summary(out, labels=False)
    return {"s_per_record": seconds / s["records"], "records_per_episode": s["records"] / s["episodes"],
            "attempts_per_episode": s["attempts"] / s["episodes"]}


def train_cost(model: str, size: int, repeats: int) -> float:
    from models import timed, training_step  # benchmarks/models.py

    return timed(training_step(model, size), repeats, warmup=1, budget_s=30.0)


def project(preset: Any, per: dict[str, Any], out: Path) -> dict[str, float]:
    """Seconds per stage of ``preset`` from the per-item costs ``per``."""
    from causalnav.data.collect import CollectConfig
    from causalnav.data.windows import window_starts
    from causalnav.evaluation.cells import resolve_cells
    from causalnav.evaluation.folders import flown_as
    from causalnav.reproduce.pipeline import TRAINED_ON, Plan
    from causalnav.training import TrainConfig

    plan = Plan.of(preset, out)
    d, t, e = preset.data, preset.train, preset.evaluate
    rec = per["records_per_episode"]
    splits = CollectConfig()  # the preset collects with the default split fractions
    train_share = 1.0 - splits.val_fraction - splits.test_fraction
    val_stride = TrainConfig(data=str(out), window=t.window, stride=t.stride).val_stride
    assert val_stride is not None
    collect_s = sum(d.episodes * rec[ds.task] * per["expert_s_per_record"]
                    * per["attempts_per_episode"] for ds in plan.datasets) / d.workers
    train_s = 0.0
    for run in plan.runs:
        length = round(rec[run.dataset.task])
        batches = train_share * d.episodes * len(window_starts(length, t.window, t.stride)) / t.batch_size
        val_batches = (splits.val_fraction * d.episodes * len(window_starts(length, t.window, val_stride))
                       / t.batch_size)
        train_s += t.epochs * (batches + VAL_COST * val_batches) * per["train_s_per_batch"][run.model]
    flights: set[tuple[str, ...]] = set()
    for config in plan.evaluations():
        for cell in resolve_cells(config.cells):
            for pilot in config.pilots:
                protocol, flown = flown_as(pilot, config.protocol, cell)
                flights.add((pilot, protocol, config.world, flown.name, flown.task,
                             str(config.intervention)))
    steps = 0.0
    for *_, task, _ in flights:
        task = TRAINED_ON.get(task, task)
        steps += e.trials * rec.get(task, statistics.mean(rec.values()))
    evaluate_s = steps * per["closed_loop_s_per_step"] / e.workers
    return {"collect_s": collect_s, "train_s": train_s, "evaluate_s": evaluate_s,
            "episodes": float(d.episodes * len(plan.datasets)), "runs": float(len(plan.runs)),
            "trials": float(e.trials * len(flights)), "flights": float(len(flights))}


def main(argv: list[str] | None = None) -> int:
    import torch

    from causalnav.reproduce.preset import load_preset

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    parser.add_argument("--quick", action="store_true", help="fewer episodes, steps and repeats")
    parser.add_argument("--threads", type=int, default=2, help="torch threads for training")
    parser.add_argument("--steps", type=int, default=None, help="closed-loop steps timed (300; --quick 100)")
    parser.add_argument("--repeats", type=int, default=None, help="timed training steps per model (5; --quick 3)")
    args = parser.parse_args(argv)
    preset = load_preset(args.preset)
    size = preset.data.image_size
    episodes, steps, repeats = (1, 100, 3) if args.quick else (2, 300, 5)
    steps = steps if args.steps is None else args.steps
    repeats = repeats if args.repeats is None else args.repeats
    if min(steps, repeats) < 1:
        parser.error(f"--steps {steps} --repeats {repeats}: give at least 1 each")
    from closed_loop import steps_per_s  # benchmarks/closed_loop.py

    per: dict[str, Any] = {"records_per_episode": {}, "train_s_per_batch": {}}
    ratios: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for task in preset.data.tasks:
            c = expert_cost(task, episodes, BASE, Path(tmp) / f"{task}-{BASE}")
            per["records_per_episode"][task] = c["records_per_episode"]
            if task == "static":
                base = c
        if "static" not in per["records_per_episode"]:
            base = expert_cost("static", episodes, BASE, Path(tmp) / f"static-{BASE}")
        big = expert_cost("static", episodes, size, Path(tmp) / f"static-{size}") if size != BASE else base
        per["expert_s_per_record"] = big["s_per_record"]
        per["attempts_per_episode"] = statistics.mean([big["attempts_per_episode"], base["attempts_per_episode"]])
        ratios["expert"] = big["s_per_record"] / base["s_per_record"]
        fly_big = steps_per_s(steps, 2, size)["closed_loop_steps_per_s"]
        fly_base = steps_per_s(steps, 2, BASE)["closed_loop_steps_per_s"]
        per["closed_loop_s_per_step"] = 1 / fly_big
        ratios["closed_loop"] = fly_base / fly_big
        torch.set_num_threads(args.threads)
        for model in preset.train.models:
            per["train_s_per_batch"][model] = train_cost(model, size, repeats)
            ratios[f"train_{model}"] = per["train_s_per_batch"][model] / train_cost(model, BASE, repeats)
        projection = project(preset, per, Path(tmp) / "out")

    print(f"per-item costs at {size} px (ratio against the same item at {BASE} px, this run)")
    print(f"  expert, static forest, 1 process   {per['expert_s_per_record'] * 1e3:8.1f} ms/record"
          f"   {ratios['expert']:.2f}x")
    print(f"  ncp flying, fog, 1 process          {per['closed_loop_s_per_step'] * 1e3:8.1f} ms/step"
          f"     {ratios['closed_loop']:.2f}x")
    for model, s in per["train_s_per_batch"].items():
        print(f"  train {model:<6} 8 x 64 frames, {args.threads} thr {s:8.2f} s/batch"
              f"    {ratios['train_' + model]:.2f}x")
    print("  records per expert episode: " + ", ".join(
        f"{k} {v:.0f}" for k, v in per["records_per_episode"].items()))
    hours = {k: projection[k] / 3600 for k in ("collect_s", "train_s", "evaluate_s")}
    print(f"\npreset {preset.name}: {projection['episodes']:.0f} expert episodes, {projection['runs']:.0f} runs x "
          f"{preset.train.epochs} epochs, {projection['trials']:.0f} closed-loop trials "
          f"({projection['flights']:.0f} pilot x cell flights)")
    print(f"  collect  {hours['collect_s']:8.1f} h on {preset.data.workers} sim workers")
    print(f"  train    {hours['train_s']:8.1f} h on one device at these CPU costs (a GPU's speed-up: not measured)")
    print(f"  evaluate {hours['evaluate_s']:8.1f} h on {preset.evaluate.workers} sim workers (upper bound)")
    if args.json:
        figures: dict[str, Any] = {"preset": preset.name, "image_size": size,
                                   "expert_s_per_record": per["expert_s_per_record"],
                                   "closed_loop_s_per_step": per["closed_loop_s_per_step"],
                                   **{f"train_s_per_batch_{k}": v for k, v in per["train_s_per_batch"].items()},
                                   **{f"ratio_vs_{BASE}px_{k}": v for k, v in ratios.items()},
                                   **{f"projected_{k[:-2]}_h": v for k, v in hours.items()},
                                   "episodes": projection["episodes"], "runs": projection["runs"],
                                   "trials": projection["trials"]}
        print(json.dumps({k: float(f"{v:.6g}") if isinstance(v, float) else v for k, v in figures.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
