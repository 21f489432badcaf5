"""Saliency benchmark: VisualBackProp against one forward pass of the same ``ncp`` policy.

    python benchmarks/saliency.py               # table
    python benchmarks/saliency.py --json        # table, then one JSON line with the figures
    python benchmarks/saliency.py --quick       # fewer repeats (CI smoke run)

Baseline: ``policy.step(frames)`` from the zero state under ``torch.no_grad()`` (conv head,
feature projection and one LTC step), on the same frames, in the same run. Also shown: the conv
head's forward alone and integrated gradients (Captum, ``--ig-steps`` points per frame). All
timings are medians of repeats after a warm-up, measured round-robin, with
``torch.set_num_threads(--threads)`` (default 1).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable

import torch

import causalnav  # noqa: F401  (sets MUJOCO_GL before anything imports mujoco)
from causalnav.analysis import integrated_gradients, visual_backprop
from causalnav.models import build_model


def timed_many(
    fns: dict[str, Callable[[], object]], repeats: int, warmup: int = 2, budget_s: float = 30.0
) -> dict[str, float]:
    """Median wall seconds of each function, measured round-robin (>= 3 repeats, then up to
    ``repeats`` within ``budget_s``)."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    start = time.perf_counter()
    for r in range(repeats):
        if r >= 3 and time.perf_counter() - start > budget_s:
            break
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(v) for name, v in times.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--batch", type=int, default=16, help="frames per call (default 16)")
    parser.add_argument("--ig-steps", type=int, default=32, help="integrated-gradients steps")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    repeats = 5 if args.quick else 30
    size, batch = args.image_size, args.batch

    torch.manual_seed(0)
    policy = build_model("ncp", size).eval()
    frames = torch.rand(batch, 3, size, size)
    one = frames[:1]

    def forward(x: torch.Tensor) -> Callable[[], object]:
        def go() -> object:
            with torch.no_grad():
                return policy.step(x)

        return go

    def conv(x: torch.Tensor) -> Callable[[], object]:
        def go() -> object:
            with torch.no_grad():
                return policy.conv(x)

        return go

    rows = timed_many(
        {
            "step": forward(frames), "conv": conv(frames),
            "vbp": lambda: visual_backprop(policy, frames),
            "step1": forward(one), "conv1": conv(one),
            "vbp1": lambda: visual_backprop(policy, one),
        },
        repeats,
    )  # fmt: skip
    ig_frames = frames[:2]
    ig = timed_many(
        {"ig": lambda: integrated_gradients(policy, ig_frames, steps=args.ig_steps)},
        max(3, repeats // 5),
        warmup=1,
    )["ig"]

    per = {k: 1e3 * v / (batch if not k.endswith("1") else 1) for k, v in rows.items()}
    ig_ms = 1e3 * ig / len(ig_frames)
    figures: dict[str, float | int | str] = {
        "threads": args.threads,
        "image_size": size,
        "batch": batch,
        "model": "ncp",
        "baseline": "policy.step from the zero state, no grad",
        f"visual_backprop_ms_per_frame_{size}": per["vbp"],
        f"forward_ms_per_frame_{size}": per["step"],
        f"conv_head_ms_per_frame_{size}": per["conv"],
        "visual_backprop_over_forward": per["vbp"] / per["step"],
        "visual_backprop_over_conv_head": per["vbp"] / per["conv"],
        f"visual_backprop_ms_single_frame_{size}": per["vbp1"],
        f"forward_ms_single_frame_{size}": per["step1"],
        "visual_backprop_over_forward_single_frame": per["vbp1"] / per["step1"],
        f"integrated_gradients_ms_per_frame_{size}": ig_ms,
        "integrated_gradients_steps": args.ig_steps,
        "integrated_gradients_over_forward": ig_ms / per["step"],
    }

    print(f"Saliency of an ncp policy on {size}x{size} frames, {args.threads} thread(s), "
          f"medians; baseline: policy.step from the zero state (no grad)")  # fmt: skip
    print(f"  {'':<44}{'ms/frame':>10}{'x forward':>11}")
    table = [
        (f"forward, batch {batch} (baseline)", per["step"], per["step"]),
        (f"conv head forward, batch {batch}", per["conv"], per["step"]),
        (f"visual_backprop, batch {batch}", per["vbp"], per["step"]),
        ("forward, 1 frame (baseline)", per["step1"], per["step1"]),
        ("conv head forward, 1 frame", per["conv1"], per["step1"]),
        ("visual_backprop, 1 frame", per["vbp1"], per["step1"]),
        (f"integrated_gradients, {args.ig_steps} steps, batch 2", ig_ms, per["step"]),
    ]
    for label, value, base in table:
        print(f"  {label:<44}{value:>10.3f}{value / base:>10.1f}x")
    if args.json:
        print(json.dumps({k: float(f"{v:.6g}") if isinstance(v, float) else v for k, v in figures.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
