"""The out-of-distribution table (Chahine et al. 2023): family x condition, beside the baselines.

:func:`build_ood_table` reads the static-target cell folders (tasks ``static`` and
``static-far``) of one or more evaluation folders and files each under a :class:`Condition`:
the world it was flown in, its weather and the target's distance range (the task's, or
``--target-distance``, from ``settings.json``). The reference is the training distribution:
static clear in the training world (forest) at the static task's 8-24 m. Every other condition
is out of distribution in what differs from it (``neighborhood``, ``dusk``, ``25-40 m``, ...).

Rows are the trained families (runs trained on ``static`` in the reference world, seeds pooled)
and the baselines (expert, straight, forward). Each family's *drop* is its success in the
reference minus its success in the condition, in points, with Newcombe's 95% interval of that
difference (:func:`causalnav.evaluation.stats.newcombe_difference`, from the two Wilson intervals).
One table per protocol.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from causalnav.errors import DataError
from causalnav.evaluation.cells import EvalCell, weather_short_names
from causalnav.evaluation.folders import RECORDS_FILE, SETTINGS_FILE, read_records
from causalnav.evaluation.stats import SuccessRate, newcombe_difference
from causalnav.evaluation.table import PILOT_ORDER, TITLES, _markdown_table
from causalnav.files import write_csv
from causalnav.pilots import BASELINES

#: The tasks whose cells are a static target at some range.
RANGE_TASKS = ("static", "static-far")
#: The task the families were trained on.
TRAINED_TASK = "static"
CSV_COLUMNS = ("protocol", "condition", "world", "weather", "distance_low", "distance_high", "row",
               "pilots", "n", "successes", "success", "low", "high", "drop", "drop_low", "drop_high",
               "attempts")


@dataclass(frozen=True, order=True)
class Condition:
    """Where a static cell was flown: ``world``, ``weather`` (an id) and the target's distance
    ``(low, high)`` m."""

    world: str
    weather: str
    distance: tuple[float, float]

    def label(self, reference: Condition) -> str:
        """What differs from ``reference`` (``"neighborhood"``, ``"dusk"``, ``"25-40 m"``), or
        ``"in distribution"``."""
        parts = []
        if self.world != reference.world:
            parts.append(self.world)
        if self.weather != reference.weather:
            parts.append(weather_short_names().get(self.weather, self.weather))
        if self.distance != reference.distance:
            parts.append(f"{self.distance[0]:g}-{self.distance[1]:g} m")
        return ", ".join(parts) or "in distribution"


def reference_condition(world: str = "forest") -> Condition:
    """The training distribution: ``world``, clear, the static task's own range (8-24 m)."""
    from causalnav.tasks.static import StaticConfig

    lo, hi = StaticConfig().distance
    return Condition(world, "Clear-v0", (float(lo), float(hi)))


@dataclass(frozen=True)
class OodEntry(SuccessRate):
    """One row in one condition: the pooled trials of its pilots (seeds)."""

    successes: int
    n: int
    pilots: tuple[str, ...]
    partial: bool = False
    #: attempts flown for the ``n`` trials: ``attempts - n`` starts the task could not place
    attempts: int = 0

    def text(self) -> str:
        return f"{self.rate_text()} n={self.n}" + ("*" if self.partial else "")


@dataclass(frozen=True)
class Drop:
    """Success in the reference minus success in a condition (fractions), with Newcombe's 95%
    interval; positive: worse out of distribution."""

    value: float
    low: float
    high: float
    reference: OodEntry
    entry: OodEntry

    def text(self) -> str:
        def points(x: float) -> str:  # whole points, no "-0"
            return f"{round(100 * x) + 0:+d}"

        return f"{points(self.value)} [{points(self.low)}, {points(self.high)}]"


def rate_drop(reference: OodEntry, entry: OodEntry) -> Drop:
    """The drop from ``reference`` to ``entry`` with Newcombe's interval (of two independent rates)."""
    low, high = newcombe_difference(reference.rate, reference.interval, entry.rate, entry.interval)
    return Drop(reference.rate - entry.rate, low, high, reference, entry)


