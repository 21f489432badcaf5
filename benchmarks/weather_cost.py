"""Cost of each registered weather on one frame, as a ratio against a plain copy of the frame.

    python benchmarks/weather_cost.py [--size 256] [--repeats 30] [--json]

The frame is synthetic but shaped like a camera frame: textured ground below the horizon with
the depth of a flat ground seen from 1.5 m, and sky (infinite depth) above. Timings are the
median over ``--repeats`` calls after a warm-up, each call with a fresh frame stream. With
``--json`` the output ends with one JSON line: ``copy_ms``, and per weather ``<name>_ms`` and
``<name>_vs_copy`` (the id in snake case without version, e.g. ``heavy_rain_ms``).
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


def median_ms(fn: Callable[[int], object], repeats: int) -> float:
    """Median wall time of ``fn(i)`` in milliseconds, after two warm-up calls."""
    fn(0)
    fn(1)
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def short_name(weather_id: str) -> str:
    """JSON key stem of a weather id: ``"HeavyRain-v0"`` -> ``"heavy_rain"``."""
    stem = weather_id.rsplit("-v", 1)[0]
    return re.sub(r"(?<!^)(?=[A-Z])", "_", stem).lower()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256, help="square frame size in pixels")
    parser.add_argument("--repeats", type=int, default=30, help="timed calls per weather")
    parser.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    args = parser.parse_args()

    rgb, depth = synthetic_frame(args.size)
    copy_ms = median_ms(lambda _: rgb.copy(), args.repeats * 10)
    figures: dict[str, float] = {"size": args.size, "copy_ms": round(copy_ms, 5)}
    print(f"weather cost per {args.size}x{args.size} frame (median of {args.repeats})")
    print(f"{'weather':<16}{'ms':>9}{'frames/s':>10}{'x copy':>10}")
    print(f"{'copy (baseline)':<16}{copy_ms:>9.3f}{1e3 / copy_ms:>10.0f}{1.0:>10.1f}")
    for name in WEATHER_NAMES:
        weather = make_weather(name)
        ms = median_ms(lambda i, w=weather: w.apply(rgb, depth, frame_rng(0, i)), args.repeats)
        key = short_name(name)
        figures[f"{key}_ms"] = round(ms, 4)
        figures[f"{key}_vs_copy"] = round(ms / copy_ms, 1)
        print(f"{name:<16}{ms:>9.3f}{1e3 / ms:>10.0f}{ms / copy_ms:>10.1f}")
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
