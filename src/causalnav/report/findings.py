"""The findings section: for each claim of the paper, what our numbers say, written by code.

Every verdict is one of :data:`VERDICTS` and comes with the numbers behind it. Two success
rates are told apart only when the 95% interval of their difference excludes 0 (Newcombe's
hybrid score interval, built from the two Wilson intervals); two means (attention scores) only
when their 95% intervals do not overlap. Otherwise the verdict is "cannot tell apart at this
sample size" and says so, with n.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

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
    runs, datasets); :meth:`reason` counts them in one line, and :meth:`judge` combines them
    into ``verdict``."""

    claim: str
    verdict: str
    evidence: list[str] = field(default_factory=list)
    votes: list[str] = field(default_factory=list)
    unit: str = "cells"

    def judge(self) -> None:
        """``verdict`` from the votes (:func:`combine`)."""
        self.verdict = combine(self.votes)

    def reason(self) -> str:
        """One line: in how many units the verdict holds, e.g. "supported in 2 of 10 cells,
        cannot tell apart in 8"."""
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
    ``high`` are 95% Wilson intervals (Newcombe 1998, method 10). Narrower than asking the two
    intervals not to overlap, which tests at about the 0.5% level instead of 5%."""
    d = a.value - b.value
    return (d - math.sqrt((a.value - a.low) ** 2 + (b.high - b.value) ** 2),
            d + math.sqrt((a.high - a.value) ** 2 + (b.value - b.low) ** 2))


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
    """Many cells' verdicts -> one: contradicts if any contradicts, supports if all support."""
    real = [v for v in verdicts if v != NO_DATA]
    if not real:
        return NO_DATA
    if CONTRADICTS in real:
        return CONTRADICTS
    if all(v == SUPPORTS for v in real):
        return SUPPORTS
    return CANNOT_TELL


def _estimate(entry: Any, label: str) -> Estimate:
    lo, hi = entry.interval
    return Estimate(label, entry.rate, lo, hi, entry.n)


def closed_loop_findings(table: Any, model: str = "ncp") -> list[Finding]:
    """NCPs beat the other models in closed loop; the models beat ``forward``; robustness in
    fog and rain. One verdict per claim over every protocol x world x cell (interventions apart)."""
    from causalnav.evaluation.table import TITLES

    beat = Finding(f"{TITLES.get(model, model)}s beat the other models in closed loop", NO_DATA)
    use = Finding(USE_CLAIM, NO_DATA, unit="model x cell pairs")
    robust = Finding(f"{TITLES.get(model, model)}s stay ahead of the other models under fog and rain", NO_DATA)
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
                others = [m for r, m in models.items() if r != model]
                v = compare(models[model], others, rates=True)
                beat.votes.append(v)
                beat.evidence.append(f"{where}: {v}: " + "; ".join(m.text() for m in models.values())
                                     + "; " + "; ".join(difference_text(models[model], o) for o in others))
                if any(a in cell for a in ADVERSE):
                    robust.votes.append(v)
                    robust.evidence.append(f"{where}: {v}")
            if "forward" in entries and models:
                fwd = _estimate(entries["forward"], "forward")
                for m in models.values():
                    v = rate_verdict(m, fwd)
                    use.votes.append(v)
                    use.evidence.append(f"{where}: {m.text()} vs {fwd.text()}, {difference_text(m, fwd)}: {v}")
    for finding in (beat, use, robust):
        finding.judge()
    if not robust.evidence:
        robust.evidence.append("no fog or rain cell with two or more models was flown")
    return [beat, use, robust]


def recovery_findings(use: Finding, folders: Sequence[tuple[str, Sequence[Any]]]) -> None:
    """Judge "the trained networks use their images" also on DAgger's rounds: in each DAgger
    folder (``(name, rows)`` of :func:`causalnav.dagger.dagger_rows`) and cell, the last round
    against ``forward`` flown on the same evaluation seeds. Adds evidence and votes to ``use``
    and judges it again, in place."""
    for name, rows in folders:
        for cell in sorted({r.cell for r in rows}):
            rounds = [r for r in rows if r.cell == cell and r.round is not None]
            forward = [r for r in rows if r.cell == cell and r.name == "forward"]
            if not rounds or not forward:
                continue
            last = max(rounds, key=lambda r: r.round)
            est = Estimate(f"{name} {last.name}", last.rate, *last.interval, last.n)
            fwd = Estimate("forward", forward[0].rate, *forward[0].interval, forward[0].n)
            v = rate_verdict(est, fwd)
            use.votes.append(v)
            use.evidence.append(f"learning to recover, {cell}: {est.text()} vs {fwd.text()}, "
                                f"{difference_text(est, fwd)}: {v}")
    use.judge()


def attention_findings(rows: Sequence[dict[str, Any]], model: str = "ncp") -> Finding:
    """NCPs attend to the target more than the other models, per weather (score intervals), and
    more than a uniform map (score 1).

    ``rows``: dicts with ``family`` (the model name), ``label`` (the run), ``group`` (the
    dataset and weather the scores share), ``mean``, ``low``, ``high``, ``n``; several seeds of
    one family are judged one by one."""
    finding = Finding("NCPs attend to the target (more saliency on it than the other models)", NO_DATA,
                      unit="dataset x weather groups")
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
            finding.votes.append(v)
            above = "is" if best.low > 1.0 else "is not"
            finding.evidence.append(f"{group}: {v}: " + "; ".join(e.text(percent=False) for _, e in here)
                                    + f"; {best.label} {above} clearly above a uniform map (1.0)")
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
