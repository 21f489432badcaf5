"""The closed-loop table (the paper's Table 4) from an evaluation folder, with its baselines.

:func:`build_closed_loop_table` reads every cell folder under an evaluation folder (written by
:func:`causalnav.evaluation.evaluate`) and gives, per protocol and world, the success rate of
each pilot in each cell with its 95% Wilson interval and n. Trained runs are grouped by model
(their seeds' trials pooled, the number of seeds shown); the expert and the blind baselines are
rows of their own; the paper's number (n = 50) stands beside each model. A cell flown by fewer
trials than asked is marked as partial.
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from causalnav.errors import ConfigError, DataError
from causalnav.evaluation.cells import PAPER_CELLS, PAPER_N, PAPER_SUCCESS
from causalnav.evaluation.folders import RECORDS_FILE, SETTINGS_FILE, read_records
from causalnav.evaluation.stats import SuccessRate
from causalnav.files import write_csv
from causalnav.pilots import BASELINES

PILOT_ORDER = ("expert", "straight", "forward", "cnn", "lstm", "odernn", "ctgru", "ncp", "cfc", "wired-cfc")
TITLES = {"expert": "Expert (ceiling)", "straight": "Straight at target (blind)",
          "forward": "Forward (ignores image)", "cnn": "CNN", "lstm": "LSTM", "odernn": "ODE-RNN",
          "ctgru": "CT-GRU", "ncp": "NCP", "cfc": "CfC", "wired-cfc": "Wired CfC"}
#: ``cells``: the cells flown (any task); ``paper``: the paper's Table 4, its ten cells as columns.
LAYOUTS = ("cells", "paper")
CSV_COLUMNS = ("protocol", "world", "cell", "row", "pilots", "n", "successes", "success",
               "low", "high", "paper", "paper_n", "partial")


#: The finer measures beside success, by task: (record key, column title).
TASK_MEASURES = {"hiking": ("markers_reached", "markers reached per flight"),
                 "chase": ("path_fraction", "fraction of the path followed")}
#: Resamples of the bootstrap intervals (seeded: a table is the same every time it is built).
BOOTSTRAP_RESAMPLES = 2000


@dataclass(frozen=True)
class Measure:
    """The mean of a per-flight measure with its 95% bootstrap interval (percentile, seeded)."""

    mean: float
    low: float
    high: float
    n: int

    @classmethod
    def of(cls, values: list[float]) -> Measure:
        import numpy as np
        from scipy.stats import bootstrap

        x = np.asarray(values, dtype=np.float64)
        if len(x) < 2 or np.all(x == x[0]):
            return cls(float(x.mean()), float(x.min()), float(x.max()), len(x))
        ci = bootstrap((x,), np.mean, n_resamples=BOOTSTRAP_RESAMPLES, confidence_level=0.95,
                       method="percentile", rng=np.random.default_rng(0)).confidence_interval
        return cls(float(x.mean()), float(ci.low), float(ci.high), len(x))

    def text(self, percent: bool = False) -> str:
        if percent:
            return f"{100 * self.mean:.0f}% [{100 * self.low:.0f}, {100 * self.high:.0f}] n={self.n}"
        return f"{self.mean:.2f} [{self.low:.2f}, {self.high:.2f}] n={self.n}"


@dataclass(frozen=True)
class Entry(SuccessRate):
    """One pilot row in one cell: pooled trials of its pilots (seeds); ``records`` are the
    trials themselves (for the intervention measures)."""

    successes: int
    n: int
    pilots: tuple[str, ...]
    partial: bool = False
    records: tuple[dict[str, Any], ...] = ()
    #: the entry stands for a flight filed elsewhere (``"weather"``: the clear cell of a pilot
    #: that does not look; ``"protocol"``: a protocol-free pilot's records), marked ``†``
    shared: str = ""

    def intervention_text(self) -> str:
        """The intervention's own measures: re-targeting time or distractor visits."""
        applied = [r for r in self.records if r.get("intervention_s") is not None]
        if not applied:
            return "-"
        kind = applied[0].get("intervention")
        if kind == "move-target":
            times = sorted(r["retarget_s"] for r in applied if r.get("retarget_s") is not None)
            median = f"{times[len(times) // 2]:.2f} s" if times else "never"
            return f"faced the new target in {len(times)}/{len(applied)}, median {median}"
        reached = sum(bool(r.get("distractor_reached")) for r in applied)
        return f"reached the distractor in {reached}/{len(applied)}"

    def measure(self, key: str) -> Measure | None:
        """The mean of the task measure ``key`` over the trials that recorded it (``markers_reached``,
        ``path_fraction``) with its bootstrap 95% interval; None when no record has it (records
        written before it existed)."""
        values = [float(r[key]) for r in self.records if r.get(key) is not None]
        return Measure.of(values) if values else None

    def occlusion_counts(self) -> dict[str, tuple[int, int]]:
        """``kind -> (successes, flights)`` of an occlusion cell's trials: ``"started hidden"`` (the
        target behind an obstacle at the start), ``"hidden on the way"`` (removed from view in
        flight: the hide window began), ``"never hidden"`` (the flight ended first) and
        ``"unknown"`` (records written before the flags existed)."""
        out: dict[str, tuple[int, int]] = {}
        for r in self.records:
            if r.get("steps", 0) == 0:
                continue  # never placed
            if "occlusion" not in r:
                kind = "unknown"
            elif r["occlusion"] == "start-hidden":
                kind = "started hidden"
            else:
                kind = "hidden on the way" if r.get("target_hidden") else "never hidden"
            won, n = out.get(kind, (0, 0))
            out[kind] = (won + bool(r["success"]), n + 1)
        return out

    def text(self) -> str:
        star = ("*" if self.partial else "") + ("†" if self.shared == "weather" else "")
        return f"{self.rate_text()} n={self.n}{star}"


