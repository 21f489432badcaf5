"""Validation tables like the paper's Tables 1-3: best validation loss per model x task x world.

Reads every ``summary.json`` under a runs folder (written by :func:`causalnav.training.train`),
groups them by (task, world, model), and gives mean +- std over seeds next to the paper's
numbers. One table per task; rows are models, columns are worlds.
"""

from __future__ import annotations

import csv
import json
import math
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from causalnav.errors import DataError

SUMMARY_FILE = "summary.json"

#: Paper Tables 1-3 (cosine loss, n=5): task -> world -> model -> (mean, std).
PAPER_VALIDATION: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "static": {
        "forest": {"lstm": (-0.823, 0.006), "odernn": (-0.815, 0.043),
                   "ctgru": (-0.855, 0.001), "ncp": (-0.859, 0.035)},
        "neighborhood": {"lstm": (-0.838, 0.019), "odernn": (-0.855, 0.019),
                         "ctgru": (-0.877, 0.002), "ncp": (-0.855, 0.008)},
    },
    "chase": {
        "forest": {"lstm": (-0.943, 0.028), "odernn": (-0.967, 0.009),
                   "ctgru": (-0.958, 0.017), "ncp": (-0.936, 0.022)},
        "neighborhood": {"lstm": (-0.947, 0.008), "odernn": (-0.953, 0.011),
                         "ctgru": (-0.979, 0.003), "ncp": (-0.975, 0.012)},
    },
    "hiking": {
        "forest": {"lstm": (-0.273, 0.388), "odernn": (-0.896, 0.026),
                   "ctgru": (-0.359, 0.073), "ncp": (-0.676, 0.192)},
        "neighborhood": {"lstm": (-0.781, 0.030), "odernn": (-0.710, 0.003),
                         "ctgru": (-0.725, 0.086), "ncp": (-0.711, 0.013)},
    },
}
PAPER_MODELS = ("lstm", "odernn", "ctgru", "ncp")
PAPER_WORLDS = ("forest", "neighborhood")
TASK_ORDER = ("static", "occlusion", "chase", "hiking")
MODEL_ORDER = ("cnn", "lstm", "odernn", "ctgru", "ncp", "cfc", "wired-cfc")

MODEL_TITLES = {"cnn": "CNN", "lstm": "LSTM", "odernn": "ODE-RNN", "ctgru": "CT-GRU",
                "ncp": "NCP", "cfc": "CfC", "wired-cfc": "Wired CfC"}
WORLD_TITLES = {"forest": "RedWood Forest", "neighborhood": "Neighborhood"}
TASK_TITLES = {
    "static": "Table 1 - short-term navigation (static target)",
    "occlusion": "Static target with occlusion",
    "chase": "Table 2 - chasing objects",
    "hiking": "Table 3 - hiking",
}

CSV_COLUMNS = ("task", "world", "model", "n_seeds", "seeds", "mean", "std",
               "paper_mean", "paper_std", "unfinished", "datasets")


@dataclass(frozen=True)
class Cell:
    """Our result for one (task, world, model): best validation losses over seeds."""

    task: str
    world: str
    model: str
    seeds: tuple[int, ...]
    losses: tuple[float, ...]
    unfinished: int = 0
    datasets: tuple[str, ...] = ()

    @property
    def mean(self) -> float:
        return statistics.fmean(self.losses)

    @property
    def std(self) -> float:
        """Sample standard deviation over seeds (0 for one seed)."""
        return statistics.stdev(self.losses) if len(self.losses) > 1 else 0.0

    @property
    def paper(self) -> tuple[float, float] | None:
        return PAPER_VALIDATION.get(self.task, {}).get(self.world, {}).get(self.model)