@dataclass
class OodTable:
    """``entries[(protocol, condition, row)]``; rows are model names or baseline names."""

    reference: Condition
    entries: dict[tuple[str, Condition, str], OodEntry] = field(default_factory=dict)

    def protocols(self) -> list[str]:
        return sorted({p for p, _, _ in self.entries})

    def conditions(self, protocol: str) -> list[Condition]:
        """The reference first, then the others: new worlds, weathers in registry order, ranges."""
        order = list(weather_short_names())
        found = {c for p, c, _ in self.entries if p == protocol} | {self.reference}
        ref = self.reference

        def kind(c: Condition) -> int:  # new scenery, then weathers, then ranges
            return 0 if c.world != ref.world else 1 if c.weather != ref.weather else 2

        return sorted(found, key=lambda c: (c != ref, kind(c), c.world,
                                            order.index(c.weather) if c.weather in order else len(order),
                                            c.distance))

    def rows(self, protocol: str) -> list[str]:
        found = {r for p, _, r in self.entries if p == protocol}
        return [r for r in PILOT_ORDER if r in found] + sorted(found - set(PILOT_ORDER))

    def families(self, protocol: str) -> list[str]:
        """The trained families of ``protocol`` (rows that are not baselines)."""
        return [r for r in self.rows(protocol) if r not in BASELINES]

    def entry(self, protocol: str, condition: Condition, row: str) -> OodEntry | None:
        return self.entries.get((protocol, condition, row))

    def drop(self, protocol: str, condition: Condition, row: str) -> Drop | None:
        """``row``'s drop from the reference to ``condition``; None where either was not flown."""
        ref, here = self.entry(protocol, self.reference, row), self.entry(protocol, condition, row)
        if ref is None or here is None or ref.n == 0 or here.n == 0:
            return None
        return rate_drop(ref, here)

    def grid(self, protocol: str) -> tuple[list[str], list[list[str]]]:
        """Header and rows: success in each condition, and below it the drop from the reference."""
        conditions = self.conditions(protocol)
        header = ["Pilot", *(f"{c.label(self.reference)}" for c in conditions)]
        body = []
        for row in self.rows(protocol):
            seeds = max((len(e.pilots) for (p, _, r), e in self.entries.items() if (p, r) == (protocol, row)),
                        default=1)
            line = [TITLES.get(row, row) + (f" ({seeds} seeds)" if row not in BASELINES and seeds > 1 else "")]
            for condition in conditions:
                entry = self.entry(protocol, condition, row)
                drop = self.drop(protocol, condition, row) if condition != self.reference else None
                text = entry.text() if entry else "-"
                line.append(text + (f"<br>drop {drop.text()}" if drop else ""))
            body.append(line)
        return header, body

    def placement(self, protocol: str) -> list[tuple[Condition, int, int]]:
        """Per condition ``(condition, failed, attempts)``: the starts the task could not place
        (every pilot meets the same starts; the row with the most attempts counts)."""
        out = []
        for condition in self.conditions(protocol):
            flown = [e for (p, c, _), e in self.entries.items() if (p, c) == (protocol, condition)]
            if flown:
                most = max(flown, key=lambda e: (e.attempts, e.n))
                out.append((condition, most.attempts - most.n, most.attempts))
        return out

    def markdown(self) -> str:
        parts = ["# Out of distribution (Chahine et al. 2023's experiment)", "", LEGEND]
        for protocol in self.protocols():
            failed = "; ".join(f"{c.label(self.reference)} {k} of {m}" for c, k, m in self.placement(protocol))
            parts += ["", f"## Protocol `{protocol}`", "", *_markdown_table(*self.grid(protocol)), "",
                      f"Starts the task could not place (retried with the next start): {failed}."]
        return "\n".join(parts) + "\n"

    def csv_rows(self) -> list[dict[str, Any]]:
        out = []
        for protocol in self.protocols():
            for condition in self.conditions(protocol):
                for row in self.rows(protocol):
                    e = self.entry(protocol, condition, row)
                    if e is None:
                        continue
                    lo, hi = e.interval
                    d = self.drop(protocol, condition, row)
                    out.append({"protocol": protocol, "condition": condition.label(self.reference),
                                "world": condition.world, "weather": condition.weather,
                                "distance_low": condition.distance[0], "distance_high": condition.distance[1],
                                "row": row, "pilots": " ".join(e.pilots), "n": e.n, "successes": e.successes,
                                "success": round(e.rate, 6), "low": round(lo, 6), "high": round(hi, 6),
                                "drop": "" if d is None else round(d.value, 6),
                                "drop_low": "" if d is None else round(d.low, 6),
                                "drop_high": "" if d is None else round(d.high, 6), "attempts": e.attempts})
        return out

    def rich_tables(self) -> list[Any]:
        from rich.table import Table

        tables = []
        for protocol in self.protocols():
            header, body = self.grid(protocol)
            table = Table(title=f"out of distribution, protocol {protocol} (reference: "
                          f"{self.reference.world}, clear, {self.reference.distance[0]:g}-"
                          f"{self.reference.distance[1]:g} m)")
            for col in header:
                table.add_column(col)
            for row in body:
                table.add_row(*(cell.replace("<br>", "\n") for cell in row))
            tables.append(table)
        return tables

    def write(self, out: Path) -> tuple[Path, Path]:
        """``ood.md`` and ``ood.csv`` in ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        md = out / "ood.md"
        md.write_text(self.markdown())
        return md, write_csv(out / "ood.csv", CSV_COLUMNS, self.csv_rows())


LEGEND = ("Static models trained in the forest in clear weather at 8-24 m, flown in new scenery, "
          "weathers and ranges. Success in percent with the 95% Wilson interval and n (seeds pooled); "
          "*drop*: success in distribution minus success here, in points, with Newcombe's 95% "
          "interval (positive: worse out of distribution; an interval that excludes 0 is a real "
          "drop). `*`: fewer trials than asked. The expert and the blind baselines fly the same in "
          "every weather (they never read the image): their drops come from the world and the range.")


def _distance(task: str, options: dict[str, Any]) -> tuple[float, float]:
    from causalnav.tasks.protocol import make_task

    made = make_task(task, options={k: tuple(v) if isinstance(v, list) else v for k, v in options.items()})
    lo, hi = made.config.distance  # type: ignore[attr-defined]
    return float(lo), float(hi)


def build_ood_table(evals: str | Path | Sequence[str | Path], world: str = "forest") -> OodTable:
    """Read the static cells under one or more evaluation folders; ``world``: the training world
    (the reference's, and the runs kept: trained on ``static`` there). ``DataError`` when no
    static cell was found."""
    roots = [Path(evals)] if isinstance(evals, str | Path) else [Path(e) for e in evals]
    for root in roots:
        if not root.is_dir():
            raise DataError(f"{root} is not an evaluation folder; run causalnav evaluate --out {root}")
    table = OodTable(reference_condition(world))
    pooled: dict[tuple[str, Condition, str], list[tuple[str, dict[int, dict[str, Any]], int]]] = defaultdict(list)
    for root in roots:
        for settings_path in sorted(root.rglob(SETTINGS_FILE)):
            folder = settings_path.parent
            s = json.loads(settings_path.read_text())
            if ("cell" not in s or "+" in s["cell"] or s.get("task") not in RANGE_TASKS
                    or not (folder / RECORDS_FILE).exists()):
                continue
            baseline = s["pilot"] in BASELINES
            if not baseline and (s.get("trained_task"), s.get("trained_world")) != (TRAINED_TASK, world):
                continue
            row = s["pilot"] if baseline else s.get("model", s["pilot"])
            distance = _distance(s["task"], s.get("task_options", {}))
            records = read_records(folder)
            # a folder filed once stands for the cells and protocols it was asked for (a blind
            # pilot's clear flight for every weather; the expert's for both protocols)
            for protocol in s.get("protocols_for") or [s["protocol"]]:
                for name in s.get("stands_for") or [s["cell"]]:
                    weather = EvalCell.parse(name).weather
                    key = (protocol, Condition(s["world"], weather, distance), row)
                    pooled[key].append((s["pilot"], records, int(s["trials"])))
    if not pooled:
        raise DataError(f"{', '.join(map(str, roots))} hold no static cell ({', '.join(RANGE_TASKS)}): "
                        "fly them with causalnav evaluate --cells ood")
    for key, parts in pooled.items():
        successes = sum(bool(r["success"]) for _, recs, _ in parts for r in recs.values())
        n = sum(len(recs) for _, recs, _ in parts)
        partial = any(len(recs) < trials for _, recs, trials in parts)
        attempts = sum(int(r.get("attempts") or 1) for _, recs, _ in parts for r in recs.values())
        table.entries[key] = OodEntry(successes, n, tuple(sorted({p for p, _, _ in parts})), partial, attempts)
    return table