@dataclass
class ClosedLoopTable:
    """``entries[(protocol, world, cell, row)]``; rows are baseline names or model names."""

    entries: dict[tuple[str, str, str, str], Entry] = field(default_factory=dict)

    def groups(self) -> list[tuple[str, str]]:
        return sorted({(p, w) for p, w, _, _ in self.entries})

    def cells(self, protocol: str, world: str) -> list[str]:
        found = {c for p, w, c, _ in self.entries if (p, w) == (protocol, world)}
        return [c for c in PAPER_CELLS if c in found] + sorted(found - set(PAPER_CELLS))

    def rows(self, protocol: str, world: str) -> list[str]:
        found = {r for p, w, _, r in self.entries if (p, w) == (protocol, world)}
        return [r for r in PILOT_ORDER if r in found] + sorted(found - set(PILOT_ORDER))

    def paper_rows(self, protocol: str, world: str) -> list[str]:
        """The paper's five families (flown or not), any other model flown, then the baselines."""
        found = self.rows(protocol, world)
        models = [r for r in (*PAPER_SUCCESS, *found) if r not in BASELINES]
        return list(dict.fromkeys(models)) + [r for r in found if r in BASELINES]

    def grid(self, protocol: str, world: str, layout: str = "cells") -> tuple[list[str], list[list[str]]]:
        """Header and rows of one protocol x world table (``ours (paper)`` for the models).

        ``layout="cells"``: the cells flown, the pilots that flew them. ``layout="paper"``: the
        paper's Table 4, always its ten cells in its order (``-`` where we flew nothing) and
        rows for its five families beside the baselines."""
        if layout not in LAYOUTS:
            raise ConfigError(f"unknown layout {layout!r}; known: {', '.join(LAYOUTS)}")
        cells = list(PAPER_CELLS) if layout == "paper" else self.cells(protocol, world)
        header = ["Pilot", *cells]
        body = []
        for row in self.paper_rows(protocol, world) if layout == "paper" else self.rows(protocol, world):
            seeds = {len(e.pilots) for (p, w, _, r), e in self.entries.items() if (p, w, r) == (protocol, world, row)}
            many = row not in BASELINES and max(seeds, default=1) > 1
            title = TITLES.get(row, row) + (f" ({max(seeds)} seeds)" if many else "")
            line = [title]
            for cell in cells:
                entry = self.entries.get((protocol, world, cell, row))
                text = entry.text() if entry else "-"
                paper = PAPER_SUCCESS.get(row, {}).get(cell)
                line.append(text + (f" ({paper}%)" if paper is not None else ""))
            body.append(line)
        return header, body

    def measure_grid(self) -> tuple[list[str], list[list[str]]]:
        """Hiking's markers reached per flight and chase's fraction of the path followed, per
        protocol x world x cell x pilot: the mean with its bootstrap 95% interval beside success
        (cells where every pilot scores 0% can still be compared); empty rows without them."""
        header = ["Protocol", "World", "Cell", "Pilot", "Success", "Measure", "Mean [95% bootstrap]"]
        body = []
        for protocol, world in self.groups():
            for cell in self.cells(protocol, world):
                task = cell.split("-")[0]
                if task not in TASK_MEASURES or "+" in cell:
                    continue
                key, title = TASK_MEASURES[task]
                for row in self.rows(protocol, world):
                    entry = self.entries.get((protocol, world, cell, row))
                    m = entry.measure(key) if entry is not None else None
                    if entry is not None and m is not None:
                        body.append([protocol, world, cell, TITLES.get(row, row), entry.text(), title,
                                     m.text(percent=key == "path_fraction")])
        return header, body

    def occlusion_grid(self) -> tuple[list[str], list[list[str]]]:
        """What each occlusion cell tested: per pilot, the flights that started with the target
        hidden, that lost it on the way and that never had it hidden, with the success on each."""
        kinds = ("started hidden", "hidden on the way", "never hidden", "unknown")
        header = ["Protocol", "World", "Cell", "Pilot", "Success", *(f"{k}: success / flights" for k in kinds[:3])]
        body = []
        for protocol, world in self.groups():
            for cell in self.cells(protocol, world):
                if not cell.startswith("occlusion") or "+" in cell:
                    continue
                for row in self.rows(protocol, world):
                    entry = self.entries.get((protocol, world, cell, row))
                    if entry is None:
                        continue
                    counts = entry.occlusion_counts()
                    if not counts or set(counts) == {"unknown"}:
                        continue
                    body.append([protocol, world, cell, TITLES.get(row, row), entry.text(),
                                 *(_share(*counts[k]) if k in counts else "-" for k in kinds[:3])])
        return header, body

    def measures_markdown(self) -> str:
        """The finer measures and the occlusion breakdown as Markdown sections ("" without them)."""
        parts: list[str] = []
        header, body = self.measure_grid()
        if body:
            parts += ["## Finer measures: hiking and chase", "",
                      "Beside success: hiking's blazes reached per flight (of 3), chase's share of the "
                      "path followed (the furthest point of the path passed within 2 m of it). The mean "
                      f"with its 95% percentile bootstrap interval ({BOOTSTRAP_RESAMPLES} resamples, seeded).",
                      "", *_markdown_table(header, body), ""]
        header, body = self.occlusion_grid()
        if body:
            parts += ["## Occlusion: what was tested", "",
                      "Flights whose target started hidden behind an obstacle, was removed from view on "
                      "the way (where nothing in view could hide it) or was never hidden (the flight "
                      "ended before the hide window), and each pilot's success on them.",
                      "", *_markdown_table(header, body), ""]
        return "\n".join(parts)

    def paper_markdown(self) -> str:
        """The paper's Table 4 layout: per protocol (and world), its five families and the
        baselines as rows, its ten cells as columns, ours with the interval and the paper's beside."""
        parts = ["# Closed-loop success in the layout of the paper's Table 4", "", LEGEND]
        for protocol, world in self.groups():
            flown = len(set(PAPER_CELLS) & set(self.cells(protocol, world)))
            parts += ["", f"## Protocol `{protocol}`, {world}: {flown} of the paper's {len(PAPER_CELLS)} cells flown",
                      "", *_markdown_table(*self.grid(protocol, world, layout="paper"))]
        return "\n".join(parts) + "\n"

    def markdown(self, layout: str = "cells") -> str:
        """The tables as Markdown; ``layout="paper"``: :meth:`paper_markdown`."""
        if layout == "paper":
            return self.paper_markdown()
        parts = ["# Closed-loop success (paper Table 4)", "",
LEGEND]
        for protocol, world in self.groups():
            parts += ["", f"## Protocol `{protocol}`, {world}", "", *_markdown_table(*self.grid(protocol, world))]
        interventions = sorted({(p, w, c) for p, w, c, _ in self.entries if "+" in c})
        if interventions:
            parts += ["", "## Interventions", "",
                      "The scene changes 2 s into the flight (`move-target`: the target jumps to a "
                      "new place in view; `distractor`: a second red cube beside it). Success "
                      "counts the (new or true) target only.", "",
                      "| Protocol | World | Cell | Pilot | Success | Measure |", "|---|---|---|---|---|---|"]
            for protocol, world, cell in interventions:
                for row in self.rows(protocol, world):
                    entry = self.entries.get((protocol, world, cell, row))
                    if entry is not None:
                        parts.append(f"| {protocol} | {world} | {cell} | {TITLES.get(row, row)} | "
                                     f"{entry.text()} | {entry.intervention_text()} |")
        measures = self.measures_markdown()
        if measures:
            parts += ["", measures.rstrip("\n")]
        return "\n".join(parts) + "\n"

    def csv_rows(self) -> list[dict[str, Any]]:
        out = []
        for (protocol, world, cell, row), e in sorted(self.entries.items()):
            lo, hi = e.interval
            paper = PAPER_SUCCESS.get(row, {}).get(cell)
            out.append({"protocol": protocol, "world": world, "cell": cell, "row": row,
                        "pilots": " ".join(e.pilots), "n": e.n, "successes": e.successes,
                        "success": round(e.rate, 6), "low": round(lo, 6), "high": round(hi, 6),
                        "paper": "" if paper is None else paper / 100,
                        "paper_n": "" if paper is None else PAPER_N, "partial": e.partial})
        return out

    def rich_tables(self, layout: str = "cells") -> list[Any]:
        from rich.table import Table

        tables = []
        for protocol, world in self.groups():
            header, body = self.grid(protocol, world, layout)
            table = Table(title=f"closed-loop success, protocol {protocol}, {world}")
            for col in header:
                table.add_column(col)
            for row in body:
                table.add_row(*row)
            tables.append(table)
        for title, (header, body) in (("finer measures: hiking and chase", self.measure_grid()),
                                      ("occlusion: what was tested", self.occlusion_grid())):
            if body:
                table = Table(title=title)
                for col in header:
                    table.add_column(col)
                for row in body:
                    table.add_row(*row)
                tables.append(table)
        return tables

    def draw(self, panel_height: float = 2.6, width: float = 12.0) -> Any:
        """The success chart as a matplotlib Figure: bars with 95% intervals per cell, one panel
        per protocol x world, every pilot in the same colour everywhere (hatched: the
        baselines); one legend for all panels above them, outside every axes, so it covers no bar."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np

        groups = self.groups()
        fig, axes = plt.subplots(len(groups), 1, figsize=(width, panel_height * len(groups) + 0.6), squeeze=False)
        handles: dict[str, Any] = {}
        for ax, (protocol, world) in zip(axes[:, 0], groups, strict=True):
            cells, rows = self.cells(protocol, world), self.rows(protocol, world)
            width_bar = 0.8 / max(1, len(rows))
            for i, row in enumerate(rows):
                x, y, lo, hi = [], [], [], []
                for j, cell in enumerate(cells):
                    e = self.entries.get((protocol, world, cell, row))
                    if e is None:
                        continue
                    a, b = e.interval
                    x.append(j + (i - (len(rows) - 1) / 2) * width_bar)
                    y.append(100 * e.rate)
                    lo.append(max(0.0, 100 * (e.rate - a)))
                    hi.append(max(0.0, 100 * (b - e.rate)))
                bars = ax.bar(x, y, width_bar * 0.9, yerr=[lo, hi], capsize=2, label=TITLES.get(row, row),
                              color=_color(row), hatch="//" if row in BASELINES else None,
                              alpha=0.6 if row in BASELINES else 0.9, error_kw={"linewidth": 0.8})
                ax.scatter(x, y, marker="_", s=60, color=_color(row), zorder=3)  # a 0% bar is seen too
                handles.setdefault(TITLES.get(row, row), bars)
            ax.set_xticks(np.arange(len(cells)), cells, rotation=20, ha="right", fontsize=8)
            ax.set_xlim(-0.6, len(cells) - 0.4)
            ax.set_ylim(0, 105)
            ax.set_ylabel("success %")
            ax.set_title(f"protocol {protocol}, {world}", fontsize=10)
        fig.legend(list(handles.values()), list(handles), loc="upper center", ncol=min(8, len(handles)),
                   fontsize=8, frameon=False, bbox_to_anchor=(0.5, 1.0))
        fig.tight_layout(rect=(0, 0, 1, 1 - 0.45 / fig.get_figheight()))
        return fig

    def figure(self, path: Path) -> Path:
        """:meth:`draw`, saved as a PNG at ``path``."""
        import matplotlib.pyplot as plt

        fig = self.draw()
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path

    def write(self, out: Path) -> tuple[Path, Path, Path, Path]:
        """``closed_loop.md``, ``closed_loop_paper.md`` (the paper's layout), ``closed_loop.csv``
        and ``closed_loop.png`` in ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        md = out / "closed_loop.md"
        md.write_text(self.markdown())
        paper = out / "closed_loop_paper.md"
        paper.write_text(self.paper_markdown())
        path = write_csv(out / "closed_loop.csv", CSV_COLUMNS, self.csv_rows())
        return md, paper, path, self.figure(out / "closed_loop.png")


LEGEND = ("Success in percent with the 95% Wilson interval and n (trials, seeds pooled); the "
          f"paper's number (n={PAPER_N}) in parentheses. `*`: fewer trials than asked so far. "
          "`†`: the clear-weather flights of a pilot that never reads the image (the weather "
          "only changes the frames, so its flights are the same in every weather); the "
          "expert and straight fly the same under both protocols and are flown once. "
          "Expert: the ceiling; straight: flies at the target's true position (needs no "
          "vision); forward: the heading frame's forward direction (what a network that "
          "ignores its image does).")


def _share(successes: int, n: int) -> str:
    """``"3/10 (30%)"``."""
    return f"{successes}/{n} ({100 * successes / n:.0f}%)" if n else "-"


def _markdown_table(header: list[str], body: list[list[str]]) -> list[str]:
    """The lines of one Markdown table."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in body)]


def _color(row: str) -> Any:
    """The same colour for a pilot in every panel and figure."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    index = PILOT_ORDER.index(row) if row in PILOT_ORDER else len(PILOT_ORDER) + sum(map(ord, row))
    return cmap(index % 10)


#: (pilot, trial -> record, trials asked, shared-from marker)
Part = tuple[str, dict[int, dict[str, Any]], int, str]


def _shared(pooled: dict[tuple[str, str, str, str], list[Part]],
            stands: dict[tuple[str, str, str, str], tuple[list[str], list[str]]]) -> dict[tuple[str, str, str, str], list[Part]]:
    """Entries filed once but standing for several asked cells (``stands_for`` and
    ``protocols_for`` of their settings): a protocol-free pilot's records under every protocol
    it was asked for, a non-looking pilot's clear flights in every weather it was asked for."""
    out: dict[tuple[str, str, str, str], list[Part]] = {}
    for key, parts in pooled.items():
        protocol, world, cell, row = key
        cells, protocols = stands.get(key, ([cell], [protocol]))
        for p in protocols or [protocol]:
            for c in cells or [cell]:
                mark = "" if (p, c) == (protocol, cell) else ("weather" if c != cell else "protocol")
                out.setdefault((p, world, c, row), []).extend((*part[:3], mark) for part in parts)
    return out


def build_closed_loop_table(evals: str | Path) -> ClosedLoopTable:
    """Read every cell folder under ``evals``; ``DataError`` when there is none."""
    root = Path(evals)
    if not root.is_dir():
        raise DataError(f"{root} is not an evaluation folder; run causalnav evaluate --out {root}")
    pooled: dict[tuple[str, str, str, str], list[Part]] = defaultdict(list)
    stands: dict[tuple[str, str, str, str], tuple[list[str], list[str]]] = {}
    for settings_path in sorted(root.rglob(SETTINGS_FILE)):
        folder = settings_path.parent
        settings = json.loads(settings_path.read_text())
        if "cell" not in settings or not (folder / RECORDS_FILE).exists():
            continue
        records = read_records(folder)
        row = settings["pilot"] if settings["pilot"] in BASELINES else settings.get("model", settings["pilot"])
        key = (settings["protocol"], settings["world"], settings["cell"], row)
        pooled[key].append((settings["pilot"], records, int(settings["trials"]), ""))
        cells, protocols = settings.get("stands_for", []), settings.get("protocols_for", [])
        old_cells, old_protocols = stands.get(key, ([], []))
        stands[key] = (sorted(set(old_cells) | set(cells)), sorted(set(old_protocols) | set(protocols)))
    if not pooled:
        raise DataError(f"{root} holds no evaluated cell (no {SETTINGS_FILE} with {RECORDS_FILE}); "
                        "run causalnav evaluate first")
    table = ClosedLoopTable()
    for key, parts in _shared(pooled, stands).items():
        successes = sum(bool(r["success"]) for _, recs, _, _ in parts for r in recs.values())
        n = sum(len(recs) for _, recs, _, _ in parts)
        partial = any(len(recs) < trials for _, recs, trials, _ in parts)
        records = tuple(r for _, recs, _, _ in parts for _, r in sorted(recs.items()))
        table.entries[key] = Entry(successes, n, tuple(sorted(p for p, _, _, _ in parts)), partial,
                                   records, shared=next((sh for _, _, _, sh in parts if sh), ""))
    return table