@dataclass
class ValidationTable:
    """All cells found under a runs folder, with the layout of the paper's tables."""

    cells: dict[tuple[str, str, str], Cell] = field(default_factory=dict)

    def tasks(self) -> list[str]:
        return _ordered({t for t, _, _ in self.cells}, TASK_ORDER)

    def worlds(self, task: str) -> list[str]:
        found = {w for t, w, _ in self.cells if t == task}
        if task in PAPER_VALIDATION:
            found |= set(PAPER_WORLDS)
        return _ordered(found, PAPER_WORLDS)

    def models(self, task: str) -> list[str]:
        found = {m for t, _, m in self.cells if t == task}
        if task in PAPER_VALIDATION:
            found |= set(PAPER_MODELS)
        return _ordered(found, MODEL_ORDER)

    def grid(self, task: str) -> tuple[list[str], list[list[str]]]:
        """Header and rows of one task's table: model, then (ours, paper) per world."""
        header = ["Model"]
        for world in self.worlds(task):
            title = WORLD_TITLES.get(world, world)
            header += [f"{title} (ours)", f"{title} (paper)"]
        rows = []
        for model in self.models(task):
            row = [MODEL_TITLES.get(model, model)]
            for world in self.worlds(task):
                cell = self.cells.get((task, world, model))
                row.append(_format_ours(cell))
                paper = PAPER_VALIDATION.get(task, {}).get(world, {}).get(model)
                row.append("-" if paper is None else f"{paper[0]:.3f} ± {paper[1]:.3f}")
            rows.append(row)
        return header, rows

    def markdown(self) -> str:
        """The tables as Markdown, one section per task."""
        lines = ["# Validation loss (cosine similarity, smaller is better)", "",
                 "Best validation loss per run, mean ± std over seeds (n = seeds); the paper's "
                 "Tables 1-3 beside ours (n=5).", ""]
        for task in self.tasks():
            header, rows = self.grid(task)
            lines += [f"## {TASK_TITLES.get(task, task)}", ""]
            lines.append("| " + " | ".join(header) + " |")
            lines.append("|" + "|".join(["---"] + [":---:"] * (len(header) - 1)) + "|")
            lines += ["| " + " | ".join(row) + " |" for row in rows]
            lines.append("")
        unfinished = sum(c.unfinished for c in self.cells.values())
        if unfinished:
            lines.append(f"{unfinished} run(s) had not finished all their epochs.")
            lines.append("")
        return "\n".join(lines)

    def csv_rows(self) -> list[dict[str, Any]]:
        """One row per (task, world, model) with runs, columns :data:`CSV_COLUMNS`."""
        rows = []
        for task in self.tasks():
            for world in self.worlds(task):
                for model in self.models(task):
                    cell = self.cells.get((task, world, model))
                    if cell is None:
                        continue
                    paper = cell.paper
                    rows.append({
                        "task": task, "world": world, "model": model,
                        "n_seeds": len(cell.losses),
                        "seeds": " ".join(str(s) for s in cell.seeds),
                        "mean": f"{cell.mean:.6f}", "std": f"{cell.std:.6f}",
                        "paper_mean": "" if paper is None else paper[0],
                        "paper_std": "" if paper is None else paper[1],
                        "unfinished": cell.unfinished,
                        "datasets": " ".join(cell.datasets),
                    })
        return rows

    def write(self, out_dir: str | Path) -> tuple[Path, Path]:
        """Write ``validation.md`` and ``validation.csv`` into ``out_dir``; return their paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        md_path, csv_path = out / "validation.md", out / "validation.csv"
        md_path.write_text(self.markdown())
        with csv_path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
            writer.writeheader()
            writer.writerows(self.csv_rows())
        return md_path, csv_path

    def rich_tables(self) -> list[Any]:
        """``rich.table.Table`` objects, one per task, for printing."""
        from rich.table import Table

        tables = []
        for task in self.tasks():
            header, rows = self.grid(task)
            table = Table(title=TASK_TITLES.get(task, task))
            for i, name in enumerate(header):
                table.add_column(name, justify="left" if i == 0 else "center")
            for row in rows:
                table.add_row(*row)
            tables.append(table)
        return tables


def _format_ours(cell: Cell | None) -> str:
    if cell is None:
        return "-"
    if len(cell.losses) == 1:
        return f"{cell.mean:.3f} (n=1)"
    return f"{cell.mean:.3f} ± {cell.std:.3f} (n={len(cell.losses)})"


def _ordered(items: Iterable[str], order: Sequence[str]) -> list[str]:
    items = set(items)
    known = [x for x in order if x in items]
    return known + sorted(items - set(order))


def read_summaries(runs_dir: str | Path) -> list[dict[str, Any]]:
    """Every run summary under ``runs_dir`` (searched recursively), each with its ``run_dir``."""
    root = Path(runs_dir)
    if not root.is_dir():
        raise DataError(f"runs folder {str(root)!r} does not exist; give the --out of causalnav train")
    summaries = []
    for path in sorted(root.rglob(SUMMARY_FILE)):
        try:
            summary = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise DataError(f"run summary {str(path)!r} cannot be read ({err}); delete it or "
                            "rerun that training") from err
        missing = [k for k in ("task", "world", "model", "seed", "best_val_loss") if k not in summary]
        if missing:
            raise DataError(f"run summary {str(path)!r} lacks {missing}; it was not written by "
                            "causalnav train")
        summary["run_dir"] = str(path.parent)
        summaries.append(summary)
    return summaries


def build_validation_table(runs_dir: str | Path) -> ValidationTable:
    """Collect the runs under ``runs_dir`` into a :class:`ValidationTable`.

    Runs whose best validation loss is missing or not finite (no epoch finished) are skipped.
    Raises ``DataError`` when the folder holds no usable run.
    """
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for s in read_summaries(runs_dir):
        loss = s["best_val_loss"]
        if loss is None or not math.isfinite(float(loss)):
            continue
        groups.setdefault((str(s["task"]), str(s["world"]), str(s["model"])), []).append(s)
    if not groups:
        raise DataError(f"no finished training run under {str(runs_dir)!r} (no summary.json with a "
                        "best validation loss); run causalnav train --out there first")
    table = ValidationTable()
    for key, runs in groups.items():
        runs.sort(key=lambda s: int(s["seed"]))
        table.cells[key] = Cell(
            task=key[0], world=key[1], model=key[2],
            seeds=tuple(int(s["seed"]) for s in runs),
            losses=tuple(float(s["best_val_loss"]) for s in runs),
            unfinished=sum(1 for s in runs if not s.get("finished", True)),
            datasets=tuple(sorted({str(s.get("dataset_id", "")) for s in runs} - {""})),
        )
    return table
