"""Collection throughput and expert success: records/s with 1 and 2 workers, bytes per record.

For each image size, the same dataset (same seed, same slots) is collected with 1 worker (the
baseline) and with 2 workers; the table shows records/s and the 2-worker speed-up as a ratio
against the 1-worker run of the same size in this run, and checks the two datasets are equal.
Expert success = slots kept / attempts flown (every attempt before the kept one failed); the
flight success leaves out attempts whose task could not even be placed (``no-target``, ...).

    python benchmarks/collect_throughput.py                 # 128 and 256 px, 4 episodes
    python benchmarks/collect_throughput.py --episodes 8 --sizes 64 128 --json

With ``--json`` the last line is one JSON object: ``expert_success_static_clear`` (a fraction),
``records_per_s_1w``, ``records_per_s_2w``, ``bytes_per_record`` (at the first size), the same
figures per size (``records_per_s_1w_256``, ``speedup_2w_256``, ...), ``expert_attempts``,
``expert_failures`` (reason -> count) and ``expert_flight_success``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import causalnav  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from causalnav.data.collect import CollectConfig, collect
from causalnav.data.info import dataset_summary
from causalnav.data.reader import open_dataset

#: Abort reasons of ``fly_expert_episode`` that mean the task could not be set up (no flight).
PLACEMENT_FAILURES = ("no-target", "no-occluded-target", "no-path", "no-blazes")


def _run(task: str, world: str, weather: str, episodes: int, seed: int, size: int,
         workers: int, out: Path) -> dict[str, Any]:
    start = time.perf_counter()
    collect(CollectConfig(task=task, world=world, weather=weather, episodes=episodes, seed=seed,
                          image_size=size, workers=workers, out=out, progress=False))
    seconds = time.perf_counter() - start
    s = dataset_summary(out, labels=False)
    return {"size": size, "workers": workers, "seconds": seconds, "records": s["records"],
            "attempts": s["attempts"], "episodes": s["episodes"], "failures": s["failures"],
            "records_per_s": s["records"] / seconds, "bytes_per_record": s["bytes_per_record"],
            "image_bytes_per_record": s["image_bytes_per_record"],
            "checksums": [e.checksum for e in open_dataset(out).entries]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="static")
    parser.add_argument("--world", default="forest")
    parser.add_argument("--weather", default="clear")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256])
    parser.add_argument("--success-episodes", type=int, default=0,
                        help="also fly this many slots at 16 px (2 workers) for the success rate")
    parser.add_argument("--json", action="store_true", help="end with one JSON line")
    args = parser.parse_args()

    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes:
            for workers in (1, 2):
                out = Path(tmp) / f"{size}-{workers}w"
                rows.append(_run(args.task, args.world, args.weather, args.episodes, args.seed,
                                 size, workers, out))

        # every run fills the same slots with the same attempts: success from one of them
        kept, attempts = rows[0]["episodes"], rows[0]["attempts"]
        failures = Counter(rows[0]["failures"])
        if args.success_episodes > 0:
            extra = _run(args.task, args.world, args.weather, args.success_episodes,
                         args.seed + 1, 16, 2, Path(tmp) / "success")
            kept, attempts = kept + extra["episodes"], attempts + extra["attempts"]
            failures.update(extra["failures"])
    success = kept / attempts
    # attempts whose task found no target/route to place never took off
    placed = attempts - sum(n for r, n in failures.items() if r in PLACEMENT_FAILURES)
    flight_success = kept / placed if placed else None
    print(f"collection: task={args.task} world={args.world} weather={args.weather} "
          f"episodes={args.episodes} seed={args.seed}")
    print(f"expert success: {kept} kept / {attempts} attempted = {100 * success:.1f}%; failed: "
          + (", ".join(f"{r} x{n}" for r, n in failures.most_common()) or "none"))
    if flight_success is not None:
        print(f"flight success (placement failures left out): {kept} / {placed} "
              f"= {100 * flight_success:.1f}%")
    header = (f"{'size':>5} {'workers':>7} {'records':>7} {'seconds':>8} {'records/s':>9} "
              f"{'ratio vs 1w':>11} {'bytes/record':>12} {'image B/rec':>11} {'raw image B':>11} "
              f"{'same data':>9}")
    print(header)
    figures: dict[str, Any] = {"expert_success_static_clear" if args.task == "static"
                               and args.weather == "clear" else f"expert_success_{args.task}":
                               success, "expert_attempts": attempts,
                               "expert_failures": dict(failures),
                               "expert_flight_success": flight_success}
    for row in rows:
        base = next(r for r in rows if r["size"] == row["size"] and r["workers"] == 1)
        ratio = row["records_per_s"] / base["records_per_s"]
        same = row["checksums"] == base["checksums"]
        raw = row["size"] * row["size"] * 3
        print(f"{row['size']:>5} {row['workers']:>7} {row['records']:>7} {row['seconds']:>8.1f} "
              f"{row['records_per_s']:>9.1f} {ratio:>11.2f} {row['bytes_per_record']:>12,.0f} "
              f"{row['image_bytes_per_record']:>11,.0f} {raw:>11,} {'yes' if same else 'NO':>9}")
        suffix = f"_{row['size']}"
        figures[f"records_per_s_{row['workers']}w{suffix}"] = row["records_per_s"]
        figures[f"bytes_per_record{suffix}"] = row["bytes_per_record"]
        if row["workers"] == 2:
            figures[f"speedup_2w{suffix}"] = ratio
            figures[f"same_dataset{suffix}"] = same
    first = args.sizes[0]
    figures["records_per_s_1w"] = figures[f"records_per_s_1w_{first}"]
    figures["records_per_s_2w"] = figures[f"records_per_s_2w_{first}"]
    figures["bytes_per_record"] = figures[f"bytes_per_record_{first}"]
    figures["image_size"] = first
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
