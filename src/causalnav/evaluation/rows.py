"""Ablation rows: evaluation folders of the same pilots flown on the same starts, one folder per
recipe (e.g. ``target``, ``avoid``, ``avoid+dagger``), compared row against row.

``causalnav table rows NAME=EVALS ...`` prints, for the rows in their order, why each row's
flights failed (the records' ``reason``: collision, timeout, ...) and every row's models paired
on the same starts against the row before it and against the first row, per cell and pooled
(:mod:`causalnav.evaluation.paired`). The ablation scripts (``scripts/ablation_*.sh``) end with it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from causalnav.errors import ConfigError
from causalnav.evaluation.paired import Pooled, compare_cell
from causalnav.evaluation.table import ClosedLoopTable, build_closed_loop_table
from causalnav.pilots import BASELINES


def parse_rows(specs: Sequence[str]) -> dict[str, Path]:
    """``["target=evals-a", "avoid=evals-b"]`` -> {name: folder}, in order; an error names a spec
    without ``=``, a name given twice, or a folder that does not exist."""
    rows: dict[str, Path] = {}
    for spec in specs:
        name, sep, folder = spec.partition("=")
        if not sep or not name or not folder:
            raise ConfigError(f"row {spec!r}: give each row as NAME=EVALS (e.g. target=ablation/eval-target)")
        if name in rows:
            raise ConfigError(f"row {name!r} is given twice; give each row one name")
        if not Path(folder).is_dir():
            raise ConfigError(f"row {name!r}: no evaluation folder at {folder}")
        rows[name] = Path(folder)
    if len(rows) < 2:
        raise ConfigError("give at least two rows (NAME=EVALS NAME=EVALS ...) to compare")
    return rows


@dataclass(frozen=True)
class Rows:
    """The closed-loop tables of the rows, in order, and the models compared across them."""

    tables: dict[str, ClosedLoopTable]
    models: tuple[str, ...]

    def pairs(self) -> list[tuple[str, str]]:
        """Every row against the row before it, then (from the third row on) against the first."""
        names = list(self.tables)
        found = [(names[i], names[i - 1]) for i in range(1, len(names))]
        return found + [(names[i], names[0]) for i in range(2, len(names))]

    def comparisons(self) -> list[Pooled]:
        """Per pair of rows and model: the cells both flew, paired on their starts, and pooled."""
        out = []
        for a, b in self.pairs():
            for model in self.models:
                cells = []
                for (protocol, world, cell, pilot), ea in sorted(self.tables[a].entries.items()):
                    eb = self.tables[b].entries.get((protocol, world, cell, pilot))
                    if pilot == model and eb is not None and ea.records and eb.records:
                        cells.append(compare_cell(f"{protocol}/{world}/{cell}", f"{model} {a}", ea.records,
                                                  f"{model} {b}", eb.records))
                if cells:
                    out.append(Pooled(f"{model} {a}", f"{model} {b}", tuple(cells)))
        return out

    def failures(self) -> list[tuple[str, str, str, int, dict[str, int]]]:
        """(row, pilot, cell, n, {reason: flights}) for the models in every row and the baselines
        in the first (the same flights in every row of an ablation)."""
        first = next(iter(self.tables))
        out = []
        for row, table in self.tables.items():
            for (_protocol, _world, cell, pilot), entry in sorted(table.entries.items()):
                if pilot not in self.models and (row != first or pilot not in BASELINES):
                    continue
                reasons = Counter(str(r.get("reason")) for r in entry.records)
                out.append((row, pilot, cell, entry.n, dict(sorted(reasons.items()))))
        return out

    def markdown(self) -> str:
        lines = ["## Failures per row (the records' reason; `ok` is a success)", "",
                 "| Row | Pilot | Cell | n | Reasons |", "|---|---|---|---|---|"]
        for row, pilot, cell, n, reasons in self.failures():
            lines.append(f"| {row} | {pilot} | {cell} | {n} | {', '.join(f'{k} {v}' for k, v in reasons.items())} |")
        lines += ["", "## Rows paired on the same starts (first row minus second, points)", ""]
        for pooled in self.comparisons():
            lines.append(f"- {pooled.a} - {pooled.b.split(' ', 1)[1]}: {pooled.text()}")
            lines += [f"  - {c.where}: {c.text()}" for c in pooled.cells]
        return "\n".join(lines) + "\n"


def build_rows(rows: Mapping[str, Path], models: Sequence[str] = ()) -> Rows:
    """The rows' tables; ``models`` default to every non-baseline pilot that some row flew."""
    tables = {name: build_closed_loop_table(folder) for name, folder in rows.items()}
    flown = {pilot for t in tables.values() for (_, _, _, pilot) in t.entries}
    if models:
        missing = [m for m in models if m not in flown]
        if missing:
            raise ConfigError(f"no row flew {', '.join(missing)}; the rows flew {', '.join(sorted(flown))}")
    else:
        models = sorted(flown - set(BASELINES))
    return Rows(tables, tuple(models))
