"""Compare two dataset folders array by array and setting by setting.

    python scripts/compare_datasets.py A B [--ignore code_version] [--ignore pilot]

Every episode's arrays must be equal (dtype, shape, bytes), every episode attribute and manifest
entry equal, and the manifest config equal, except for the keys named by ``--ignore`` (matched
at any depth). Prints each difference; exits 1 when there is one.
"""

from __future__ import annotations

import argparse
import sys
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--ignore", action="append", default=[], help="key to skip (repeatable)")
    args = parser.parse_args()
    problems = compare(args.a, args.b, set(args.ignore))
    for line in problems:
        print(line)
    print(f"{args.a} vs {args.b}: {'identical' if not problems else f'{len(problems)} differences'}"
          + (f" (ignoring {sorted(args.ignore)})" if args.ignore else ""))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
