"""Validation tables like the paper's Tables 1-3, with the baselines that make them mean something.

Reads every ``summary.json`` under a runs folder (written by :func:`causalnav.training.train`) and
groups them by (task, world, model). Two views:

- the paper's layout: one table per task, models x worlds, our best validation loss (mean +- std
  over seeds) beside the paper's, and a row for the best constant direction;
- one table per task x world: for each model the best validation loss and the best checkpoint's
  loss on the held-out test split, the untrained model's loss, the difference to the best
  constant direction fitted on the training split (scored with the same loss on the same
  windows), and a verdict "beats constant?" computed from those numbers and their spread over
  seeds; then the constants' own rows and the number of windows and episodes behind each number.

A model whose loss ties or trails a constant direction has not shown that it uses its images.
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from causalnav.files import write_csv
from causalnav.training.paper_numbers import (
    MODEL_ORDER,
    MODEL_TITLES,
    PAPER_MODELS,
    PAPER_VALIDATION,
    PAPER_WORLDS,
    TASK_ORDER,
    TASK_TITLES,
    WORLD_TITLES,
)
from causalnav.training.validation_results import (
    ModelResult,
    _std,
    read_results,
    read_summaries,
    verdict,
)

__all__ = ["PAPER_VALIDATION", "ModelResult", "ValidationTable", "build_validation_table",
           "read_summaries", "verdict"]

CONSTANT_TITLE = "Best constant (fitted on train)"
STRAIGHT_TITLE = "Straight ahead (1, 0, 0)"

CSV_COLUMNS = ("task", "world", "model", "n_seeds", "seeds", "mean", "std",
               "paper_mean", "paper_std", "unfinished", "datasets",
               "test_mean", "test_std", "n_test", "untrained_mean",
               "constant_val", "constant_test", "straight_val", "straight_test",
               "delta_val_mean", "delta_val_std", "delta_test_mean", "delta_test_std",
               "beats_constant", "verdict_split", "reference",
               "val_windows", "val_episodes", "val_stride", "test_windows", "test_episodes")
#: Columns of the task x world tables (explained in the Markdown and under the console tables).
DETAIL_HEADER = ["Model", "seeds", "val", "test", "Δ val", "Δ test", "beats constant?",
                 "untrained val", "paper val"]
LEGEND = ("val: the best epoch's loss on the validation episodes (which chose the epoch); test: "
          "that checkpoint's loss on held-out episodes used neither for training nor for choosing "
          "the epoch. Δ: the model's loss minus the loss of the reference constant direction on "
          "the same windows, per seed, mean ± std; negative is better than the constant. The "
          "reference (marked) is the better on validation of two pilots that ignore the camera: "
          "the best constant fitted on the training split (the normalised sum of the training "
          "labels, the constant that maximises the mean cosine on the training windows) and "
          "straight ahead. beats constant?: yes when mean + std < 0, no (worse) when mean - "
          "std > 0, no (tie) otherwise (can't tell with 1 seed: no spread), taken on the split in "
          "brackets (test when every seed has one). A model that does not beat a constant has not shown that it uses its images.")


@dataclass
class ValidationTable:
    """All results found under a runs folder, with the layout of the paper's tables."""

    results: dict[tuple[str, str, str], ModelResult] = field(default_factory=dict)

    def tasks(self) -> list[str]:
        return _ordered({t for t, _, _ in self.results}, TASK_ORDER)

    def worlds(self, task: str) -> list[str]:
        found = {w for t, w, _ in self.results if t == task}
        if task in PAPER_VALIDATION:
            found |= set(PAPER_WORLDS)
        return _ordered(found, PAPER_WORLDS)

    def models(self, task: str) -> list[str]:
        found = {m for t, _, m in self.results if t == task}
        if task in PAPER_VALIDATION:
            found |= set(PAPER_MODELS)
        return _ordered(found, MODEL_ORDER)

    def trained(self, task: str, world: str) -> list[ModelResult]:
        """The results with runs of one task x world, in model order."""
        return [self.results[(task, world, m)] for m in self.models(task)
                if (task, world, m) in self.results]

    def groups(self) -> list[tuple[str, str]]:
        """The (task, world) pairs that have runs."""
        return [(t, w) for t in self.tasks() for w in self.worlds(t) if self.trained(t, w)]

    def constant(self, task: str, world: str, split: str,
                 which: str = "constant") -> tuple[float, float, int] | None:
        """``(mean, std, n datasets)`` of a constant's loss (``which``: ``"constant"`` or
        ``"straight"``) on ``split`` over the distinct datasets of a task x world's runs; None
        when no run recorded it."""
        values: dict[tuple[str, str], float] = {}  # (dataset id, value): one per dataset/split
        for result in self.trained(task, world):
            numbers = getattr(result, f"{which}_{split}")
            ids = result.run_datasets or ("",) * len(numbers)
            for dataset, value in zip(ids, numbers, strict=False):
                if value is not None:
                    values.setdefault((dataset, f"{value:.9f}"), value)
        if not values:
            return None
        found = list(values.values())
        return statistics.fmean(found), _std(found), len(found)

    def grid(self, task: str) -> tuple[list[str], list[list[str]]]:
        """Header and rows of one task's table in the paper's layout: model, then (ours, paper)
        per world; last rows for the two constant directions when the runs recorded them."""
        header = ["Model"]
        for world in self.worlds(task):
            title = WORLD_TITLES.get(world, world)
            header += [f"{title} (ours)", f"{title} (paper)"]
        rows = []
        for model in self.models(task):
            row = [MODEL_TITLES.get(model, model)]
            for world in self.worlds(task):
                result = self.results.get((task, world, model))
                row.append(_format_ours(result))
                paper = PAPER_VALIDATION.get(task, {}).get(world, {}).get(model)
                row.append("-" if paper is None else f"{paper[0]:.3f} ± {paper[1]:.3f}")
            rows.append(row)
        for title, which in ((CONSTANT_TITLE, "constant"), (STRAIGHT_TITLE, "straight")):
            constants = [self.constant(task, w, "val", which) for w in self.worlds(task)]
            if any(c is not None for c in constants):
                row = [title]
                for c in constants:
                    row += [_format_spread(c), "-"]
                rows.append(row)
        return header, rows

    def detail(self, task: str, world: str) -> tuple[list[str], list[list[str]]]:
        """Header and rows of one task x world: each model (val, test, Δ to the best constant,
        verdict, untrained, paper), then the two constants."""
        rows = []
        for result in self.trained(task, world):
            paper = result.paper
            split = result.verdict_split
            rows.append([
                MODEL_TITLES.get(result.model, result.model), str(len(result.losses)),
                _format_values(result.losses),
                _format_values(result.tests, len(result.losses)) if result.tests else "no test split",
                _format_values(result.deltas("val"), signed=True),
                _format_values(result.deltas("test"), signed=True),
                f"{result.beats_constant} [{split}]" if result.deltas(split) else "-",
                _format_values([u for u in result.untrained if u is not None]),
                "-" if paper is None else f"{paper[0]:.3f} ± {paper[1]:.3f}",
            ])
        refs = {r for result in self.trained(task, world) for r in result.references()} - {None}
        for title, which in ((CONSTANT_TITLE, "constant"), (STRAIGHT_TITLE, "straight")):
            val, test = self.constant(task, world, "val", which), self.constant(task, world, "test", which)
            if val is None and test is None:
                continue
            mark = (" (reference)" if refs == {which} else
                    " (reference for some runs)" if which in refs else "")
            rows.append([title + mark, "-", _format_spread(val), _format_spread(test),
                         "0" if refs == {which} else "-", "0" if refs == {which} else "-",
                         "-", "-", "-"])
        return list(DETAIL_HEADER), rows

    def sizes(self, task: str, world: str) -> str:
        """What the numbers of a task x world were measured on, in words."""
        results = self.trained(task, world)

        def seen(attr: str, noun: str = "") -> str:
            values = sorted({v for c in results for v in getattr(c, attr) if v is not None})
            text = "/".join(str(v) for v in values) if values else "?"
            return text + (f" {noun}" + ("" if values == [1] else "s") if noun else "")

        if not any(v is not None for c in results for v in c.val_windows):
            return ("val: windows not recorded, no constants and no test numbers: these runs "
                    "were written before this table; train them again (another --out) to get them")
        text = (f"val: {seen('val_windows', 'window')} (stride {seen('val_stride')}) from "
                f"{seen('val_episodes', 'episode')}")
        if any(c.tests for c in results):
            text += (f"; test: {seen('test_windows', 'window')} from "
                     f"{seen('test_episodes', 'held-out episode')}")
        if not all(c.all_tested for c in results):
            text += ("; some runs have no test number (a dataset without a test split, written "
                     "before them: re-collect, or train with --test-fraction 0.2; or a run that "
                     "has not ended)")
        return text

    def markdown(self) -> str:
        """The tables as Markdown: the paper's layout per task, then one table per task x world."""
        lines = ["# Validation loss (cosine similarity, smaller is better)", "",
                 "Best validation loss per run, mean ± std over seeds (n = seeds); the paper's "
                 "Tables 1-3 beside ours (n=5).", ""]
        for task in self.tasks():
            header, rows = self.grid(task)
            lines += [f"## {TASK_TITLES.get(task, task)}", ""]
            lines += _markdown_table(header, rows)
            lines.append("")
        lines += ["# Against the best constant direction, with a held-out test split", "",
                  LEGEND, ""]
        for task, world in self.groups():
            header, rows = self.detail(task, world)
            lines += [f"## {TASK_TITLES.get(task, task)}: {WORLD_TITLES.get(world, world)}", ""]
            lines += _markdown_table(header, rows)
            lines += ["", self.sizes(task, world) + ".", ""]
        unfinished = sum(c.unfinished for c in self.results.values())
        if unfinished:
            lines.append(f"{unfinished} run(s) had not finished all their epochs.")
            lines.append("")
        return "\n".join(lines)

    def csv_rows(self) -> list[dict[str, Any]]:
        """One row per (task, world, model) with runs, columns :data:`CSV_COLUMNS` (empty where
        a number is missing); the constants' losses are columns of every row."""
        rows = []
        for task in self.tasks():
            for world in self.worlds(task):
                for result in self.trained(task, world):
                    paper = result.paper
                    tests, dv, dt = result.tests, result.deltas("val"), result.deltas("test")
                    untrained = [u for u in result.untrained if u is not None]

                    def mean_of(split: str, which: str, t: str = task, w: str = world) -> str:
                        found = self.constant(t, w, split, which)
                        return "" if found is None else f"{found[0]:.6f}"

                    def joined(values: Iterable[int | None]) -> str:
                        return " ".join(sorted({str(v) for v in values if v is not None}))

                    rows.append({
                        "task": task, "world": world, "model": result.model,
                        "n_seeds": len(result.losses),
                        "seeds": " ".join(str(s) for s in result.seeds),
                        "mean": f"{result.mean:.6f}", "std": f"{result.std:.6f}",
                        "paper_mean": "" if paper is None else paper[0],
                        "paper_std": "" if paper is None else paper[1],
                        "unfinished": result.unfinished,
                        "datasets": " ".join(result.datasets),
                        "test_mean": f"{statistics.fmean(tests):.6f}" if tests else "",
                        "test_std": f"{_std(tests):.6f}" if tests else "",
                        "n_test": len(tests),
                        "untrained_mean": f"{statistics.fmean(untrained):.6f}" if untrained else "",
                        "constant_val": mean_of("val", "constant"),
                        "constant_test": mean_of("test", "constant"),
                        "straight_val": mean_of("val", "straight"),
                        "straight_test": mean_of("test", "straight"),
                        "delta_val_mean": f"{statistics.fmean(dv):.6f}" if dv else "",
                        "delta_val_std": f"{_std(dv):.6f}" if dv else "",
                        "delta_test_mean": f"{statistics.fmean(dt):.6f}" if dt else "",
                        "delta_test_std": f"{_std(dt):.6f}" if dt else "",
                        "beats_constant": result.beats_constant,
                        "verdict_split": result.verdict_split if result.deltas(result.verdict_split) else "",
                        "reference": " ".join(sorted({r for r in result.references() if r})),
                        "val_windows": joined(result.val_windows),
                        "val_episodes": joined(result.val_episodes),
                        "val_stride": joined(result.val_stride),
                        "test_windows": joined(result.test_windows),
                        "test_episodes": joined(result.test_episodes),
                    })
        return rows

    def write(self, out_dir: str | Path) -> tuple[Path, Path]:
        """Write ``validation.md`` and ``validation.csv`` into ``out_dir``; return their paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        md_path, csv_path = out / "validation.md", out / "validation.csv"
        md_path.write_text(self.markdown())
        return md_path, write_csv(csv_path, CSV_COLUMNS, self.csv_rows())

    def rich_tables(self) -> list[Any]:
        """``rich.table.Table`` objects for printing: the paper's layout per task, then one per
        task x world (verdicts coloured, sizes as the caption)."""
        from rich.markup import escape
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
        for task, world in self.groups():
            header, rows = self.detail(task, world)
            table = Table(title=f"{task} / {WORLD_TITLES.get(world, world)}: against the best "
                                "constant direction", caption=self.sizes(task, world))
            for i, name in enumerate(header):
                table.add_column(name, justify="left" if i == 0 else "center")
            verdict_col = header.index("beats constant?")
            for row in rows:
                styled = [escape(x) for x in row]  # "[test]" is text, not markup
                if row[verdict_col].startswith("yes"):
                    styled[verdict_col] = f"[green]{styled[verdict_col]}[/green]"
                elif row[verdict_col].startswith("no"):
                    styled[verdict_col] = f"[bold red]{styled[verdict_col]}[/bold red]"
                table.add_row(*styled, style="dim" if row[1] == "-" else None)
            tables.append(table)
        return tables


def _markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join(["---"] + [":---:"] * (len(header) - 1)) + "|"]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def _format_ours(result: ModelResult | None) -> str:
    if result is None:
        return "-"
    if len(result.losses) == 1:
        return f"{result.mean:.3f} (n=1)"
    return f"{result.mean:.3f} ± {result.std:.3f} (n={len(result.losses)})"


def _format_values(values: Sequence[float], of: int | None = None, signed: bool = False) -> str:
    """``mean ± std`` of per-seed values (``-`` when none; ``(n of N)`` when only some seeds
    have one)."""
    if not values:
        return "-"
    fmt = "+.3f" if signed else ".3f"
    text = f"{statistics.fmean(values):{fmt}}"
    if len(values) > 1:
        text += f" ± {_std(values):.3f}"
    if of is not None and len(values) != of:
        text += f" ({len(values)} of {of})"
    return text


def _format_spread(found: tuple[float, float, int] | None) -> str:
    if found is None:
        return "-"
    mean, std, n = found
    return f"{mean:.3f}" if n == 1 else f"{mean:.3f} ± {std:.3f} ({n} datasets)"


def _ordered(items: Iterable[str], order: Sequence[str]) -> list[str]:
    items = set(items)
    known = [x for x in order if x in items]
    return known + sorted(items - set(order))


def build_validation_table(runs_dir: str | Path) -> ValidationTable:
    """Collect the runs under ``runs_dir`` into a :class:`ValidationTable` (see
    :func:`~causalnav.training.validation_results.read_results`); ``DataError`` when the folder holds
    no usable run."""
    return ValidationTable(read_results(runs_dir))
