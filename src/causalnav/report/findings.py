"""The findings section: for each claim of the paper, what our numbers say, written by code.

Every verdict is one of :data:`VERDICTS` and comes with the numbers behind it. Two success
rates are told apart only when the 95% interval of their difference excludes 0; two means
(attention scores) only when their 95% intervals do not overlap. Otherwise the verdict is "cannot
tell apart at this sample size" and says so, with n.

Closed-loop claims compare pilots on the starts they shared (:mod:`causalnav.evaluation.paired`):
per cell the paired difference with Newcombe's paired interval and McNemar's test, and one
verdict per claim from the difference pooled over its cells (the CMH test beside it). A claim
that one pilot beats several others holds when it is above each of them pooled; it is
contradicted only when one of them is above it pooled, after Holm's correction over the others.
A claim about every cell (:attr:`Finding.every_cell`) holds when every cell is apart in its
favour, and is contradicted only by a cell that stays apart against it after Holm's correction
over the cells. Pilots flown on other trial seeds are compared as independent samples and the
evidence says "unpaired".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from causalnav.evaluation.paired import CellComparison, Pooled, compare_cell, compare_counts, holm
from causalnav.evaluation.paired_means import PairedMeans, PooledMeans
from causalnav.evaluation.stats import newcombe_difference
from causalnav.pilots import BASELINES

SUPPORTS, CONTRADICTS, CANNOT_TELL, NO_DATA = ("supports", "contradicts",
                                               "cannot tell apart at this sample size", "no data")
VERDICTS = (SUPPORTS, CONTRADICTS, CANNOT_TELL, NO_DATA)
ADVERSE = ("fog", "rain", "snow", "dusk", "noise", "blur")
USE_CLAIM = "The trained networks use their images (they beat the `forward` pilot, which ignores them)"


@dataclass(frozen=True)
class Estimate:
    """A rate or mean with its 95% interval and n."""

    label: str
    value: float
    low: float
    high: float
    n: int

    def text(self, percent: bool = True) -> str:
        if percent:
            return f"{self.label} {100 * self.value:.0f}% [{100 * self.low:.0f}, {100 * self.high:.0f}] (n={self.n})"
        return f"{self.label} {self.value:.2f} [{self.low:.2f}, {self.high:.2f}] (n={self.n})"


@dataclass
class Finding:
    """One claim, our verdict, and the evidence (sentences with numbers).

    ``votes`` are the verdicts of the units the claim was judged in one by one (``unit``: cells,
    runs, datasets). ``pooled``: the claim's comparisons of two pilots, each over its cells
    (closed loop); where there are any, :meth:`judge` takes the verdict on them
    (:func:`pooled_verdict`) and :meth:`reason` gives the pooled difference and counts the
    cells; otherwise the votes are combined (:func:`combine`) and counted."""

    claim: str
    verdict: str
    evidence: list[str] = field(default_factory=list)
    votes: list[str] = field(default_factory=list)
    unit: str = "cells"
    pooled: list[Pooled | PooledMeans] = field(default_factory=list)
    #: the claim is about every cell ("in each weather"): judged cell by cell, Holm-corrected
    every_cell: bool = False

    def judge(self) -> None:
        """``verdict`` from the pooled comparisons (:func:`pooled_verdict`), else from the
        votes (:func:`combine`)."""
        self.verdict = (pooled_verdict(self.pooled, self.every_cell) if any(p.cells for p in self.pooled)
                        else combine(self.votes))

    def reason(self, brief: bool = False) -> str:
        """One line: the pooled difference and in how many cells it is apart, e.g. "pooled +18
        points [+9, +27] over 10 cells (paired, ...); apart in 6, in the same direction in 9";
        without pooled comparisons, in how many units each verdict holds, e.g. "supported in 2
        of 10 cells, cannot tell apart in 8". ``brief``: without the tests' parentheses (the
        report's first screen; the evidence's summary keeps them)."""
        pooled = [p for p in self.pooled if p.cells]
        if pooled:
            if brief and len(pooled) > 1:  # one line: the comparison that decides (the lowest bound)
                p = min(pooled, key=lambda q: q.interval()[0])
                parts = [f"{p.a} - {p.b} {p.text(brief=True)} (the closest of {len(pooled)} comparisons)"]
            else:
                parts = [(f"{p.a} - {p.b} " if len(pooled) > 1 else "") + p.text(brief=brief) for p in pooled]
            if self.every_cell:
                parts.append(every_cell_text(pooled))
            return "; ".join(parts)
        judged = [v for v in self.votes if v != NO_DATA]
        if not judged:
            return self.evidence[0] if self.evidence else "nothing was measured that bears on it"
        words = {SUPPORTS: "supported", CONTRADICTS: "contradicted", CANNOT_TELL: "cannot tell apart"}
        counts = [(words[v], judged.count(v)) for v in (SUPPORTS, CONTRADICTS, CANNOT_TELL) if v in judged]
        first, n = counts[0]
        unit = self.unit if len(judged) > 1 else self.unit.removesuffix("s")
        return ", ".join([f"{first} in {n} of {len(judged)} {unit}"] + [f"{w} in {k}" for w, k in counts[1:]])

    def markdown(self) -> str:
        """The claim, its verdict and reason, and the evidence folded away (an HTML
        ``<details>`` element; Markdown viewers that do not fold show it as a list)."""
        lines = [f"<details markdown=\"1\"><summary><b>{self.claim}</b>: <b>{self.verdict}</b> "
                 f"({self.reason()}; {len(self.evidence)} lines of evidence)</summary>", ""]
        lines += [f"- {e}" for e in self.evidence]
        return "\n".join([*lines, "", "</details>"])


def rate_difference(a: Estimate, b: Estimate) -> tuple[float, float]:
    """95% interval of ``a.value - b.value`` for two independent success rates whose ``low`` and
    ``high`` are 95% Wilson intervals (:func:`causalnav.evaluation.stats.newcombe_difference`)."""
    return newcombe_difference(a.value, (a.low, a.high), b.value, (b.low, b.high))


def rate_verdict(a: Estimate, b: Estimate) -> str:
    """Is rate ``a`` above rate ``b``: supports / contradicts (the difference's interval excludes
    0) or cannot tell."""
    if a.n == 0 or b.n == 0:
        return NO_DATA
    low, high = rate_difference(a, b)
    return SUPPORTS if low > 0 else CONTRADICTS if high < 0 else CANNOT_TELL


def difference_text(a: Estimate, b: Estimate) -> str:
    low, high = rate_difference(a, b)
    return (f"{a.label} - {b.label} {100 * (a.value - b.value):+.0f} points "
            f"[{100 * low:+.0f}, {100 * high:+.0f}]")


def _mean_verdict(a: Estimate, b: Estimate) -> str:
    return SUPPORTS if a.low > b.high else CONTRADICTS if a.high < b.low else CANNOT_TELL


def compare(best: Estimate, others: Sequence[Estimate], rates: bool = False) -> str:
    """``best`` against every other: supports when it is above all of them, contradicts when one
    is above it, otherwise cannot tell; rates by their difference's interval, means by
    non-overlapping intervals."""
    if not others or best.n == 0:
        return NO_DATA
    verdicts = [(rate_verdict if rates else _mean_verdict)(best, o) for o in others]
    if CONTRADICTS in verdicts:
        return CONTRADICTS
    if all(v == SUPPORTS for v in verdicts):
        return SUPPORTS
    return CANNOT_TELL


def combine(verdicts: Sequence[str]) -> str:
    """Many units' verdicts -> one, for claims with no pooled test (offline, attention):
    contradicts if any contradicts, supports if all support. Closed-loop claims are judged on
    the pooled comparisons instead (:func:`pooled_verdict`)."""
    real = [v for v in verdicts if v != NO_DATA]
    if not real:
        return NO_DATA
    if CONTRADICTS in real:
        return CONTRADICTS
    if all(v == SUPPORTS for v in real):
        return SUPPORTS
    return CANNOT_TELL


def _verdict(sign: int) -> str:
    return SUPPORTS if sign > 0 else CONTRADICTS if sign < 0 else CANNOT_TELL


def pooled_verdict(comparisons: Sequence[Pooled | PooledMeans], every_cell: bool = False) -> str:
    """One verdict from comparisons of the claim's pilot against others (each pooled over its
    cells).

    Pooled (default): supports when every comparison's pooled interval is above 0 (the pilot is
    above each of the others); contradicts when one is below 0 and its pooled test (CMH, or the
    bootstrap's for mean scores) stays under 5% after Holm's correction over the comparisons; otherwise cannot tell. ``every_cell``: the
    same rule with the cells of every comparison as the units (McNemar's test per cell, or
    Fisher's where unpaired, Holm-corrected over all of them)."""
    units: list[Any] = [c for p in comparisons for c in p.cells] if every_cell \
        else [p for p in comparisons if p.cells]
    if not units:
        return NO_DATA
    if all(u.sign() > 0 for u in units):
        return SUPPORTS
    p_values = holm([u.p_value() for u in units])
    if any(u.sign() < 0 and p < 0.05 for u, p in zip(units, p_values, strict=True)):
        return CONTRADICTS
    return CANNOT_TELL


def every_cell_text(comparisons: Sequence[Pooled | PooledMeans]) -> str:
    """For a claim about every cell: in how many cells it holds, and how many cells stand
    against it after Holm's correction."""
    cells = [c for p in comparisons for c in p.cells]
    adjusted = holm([c.p_value() for c in cells])
    above = sum(c.sign() > 0 for c in cells)
    against = sum(c.sign() < 0 for c in cells)
    survive = sum(c.sign() < 0 and p < 0.05 for c, p in zip(cells, adjusted, strict=True))
    return (f"claimed in every cell: apart in its favour in {above} of {len(cells)}, against it in "
            f"{against} ({survive} after Holm's correction over the {len(cells)} cell{'s' * (len(cells) != 1)})")


def _records_comparison(where: str, a: str, a_entry: Any, b: str, b_entry: Any) -> CellComparison:
    """``a`` against ``b`` in one cell of the closed-loop table: paired on their records where
    they share the starts, from the counts alone where an entry keeps no records."""
    if a_entry.records and b_entry.records:
        return compare_cell(where, a, a_entry.records, b, b_entry.records)
    return compare_counts(where, a, a_entry.successes, a_entry.n, b, b_entry.successes, b_entry.n,
                          "no per-trial records")


def _estimate(entry: Any, label: str) -> Estimate:
    lo, hi = entry.interval
    return Estimate(label, entry.rate, lo, hi, entry.n)


def closed_loop_findings(table: Any, model: str = "ncp") -> list[Finding]:
    """NCPs beat the other models in closed loop; the models beat ``forward``; robustness in
    fog and rain. One verdict per claim over every protocol x world x cell (interventions apart),
    taken on the comparisons pooled over the cells (:func:`pooled_verdict`); the robustness
    claim is about each fog and rain cell (Holm-corrected over them)."""
    from causalnav.evaluation.table import TITLES

    beat = Finding(f"{TITLES.get(model, model)}s beat the other models in closed loop", NO_DATA)
    use = Finding(USE_CLAIM, NO_DATA, unit="model x cell pairs")
    robust = Finding(f"{TITLES.get(model, model)}s stay ahead of the other models under fog and rain", NO_DATA,
                     every_cell=True)
    #: (finding, a, b) -> the cells of that comparison, pooled below
    pooled: dict[tuple[int, str, str], list[CellComparison]] = {}
    for protocol, world in table.groups():
        for cell in table.cells(protocol, world):
            if "+" in cell:
                continue
            rows = table.rows(protocol, world)
            entries = {r: table.entries[(protocol, world, cell, r)] for r in rows
                       if (protocol, world, cell, r) in table.entries}
            where = f"{protocol}/{world}/{cell}"
            models = {r: _estimate(e, TITLES.get(r, r)) for r, e in entries.items() if r not in BASELINES}
            if model in models and len(models) > 1:
                pairs = [_records_comparison(where, models[model].label, entries[model], o.label, entries[r])
                         for r, o in models.items() if r != model]
                signs = [c.sign() for c in pairs]  # this cell's own result (evidence, votes)
                v = CONTRADICTS if min(signs) < 0 else SUPPORTS if min(signs) > 0 else CANNOT_TELL
                beat.votes.append(v)
                beat.evidence.append(f"{where}: {v}: " + "; ".join(m.text() for m in models.values())
                                     + "; " + "; ".join(c.text() for c in pairs))
                for c in pairs:
                    pooled.setdefault((0, c.a, c.b), []).append(c)
                if any(a in cell for a in ADVERSE):
                    robust.votes.append(v)
                    robust.evidence.append(f"{where}: {v}: " + "; ".join(c.text() for c in pairs))
                    for c in pairs:
                        pooled.setdefault((2, c.a, c.b), []).append(c)
            if "forward" in entries and models:
                fwd = _estimate(entries["forward"], "forward")
                for r, m in models.items():
                    c = _records_comparison(where, m.label, entries[r], "forward", entries["forward"])
                    v = _verdict(c.sign())
                    use.votes.append(v)
                    use.evidence.append(f"{where}: {m.text()} vs {fwd.text()}, {c.text()}: {v}")
                    pooled.setdefault((1, c.a, c.b), []).append(c)
    found = [beat, use, robust]
    for (i, a, b), cells in pooled.items():
        found[i].pooled.append(Pooled(a, b, tuple(cells)))
    for finding in (beat, use, robust):
        finding.judge()
    if not robust.evidence:
        robust.evidence.append("no fog or rain cell with two or more models was flown")
    return [beat, use, robust]


def recovery_findings(use: Finding, folders: Sequence[tuple[str, Sequence[Any]]]) -> None:
    """Judge "the trained networks use their images" also on DAgger's rounds: in each DAgger
    folder (``(name, rows)`` of :func:`causalnav.dagger.dagger_rows`) and cell, the last round
    against ``forward`` flown on the same evaluation seeds, pooled over the folder's cells (one
    more comparison of the claim). Paired where the rows keep their trials' ``records``, else
    from the counts (unpaired). Adds evidence, votes and the comparison to ``use`` and judges it
    again, in place."""
    for name, rows in folders:
        cells = []
        for cell in sorted({r.cell for r in rows}):
            rounds = [r for r in rows if r.cell == cell and r.round is not None]
            forward = [r for r in rows if r.cell == cell and r.name == "forward"]
            if not rounds or not forward:
                continue
            last, fwd_row = max(rounds, key=lambda r: r.round), forward[0]
            label, where = f"{name} {last.name}", f"learning to recover, {cell}"
            mine, theirs = getattr(last, "records", None), getattr(fwd_row, "records", None)
            c = (compare_cell(where, label, list(mine), "forward", list(theirs)) if mine and theirs else
                 compare_counts(where, label, last.successes, last.n, "forward", fwd_row.successes, fwd_row.n,
                                "the DAgger table keeps counts, not trials"))
            est = Estimate(label, last.rate, *last.interval, last.n)
            fwd = Estimate("forward", fwd_row.rate, *fwd_row.interval, fwd_row.n)
            v = _verdict(c.sign())
            use.votes.append(v)
            use.evidence.append(f"{where}: {est.text()} vs {fwd.text()}, {c.text()}: {v}")
            cells.append(c)
        if cells:
            use.pooled.append(Pooled(cells[0].a, "forward", tuple(cells)))
    use.judge()


def attention_findings(rows: Sequence[dict[str, Any]], model: str = "ncp") -> Finding:
    """NCPs attend to the target more than the other models, per weather (score intervals), and
    more than a uniform map (score 1).

    ``rows``: dicts with ``family`` (the model name), ``label`` (the run), ``group`` (the
    dataset and weather the scores share), ``mean``, ``low``, ``high``, ``n``; several seeds of
    one family are judged one by one. Rows that also carry ``scores`` (the per-frame scores, in
    the same frame order for every run of a group: ``attention_scores.npz``) are compared frame
    by frame, and the verdict is taken on the paired differences pooled over the groups
    (:func:`pooled_verdict`); without them, by the intervals of the means (:func:`compare`)."""
    finding = Finding("NCPs attend to the target (more saliency on it than the other models)", NO_DATA,
                      unit="dataset x weather groups")
    paired: dict[tuple[str, str], list[PairedMeans]] = {}
    for group in sorted({r["group"] for r in rows}):
        every = [(r["family"], Estimate(r["label"], float(r["mean"]), float(r["low"]), float(r["high"]), int(r["n"])))
                 for r in rows if r["group"] == group]
        here = [(f, e) for f, e in every if not e.label.endswith("/untrained")]
        twins = {f: e for f, e in every if e.label.endswith("/untrained")}
        others = [e for fam, e in here if fam != model]
        for fam, best in here:
            if fam != model:
                continue
            if fam in twins:
                twin = twins[fam]
                learned = "above" if best.low > twin.high else "below" if best.high < twin.low else "not apart from"
                finding.evidence.append(f"{group}: {best.text(percent=False)} is {learned} its untrained "
                                        f"twin {twin.text(percent=False)}")
            v = compare(best, others)
            mine = next(r for r in rows if r["group"] == group and r["label"] == best.label).get("scores")
            pairs = []
            for r in rows:
                theirs = r.get("scores")
                if (r["group"] == group and r["family"] != model and not r["label"].endswith("/untrained")
                        and mine is not None and theirs is not None and len(mine) == len(theirs)):
                    both = [(float(x), float(y)) for x, y in zip(mine, theirs, strict=True)
                            if math.isfinite(float(x)) and math.isfinite(float(y))]  # frames both scored
                    pairs.append(PairedMeans(group, best.label, r["label"], tuple(x - y for x, y in both)))
                    paired.setdefault((best.label, r["label"]), []).append(pairs[-1])
            if pairs:
                signs = [c.sign() for c in pairs]
                v = CONTRADICTS if min(signs) < 0 else SUPPORTS if min(signs) > 0 else CANNOT_TELL
            finding.votes.append(v)
            above = "is" if best.low > 1.0 else "is not"
            finding.evidence.append(f"{group}: {v}: " + "; ".join(e.text(percent=False) for _, e in here)
                                    + "".join(f"; {c.text()}" for c in pairs)
                                    + f"; {best.label} {above} clearly above a uniform map (1.0)")
    finding.pooled = [PooledMeans(a, b, tuple(cells)) for (a, b), cells in paired.items()]
    finding.judge()
    return finding


#: The validation table's "beats constant?" verdicts -> the findings' (the table decides).
TABLE_VERDICTS = {"yes": SUPPORTS, "no (worse)": CONTRADICTS, "no (tie)": CANNOT_TELL}


def validation_findings(rows: Sequence[dict[str, Any]]) -> Finding:
    """Do the trained models beat the best constant direction offline? One row per task x world
    x model of the validation table: ``model``, ``where``, ``beats`` (its "beats constant?"
    verdict, which weighs Δ against the spread over seeds), ``split``, ``loss`` and
    ``reference`` (the losses on that split), ``delta`` and ``spread`` (Δ's mean and std), ``seeds``."""
    finding = Finding("Offline, the trained models beat the best constant direction", NO_DATA,
                      unit="model x dataset rows")
    for r in rows:
        v = TABLE_VERDICTS.get(str(r["beats"]), CANNOT_TELL if r["beats"] not in ("", "-") else NO_DATA)
        finding.votes.append(v)
        finding.evidence.append(
            f"{r.get('where', '')} {r['model']} ({r['split']}, {r['seeds']} seed(s)): loss {float(r['loss']):.3f} vs "
            f"reference constant {float(r['reference']):.3f}, Δ {float(r['delta']):+.4f} ± {float(r['spread']):.4f}: "
            f"{v}" + (" (one seed: no spread to judge by)" if str(r["seeds"]) == "1" else ""))
    finding.judge()
    return finding
