"""The out-of-distribution verdict and the report's section on it (Chahine et al. 2023).

Claim: "NCPs generalise out of distribution better than the others": the NCP's drop (success in
distribution minus success out of it, :class:`~causalnav.evaluation.ood_table.Drop`) is smaller
than every other family's. It is judged by the interval of the *difference of the drops*, per
protocol x out-of-distribution condition x other family: ``other's drop - NCP's drop``, whose
95% interval is built from the two drops' Newcombe intervals the same way Newcombe's is built
from two Wilson intervals (the MOVER method, Zou & Donner 2008:
:func:`causalnav.report.findings.rate_difference` applied to the two drops). A pair supports the
claim when that interval lies above 0, contradicts it when below, and cannot tell otherwise;
the pairs are combined as every other verdict (:func:`~causalnav.report.findings.combine`). The
evidence also gives, per condition, the rates themselves compared (NCP against each family
there, Newcombe's interval), which says who flies best out of distribution rather than who
loses least.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from causalnav.report.findings import (
    NO_DATA,
    Estimate,
    Finding,
    difference_text,
    rate_verdict,
)

OOD_CLAIM = "NCPs generalise out of distribution better than the others (a smaller drop from the forest's static clear)"


def ood_finding(table: Any, model: str = "ncp") -> Finding:
    """The claim's verdict over every protocol x condition x other family of ``table`` (an
    :class:`~causalnav.evaluation.ood_table.OodTable`)."""
    from causalnav.evaluation.table import TITLES

    name = TITLES.get(model, model)
    finding = Finding(OOD_CLAIM.replace("NCPs", f"{name}s"), NO_DATA, unit="condition x family pairs")
    for protocol in table.protocols():
        families = table.families(protocol)
        for condition in table.conditions(protocol):
            if condition == table.reference:
                continue
            where = f"{protocol}/{condition.label(table.reference)}"
            mine = table.drop(protocol, condition, model)
            if mine is None:
                if families:
                    finding.evidence.append(f"{where}: {name} was not flown here and in distribution")
                continue
            mine_est = Estimate(f"{name} drop", mine.value, mine.low, mine.high, min(mine.reference.n, mine.entry.n))
            here = Estimate(name, mine.entry.rate, *mine.entry.interval, mine.entry.n)
            for other in families:
                theirs = table.drop(protocol, condition, other)
                if other == model or theirs is None:
                    continue
                title = TITLES.get(other, other)
                theirs_est = Estimate(f"{title} drop", theirs.value, theirs.low, theirs.high,
                                      min(theirs.reference.n, theirs.entry.n))
                v = rate_verdict(theirs_est, mine_est)  # their drop above ours: supports
                finding.votes.append(v)
                rate_there = Estimate(title, theirs.entry.rate, *theirs.entry.interval, theirs.entry.n)
                finding.evidence.append(
                    f"{where}: {v}: {name} drop {mine.text()} points, {title} drop {theirs.text()}; "
                    f"{difference_text(theirs_est, mine_est).replace(' points', ' points of drop')}; "
                    f"the rates here: {here.text()} vs {rate_there.text()}, {difference_text(here, rate_there)}")
    finding.judge()
    if not finding.votes and not finding.evidence:
        finding.evidence.append("no out-of-distribution condition was flown by the NCP and another family")
    return finding


def ood_table(results: Path) -> Any:
    """The OOD table of ``results/evals``, None when it holds no static cell out of distribution."""
    from causalnav.errors import DataError
    from causalnav.evaluation.ood_table import build_ood_table

    try:
        table = build_ood_table(results / "evals")
    except DataError:
        return None
    if not any(c != table.reference for p in table.protocols() for c in table.conditions(p)):
        return None
    return table


def ood_findings(results: Path) -> list[Finding]:
    """The OOD finding of a results folder ([] when nothing was flown out of distribution)."""
    table = ood_table(results)
    return [] if table is None else [ood_finding(table)]


def ood_section(report: Any, results: Path, table: Any = None) -> None:
    """The report's section: the table (per protocol) and the verdict's reason; ``table``:
    :func:`ood_table` of ``results`` when already read."""
    from causalnav.report.document import body, demote

    table = ood_table(results) if table is None else table
    if table is None:
        return
    finding = ood_finding(table)
    report.add("## Out of distribution (the follow-up paper's experiment)\n\nChahine et al. (Science "
               "Robotics 2023) trained fly-to-target in a forest and flew it in new scenery, at longer "
               "range and under image perturbations. Here: the static models trained in the forest in "
               f"clear weather. **{finding.claim}: {finding.verdict}** ({finding.reason()}).\n\n"
               + demote(body(table.markdown()), 2, context="out of distribution"))
