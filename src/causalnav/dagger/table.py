"""Success per DAgger round, beside the baselines: ``dagger.md``, ``dagger.csv``, ``dagger.png``.

Read back from what ``evaluate`` wrote under a DAgger folder (``baselines/`` and
``round-<k>/eval/``) and the rounds' ``summary.json``; every rate carries its 95% Wilson
interval and its n.
"""

from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from causalnav.errors import DataError
from causalnav.evaluation.folders import SETTINGS_FILE, read_records
from causalnav.evaluation.stats import SuccessRate
from causalnav.files import write_atomic

ROUND_DIR = re.compile(r"^round-(\d+)$")


@dataclass(frozen=True)
class Row(SuccessRate):
    """One row: a round (``round`` >= 0) or a baseline (``round`` None) in one cell."""

    name: str
    round: int | None
    cell: str
    successes: int
    n: int
    reasons: dict[str, int]
    beta: float | None = None
    labelled: int | None = None

    def text(self) -> str:
        return f"{self.rate_text()} (n={self.n})"


def _cells(folder: Path) -> list[tuple[dict[str, Any], dict[int, dict[str, Any]]]]:
    """(settings, records) of every cell folder under an evaluation folder."""
    return [(json.loads(p.read_text()), read_records(p.parent))
            for p in sorted(folder.rglob(SETTINGS_FILE)) if "flights" not in p.parts]


def _row(name: str, round_: int | None, settings: dict[str, Any], records: dict[int, dict[str, Any]],
         summary: dict[str, Any] | None = None) -> Row:
    reasons: dict[str, int] = {}
    for rec in records.values():
        reasons[str(rec["reason"])] = reasons.get(str(rec["reason"]), 0) + 1
    return Row(name=name, round=round_, cell=str(settings["cell"]),
               successes=sum(bool(r["success"]) for r in records.values()), n=len(records),
               reasons=reasons, beta=None if summary is None else summary.get("beta"),
               labelled=None if summary is None else summary.get("labelled"))


def dagger_rows(out: str | Path) -> list[Row]:
    """Every round's and baseline's row of the DAgger folder ``out`` (``DataError`` when it
    holds no evaluation yet)."""
    out = Path(out)
    rows: list[Row] = []
    rounds = sorted((int(m.group(1)), p) for p in out.iterdir() if p.is_dir() and (m := ROUND_DIR.match(p.name)))
    labelled = 0
    for k, folder in rounds:
        summary_path = folder / "summary.json"
        summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
        if summary is not None:
            labelled += int(summary.get("labelled", 0))
            summary = {**summary, "labelled": labelled}
        for settings, records in _cells(folder / "eval"):
            name = "start (round 0)" if k == 0 else f"DAgger round {k}"
            rows.append(_row(name, k, settings, records, summary))
    for settings, records in _cells(out / "baselines"):
        rows.append(_row(str(settings["pilot"]), None, settings, records))
    if not rows:
        raise DataError(f"{out} holds no DAgger evaluation yet: run `causalnav dagger` into it first")
    return rows


def markdown(rows: list[Row]) -> str:
    cells = sorted({r.cell for r in rows})
    lines = ["| pilot | beta | labelled records of the rounds (cum.) | " + " | ".join(cells) + " |",
             "|---" * (3 + len(cells)) + "|"]
    names = list(dict.fromkeys(r.name for r in rows))
    for name in names:
        mine = {r.cell: r for r in rows if r.name == name}
        first = next(iter(mine.values()))
        beta = "" if first.beta is None else f"{first.beta:.3g}"
        labelled = "" if first.labelled is None else str(first.labelled)
        lines.append(f"| {name} | {beta} | {labelled} | "
                     + " | ".join(mine[c].text() if c in mine else "" for c in cells) + " |")
    return "\n".join(lines) + "\n"


def figure(rows: list[Row], path: Path) -> Path:
    """Success per round (points with Wilson intervals) per cell, the baselines as bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted({r.cell for r in rows})
    fig, axes = plt.subplots(1, len(cells), figsize=(5 * len(cells), 3.6), squeeze=False)
    for ax, cell in zip(axes[0], cells, strict=True):
        mine = sorted((r for r in rows if r.cell == cell and r.round is not None), key=lambda r: r.round or 0)
        xs = [r.round for r in mine]
        ys = [100 * r.rate for r in mine]
        # clamped: at 0 or n successes the Wilson bound equals the rate up to rounding
        err = [[max(0.0, 100 * (r.rate - r.interval[0])) for r in mine],
               [max(0.0, 100 * (r.interval[1] - r.rate)) for r in mine]]
        ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label="learner", color="C0", zorder=3)
        for i, base in enumerate(r for r in rows if r.cell == cell and r.round is None):
            lo, hi = base.interval
            color = f"C{i + 1}"
            ax.axhline(100 * base.rate, color=color, linestyle="--", linewidth=1, label=base.name)
            ax.axhspan(100 * lo, 100 * hi, color=color, alpha=0.12)
        ax.set_title(cell)
        ax.set_xlabel("DAgger round (0: the run it started from)")
        ax.set_ylabel("success, % (95% Wilson)")
        ax.set_ylim(-5, 105)
        ax.set_xticks(xs)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_dagger_table(out: str | Path) -> tuple[Path, Path, Path]:
    """Write ``dagger.md``, ``dagger.csv`` and ``dagger.png`` into ``out``; return their paths."""
    out = Path(out)
    rows = dagger_rows(out)
    md = write_atomic(out / "dagger.md", markdown(rows))
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=["pilot", "round", "beta", "labelled", "cell", "successes", "n",
                                             "rate", "low", "high", "reasons"])
    writer.writeheader()
    for r in rows:
        lo, hi = r.interval
        writer.writerow({"pilot": r.name, "round": "" if r.round is None else r.round,
                         "beta": "" if r.beta is None else r.beta,
                         "labelled": "" if r.labelled is None else r.labelled, "cell": r.cell,
                         "successes": r.successes, "n": r.n, "rate": r.rate, "low": lo, "high": hi,
                         "reasons": json.dumps(r.reasons, sort_keys=True)})
    table = write_atomic(out / "dagger.csv", buf.getvalue())
    return md, table, figure(rows, out / "dagger.png")
