"""The findings' verdicts on two success rates and on two means."""

from __future__ import annotations

import pytest

from causalnav.evaluation.stats import wilson_interval
from causalnav.report.findings import (
    CANNOT_TELL,
    CONTRADICTS,
    NO_DATA,
    SUPPORTS,
    Estimate,
    Finding,
    compare,
    rate_difference,
    rate_verdict,
    validation_findings,
)


def rate(label: str, k: int, n: int) -> Estimate:
    lo, hi = wilson_interval(k, n)
    return Estimate(label, k / n if n else 0.0, lo, hi, n)


def test_difference_interval_matches_newcombes_worked_example() -> None:
    # Newcombe (1998), Stat. Med. 17:873, example (a), method 10: 56/70 - 48/80 -> [0.0524, 0.3339]
    low, high = rate_difference(rate("a", 56, 70), rate("b", 48, 80))
    assert low == pytest.approx(0.0524, abs=5e-4)
    assert high == pytest.approx(0.3339, abs=5e-4)


def test_rates_apart_by_their_difference_though_the_intervals_overlap() -> None:
    model, forward = rate("ncp", 30, 30), rate("forward", 24, 30)
    assert model.low < forward.high  # the two 95% intervals overlap ...
    assert rate_verdict(model, forward) == SUPPORTS  # ... the difference's interval excludes 0
    assert rate_verdict(forward, model) == CONTRADICTS


def test_close_or_empty_rates_cannot_be_told_apart() -> None:
    assert rate_verdict(rate("a", 15, 30), rate("b", 13, 30)) == CANNOT_TELL
    assert rate_verdict(rate("a", 0, 0), rate("b", 13, 30)) == NO_DATA
    assert rate_verdict(rate("a", 29, 30), rate("b", 30, 30)) == CANNOT_TELL


def test_compare_needs_every_other_apart() -> None:
    best = rate("ncp", 28, 30)
    assert compare(best, [rate("lstm", 10, 30), rate("cnn", 12, 30)], rates=True) == SUPPORTS
    assert compare(best, [rate("lstm", 10, 30), rate("cnn", 27, 30)], rates=True) == CANNOT_TELL
    assert compare(rate("ncp", 5, 30), [rate("lstm", 25, 30)], rates=True) == CONTRADICTS
    assert compare(best, [], rates=True) == NO_DATA


def test_means_are_apart_only_when_their_intervals_do_not_overlap() -> None:
    ncp = Estimate("ncp", 1.9, 1.4, 2.5, 130)
    assert compare(ncp, [Estimate("lstm", 0.7, 0.5, 1.0, 130)]) == SUPPORTS
    assert compare(ncp, [Estimate("lstm", 1.2, 0.9, 1.5, 130)]) == CANNOT_TELL
    assert compare(ncp, [Estimate("twin", 3.6, 2.8, 4.4, 130)]) == CONTRADICTS


def test_offline_finding_follows_the_validation_tables_verdicts() -> None:
    def row(model: str, beats: str, seeds: int = 2) -> dict[str, object]:
        return {"model": model, "where": "yaw-target/static-forest", "beats": beats, "split": "test",
                "loss": -0.90, "reference": -0.89, "delta": -0.01, "spread": 0.004, "seeds": seeds}

    assert validation_findings([row("ncp", "yes"), row("lstm", "yes")]).verdict == SUPPORTS
    assert validation_findings([row("ncp", "yes"), row("lstm", "no (tie)")]).verdict == CANNOT_TELL
    assert validation_findings([row("ncp", "yes"), row("lstm", "no (worse)")]).verdict == CONTRADICTS
    one = validation_findings([row("ncp", "can't tell (1 seed)", seeds=1)])
    assert one.verdict == CANNOT_TELL and "one seed" in one.evidence[0]
    assert validation_findings([]).verdict == NO_DATA


def test_a_verdict_says_in_how_many_cells_it_holds_and_folds_its_evidence() -> None:
    finding = Finding("NCPs beat the other models", NO_DATA, evidence=["cell a", "cell b", "cell c"],
                      votes=[SUPPORTS, SUPPORTS, CANNOT_TELL, NO_DATA])
    finding.judge()
    assert finding.verdict == CANNOT_TELL
    assert finding.reason() == "supported in 2 of 3 cells, cannot tell apart in 1"
    finding.votes.append(CONTRADICTS)
    finding.judge()
    assert finding.verdict == CONTRADICTS and finding.reason().endswith("contradicted in 1, cannot tell apart in 1")
    assert Finding("x", SUPPORTS, votes=[SUPPORTS], unit="runs").reason() == "supported in 1 of 1 run"
    assert Finding("x", NO_DATA, evidence=["no fog cell was flown"]).reason() == "no fog cell was flown"
    text = finding.markdown()
    assert text.startswith("<details") and text.rstrip().endswith("</details>")
    assert "<summary><b>NCPs beat the other models</b>: <b>contradicts</b>" in text and "- cell b" in text
