"""Cost of each registered weather on one frame, as ratios against plain passes over the frame.

    python benchmarks/weather_cost.py [--size 256] [--repeats 30] [--json]

Baselines, measured in the same run: ``copy`` (``rgb.copy()``, the named baseline) and
``float_pass`` (``rgb * 0.5`` in float32, one arithmetic pass over the frame), which moves with
the machine's load like the weathers do. The frame is synthetic but shaped like a camera
frame: textured ground below the horizon with the depth of flat ground seen from 1.5 m, and
sky (infinite depth) above. All candidates are timed round-robin (one call each per round,
each call with a fresh frame stream) so that load from other processes hits all alike;
figures are medians of this thread's CPU time over ``--repeats`` rounds after a warm-up. With ``--json`` the output
ends with one JSON line: ``copy_ms``, ``float_pass_ms`` and per weather ``<name>_ms``,
``<name>_vs_copy``, ``<name>_vs_float_pass`` (name = the id in snake case without its
version, e.g. ``heavy_rain_ms``).
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import time
from collections.abc import Callable

import numpy as np

from causalnav.weather import WEATHER_NAMES, frame_rng, make_weather


def synthetic_frame(size: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A (size, size, 3) uint8 image and its (size, size) float32 depth in metres."""
    rng = np.random.default_rng(seed)
    rows = np.arange(size, dtype=np.float32)[:, None]
    horizon = size // 2
    angle = np.arctan((rows - horizon + 0.5) / (size / 2))  # 90 degree vertical field of view
    depth = np.where(rows > horizon, 1.5 / np.maximum(np.tan(angle), 1e-3), np.inf)
    depth = np.broadcast_to(depth, (size, size)).astype(np.float32)
    texture = rng.integers(0, 60, (size, size, 1)) + np.array([60, 110, 40])
    sky = np.array([150, 190, 240]) - rows[..., None].astype(int) // 4
    rgb = np.where((rows > horizon)[..., None], texture, sky).astype(np.uint8)
    return rgb, depth


def time_round_robin(
    candidates: dict[str, Callable[[int], object]], repeats: int, inner: dict[str, int]
) -> dict[str, float]:
    """Median CPU milliseconds per call of each candidate ``fn(i)``, timed in interleaved rounds.

    CPU time of this thread (numpy runs these single-threaded), so other processes on a
    shared machine slow the wall clock but not the figures. ``inner[name]`` calls are timed
    together (for very cheap candidates) and averaged.
    """
    for fn in candidates.values():  # warm-up
        fn(0)
        fn(1)
    times: dict[str, list[float]] = {name: [] for name in candidates}
    for i in range(repeats):
        for name, fn in candidates.items():
            n = inner.get(name, 1)
            start = time.thread_time()
            for _ in range(n):
                fn(i)
            times[name].append((time.thread_time() - start) / n)
    return {name: 1e3 * statistics.median(t) for name, t in times.items()}


def short_name(weather_id: str) -> str:
    """JSON key stem of a weather id: ``"HeavyRain-v0"`` -> ``"heavy_rain"``."""
    stem = weather_id.rsplit("-v", 1)[0]
    return re.sub(r"(?<!^)(?=[A-Z])", "_", stem).lower()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256, help="square frame size in pixels")
    parser.add_argument("--repeats", type=int, default=30, help="timed rounds")
    parser.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    args = parser.parse_args()

    rgb, depth = synthetic_frame(args.size)
    half = np.float32(0.5)
    candidates: dict[str, Callable[[int], object]] = {
        "copy": lambda _: rgb.copy(),
        "float_pass": lambda _: rgb * half,
    }
    for name in WEATHER_NAMES:
        weather = make_weather(name)
        candidates[name] = lambda i, w=weather: w.apply(rgb, depth, frame_rng(0, i))
    ms = time_round_robin(candidates, args.repeats, inner={"copy": 20, "float_pass": 5})

    copy_ms, pass_ms = ms["copy"], ms["float_pass"]
    figures: dict[str, float] = {
        "size": args.size,
        "copy_ms": round(copy_ms, 5),
        "float_pass_ms": round(pass_ms, 4),
    }
    print(f"weather CPU cost per {args.size}x{args.size} frame (median of {args.repeats} rounds)")
    print(f"{'':<18}{'ms':>9}{'frames/s':>10}{'x copy':>9}{'x float pass':>14}")
    for name, value in ms.items():
        label = {"copy": "copy (baseline)", "float_pass": "float pass"}.get(name, name)
        print(
            f"{label:<18}{value:>9.3f}{1e3 / value:>10.0f}"
            f"{value / copy_ms:>9.1f}{value / pass_ms:>14.1f}"
        )
        if name in WEATHER_NAMES:
            key = short_name(name)
            figures[f"{key}_ms"] = round(value, 4)
            figures[f"{key}_vs_copy"] = round(value / copy_ms, 1)
            figures[f"{key}_vs_float_pass"] = round(value / pass_ms, 2)
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
