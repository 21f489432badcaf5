"""Compare two dataset, run or evaluation folders array by array and setting by setting.

    python scripts/compare_datasets.py A B [--ignore code_version] [--ignore pilot]
    python scripts/compare_datasets.py --kind run RUN_A RUN_B --ignore code_version
    python scripts/compare_datasets.py --kind eval EVALS_A EVALS_B --ignore code_version --ignore run

``dataset``: every episode's arrays must be equal (dtype, shape, bytes), every episode attribute
and manifest entry equal, and the manifest config equal. ``run``: the weights of ``best.ckpt``
and ``last.ckpt`` equal tensor by tensor, ``summary.json`` and ``metrics.csv`` equal (timings and
paths aside: see ``RUN_VOLATILE``). ``eval``: the same cell folders on both sides, each with
equal ``settings.json``, equal per-trial records (``episodes.jsonl``, ``episodes.csv``), equal
videos (bytes) and, where flown, equal ``flights/`` datasets. Keys named by ``--ignore`` are
skipped at any depth. Prints each difference; exits 1 when there is one.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np


def diff(a: Any, b: Any, path: str, ignore: set[str], out: list[str]) -> None:
    """Append ``path: a != b`` lines for every difference of two JSON-like values."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if key in ignore:
                continue
            if key not in a or key not in b:
                out.append(f"{path}.{key}: only in {'B' if key not in a else 'A'}")
            else:
                diff(a[key], b[key], f"{path}.{key}", ignore, out)
    elif a != b:
        out.append(f"{path}: {a!r} != {b!r}")


def compare(root_a: str, root_b: str, ignore: set[str]) -> list[str]:
    from causalnav.data.reader import open_dataset
    from causalnav.data.schema import ARRAY_NAMES

    a, b = open_dataset(root_a, verify="full"), open_dataset(root_b, verify="full")
    out: list[str] = []
    diff(a.manifest.to_dict(), b.manifest.to_dict(), "manifest", ignore, out)
    for entry in a.entries:
        for name in ARRAY_NAMES:
            x, y = a.read(entry.slot, name), b.read(entry.slot, name)
            if x.dtype != y.dtype or x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
                out.append(f"episode {entry.name} array {name} differs")
        diff(a.attrs(entry.slot), b.attrs(entry.slot), f"episode {entry.name} attrs", ignore, out)
    return out


#: summary.json keys that differ between two runs of the same training (speed, where it read)
RUN_VOLATILE = {"windows_per_s", "dataset_path", "seconds", "epoch_seconds", "wall_s"}


def compare_runs(root_a: str, root_b: str, ignore: set[str]) -> list[str]:
    import csv
    import json

    import torch

    out: list[str] = []
    for name in ("best.ckpt", "last.ckpt"):
        a = torch.load(Path(root_a) / name, map_location="cpu", weights_only=False)["state_dict"]
        b = torch.load(Path(root_b) / name, map_location="cpu", weights_only=False)["state_dict"]
        if sorted(a) != sorted(b):
            out.append(f"{name}: parameter names differ")
        for key in sorted(set(a) & set(b)):
            if not torch.equal(a[key], b[key]):
                out.append(f"{name}: {key} differs")
    sa, sb = (json.loads((Path(r) / "summary.json").read_text()) for r in (root_a, root_b))
    diff(sa, sb, "summary", ignore | RUN_VOLATILE, out)
    ma, mb = (list(csv.DictReader((Path(r) / "metrics.csv").open())) for r in (root_a, root_b))
    volatile = {k for row in ma for k in row if "time" in k or "second" in k or k.endswith("_per_s")}
    diff({str(i): {k: v for k, v in r.items() if k not in volatile} for i, r in enumerate(ma)},
         {str(i): {k: v for k, v in r.items() if k not in volatile} for i, r in enumerate(mb)},
         "metrics.csv", ignore, out)
    return out


def compare_evals(root_a: str, root_b: str, ignore: set[str]) -> list[str]:
    import csv
    import json

    a_root, b_root = Path(root_a), Path(root_b)
    cells_a = sorted(p.parent.relative_to(a_root) for p in a_root.rglob("settings.json"))
    cells_b = sorted(p.parent.relative_to(b_root) for p in b_root.rglob("settings.json"))
    out: list[str] = []
    if cells_a != cells_b:
        out.append(f"cell folders differ: {sorted(set(map(str, cells_a)) ^ set(map(str, cells_b)))}")
    for cell in sorted(set(cells_a) & set(cells_b)):
        fa, fb = a_root / cell, b_root / cell
        diff(json.loads((fa / "settings.json").read_text()), json.loads((fb / "settings.json").read_text()),
             f"{cell}/settings.json", ignore, out)
        ra = {str(r["trial"]): r for r in map(json.loads, (fa / "episodes.jsonl").read_text().splitlines())}
        rb = {str(r["trial"]): r for r in map(json.loads, (fb / "episodes.jsonl").read_text().splitlines())}
        diff(ra, rb, f"{cell}/episodes.jsonl", ignore, out)
        if not ra:
            out.append(f"{cell}: no records")
        ca, cb = ({r["trial"]: r for r in csv.DictReader((f / "episodes.csv").open())} for f in (fa, fb))
        diff(ca, cb, f"{cell}/episodes.csv", ignore, out)
        videos = sorted(p.name for p in (fa / "videos").glob("*.mp4")) if (fa / "videos").is_dir() else []
        for name in videos:
            if (fa / "videos" / name).read_bytes() != (fb / "videos" / name).read_bytes():
                out.append(f"{cell}/videos/{name} differs")
        if (fa / "flights").is_dir() or (fb / "flights").is_dir():
            out += [f"{cell}/flights: {line}" for line in compare(str(fa / "flights"), str(fb / "flights"), ignore)]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--kind", choices=("dataset", "run", "eval"), default="dataset")
    parser.add_argument("--ignore", action="append", default=[], help="key to skip (repeatable)")
    args = parser.parse_args()
    fn = {"dataset": compare, "run": compare_runs, "eval": compare_evals}[args.kind]
    problems = fn(args.a, args.b, set(args.ignore))
    for line in problems:
        print(line)
    print(f"{args.a} vs {args.b}: {'identical' if not problems else f'{len(problems)} differences'}"
          + (f" (ignoring {sorted(args.ignore)})" if args.ignore else ""))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
