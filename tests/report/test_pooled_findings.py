"""The closed-loop verdicts taken on paired comparisons pooled over cells (Holm where a claim is
about every cell), on tables of records shaped as ``episodes.jsonl`` keeps them."""

from __future__ import annotations

import pytest

from causalnav.evaluation.table import ClosedLoopTable, Entry
from causalnav.report.findings import (
    CANNOT_TELL,
    CONTRADICTS,
    NO_DATA,
    SUPPORTS,
    USE_CLAIM,
    Finding,
    closed_loop_findings,
    combine,
    recovery_findings,
)

STATIC = ("static-clear", "static-detour-clear", "static-fog", "static-light-rain", "static-heavy-rain")


def entry(pilot: str, outcomes: list[int], seed: int = 0) -> Entry:
    records = tuple({"pilot": pilot, "seed": seed, "trial": t, "success": bool(s), "episode_seed": 1000 * seed + t}
                    for t, s in enumerate(outcomes))
    return Entry(sum(outcomes), len(outcomes), (pilot,), records=records)


def outcomes(both: int, only_first: int, only_second: int, neither: int) -> tuple[list[int], list[int]]:
    """Two pilots' outcomes on the same starts with the given paired table."""
    first = [1] * both + [1] * only_first + [0] * only_second + [0] * neither
    second = [1] * both + [0] * only_first + [1] * only_second + [0] * neither
    return first, second


def table_of(cells: dict[str, tuple[list[int], list[int]]], forward: list[int] | None = None,
             forward_seed: int = 0) -> ClosedLoopTable:
    """NCP and CNN (and ``forward``) in each cell, under two protocols' worth of cells."""
    table = ClosedLoopTable()
    for name, (ncp, cnn) in cells.items():
        protocol, cell = name.split("/")
        table.entries[(protocol, "forest", cell, "ncp")] = entry("ncp-seed0", ncp)
        table.entries[(protocol, "forest", cell, "cnn")] = entry("cnn-seed0", cnn)
        if forward is not None:
            table.entries[(protocol, "forest", cell, "forward")] = entry("forward", forward, forward_seed)
    return table


def ten_cells(odd: tuple[int, int, int, int], usual: tuple[int, int, int, int] = (12, 3, 3, 12)) -> dict[str, tuple[list[int], list[int]]]:
    """Ten cells, the first with the ``odd`` paired table; each cell's outcomes rotated by 3
    starts, so that the starts where the pilots differ are other ones in every cell."""
    names = [f"{p}/{c}" for p in ("paper", "free") for c in STATIC]
    cells = {}
    for k, name in enumerate(names):
        first, second = outcomes(*(odd if k == 0 else usual))
        cells[name] = (first[3 * k:] + first[:3 * k], second[3 * k:] + second[:3 * k])
    return cells


def by_claim(found: list[Finding]) -> dict[str, Finding]:
    return {f.claim.split()[0] + (" use" if f.claim == USE_CLAIM else ""): f for f in found}


def test_a_flip_of_three_starts_in_one_cell_of_ten_cannot_be_told_apart() -> None:
    """Two pilots alike in nine cells; in the tenth the CNN reaches the target on 3 of 30 starts
    where the NCP does not: pooled over the 300 starts, cannot tell apart (not contradicts)."""
    beat = closed_loop_findings(table_of(ten_cells((12, 0, 3, 15))))[0]
    assert beat.verdict == CANNOT_TELL
    assert beat.reason().startswith("pooled -1 points [") and "over 10 cells (paired, 300 starts" in beat.reason()
    assert beat.reason().endswith("apart in 0, in the same direction in 1")


def test_one_cell_apart_by_chance_is_a_cell_result_not_the_claims_verdict() -> None:
    """One cell of ten where 7 of 30 starts all go the CNN's way (McNemar p = 0.016 there): the
    old rule (any cell contradicts) said "contradicts"; pooled, and after Holm over the cells, it
    cannot tell."""
    found = closed_loop_findings(table_of(ten_cells((12, 0, 7, 11))))
    beat, robust = found[0], found[2]
    assert combine(beat.votes) == CONTRADICTS and beat.votes.count(CONTRADICTS) == 1
    assert beat.verdict == CANNOT_TELL and "apart in 1," in beat.reason()
    # the fog and rain cells (6 of them, the odd cell is clear): an every-cell claim, not apart in any
    assert robust.every_cell and robust.verdict == CANNOT_TELL
    assert "claimed in every cell: apart in its favour in 0 of 6" in robust.reason()
    # the same odd cell among the fog cells: against the claim there, but not after Holm's correction
    table = table_of({"paper/static-fog": outcomes(12, 0, 7, 11),
                      **{f"free/{c}": outcomes(12, 3, 3, 12) for c in STATIC}})
    robust = closed_loop_findings(table)[2]
    assert robust.verdict == CANNOT_TELL
    assert "against it in 1 (0 after Holm's correction over the 4 cells)" in robust.reason()
    # alone, the cell is a contradiction
    alone = closed_loop_findings(table_of({"paper/static-fog": outcomes(12, 0, 7, 11)}))[2]
    assert alone.verdict == CONTRADICTS


def test_pooling_tells_apart_what_no_single_cell_can() -> None:
    """The issue's static clear cell (NCP 80%, CNN 70%, 3 discordant starts all the NCP's) in each
    of ten cells: no cell is apart, pooled the NCP is ahead."""
    beat = closed_loop_findings(table_of(ten_cells((21, 3, 0, 6), usual=(21, 3, 0, 6))))[0]
    assert beat.votes == [CANNOT_TELL] * 10
    assert beat.verdict == SUPPORTS
    assert beat.reason().startswith("pooled +10 points [+") and "apart in 0, in the same direction in 10" in beat.reason()


def test_the_networks_use_their_images_pooled_and_unpaired_fallback() -> None:
    cells = ten_cells((20, 4, 0, 6), usual=(20, 4, 0, 6))
    forward = [1] * 4 + [0] * 26
    use = by_claim(closed_loop_findings(table_of(cells, forward)))["The use"]
    assert use.verdict == SUPPORTS and len(use.pooled) == 2  # the NCP and the CNN, each pooled
    assert "NCP - forward pooled +67 points [+" in use.reason()
    assert "over 10 cells (paired, 300 starts, CMH p<1e-06); apart in 10, in the same direction in 10" in use.reason()
    assert "CNN - forward pooled +53 points [" in use.reason()
    assert all("paired on 30 starts" in e for e in use.evidence)
    # forward flown on another trial seed: never paired silently
    use = by_claim(closed_loop_findings(table_of(cells, forward, forward_seed=5)))["The use"]
    assert use.verdict == SUPPORTS and "(unpaired," in use.reason()
    assert all("unpaired (flown on trial seeds 0 and 5)" in e for e in use.evidence)
    # a model worse than forward everywhere, pooled: contradicts
    worse = table_of({"paper/static-clear": outcomes(2, 0, 0, 28)}, forward=[1] * 20 + [0] * 10)
    assert by_claim(closed_loop_findings(worse))["The use"].verdict == CONTRADICTS


def test_dagger_rounds_join_the_use_claim_from_counts() -> None:
    from causalnav.dagger.table import Row

    use = Finding(USE_CLAIM, NO_DATA, unit="model x cell pairs")
    rows = [Row("DAgger round 2", 2, "static-clear", 24, 30, {}), Row("forward", None, "static-clear", 3, 30, {})]
    recovery_findings(use, [("ncp", rows)])
    assert use.verdict == SUPPORTS and "counts, not trials" in use.evidence[0]
    assert use.reason().startswith("pooled +70 points [") and "over 1 cell (unpaired" in use.reason()


def test_attention_scores_on_the_same_frames_are_compared_frame_by_frame() -> None:
    """Two runs scored on the same frames: frames differ far more than the runs do, so the two
    means' intervals overlap (no verdict), while the per-frame differences tell them apart."""
    import numpy as np

    from causalnav.analysis.attention import bootstrap_mean
    from causalnav.report.findings import attention_findings

    rng = np.random.default_rng(3)
    rows = []
    for group in ("static, Clear-v0", "static, Fog-v0"):
        frames = rng.lognormal(0.5, 0.6, size=150)  # how easy each frame is, shared by both runs
        for family, shift in (("ncp", 0.15), ("cnn", 0.0)):
            scores = frames + shift + rng.normal(0, 0.05, size=150)
            mean, low, high, n = bootstrap_mean(scores, seed=0)
            rows.append({"family": family, "label": f"{family}/seed0", "group": group, "mean": mean,
                         "low": low, "high": high, "n": n, "scores": list(scores)})
    unpaired = attention_findings([{k: v for k, v in r.items() if k != "scores"} for r in rows])
    assert unpaired.verdict == CANNOT_TELL and not unpaired.pooled
    paired = attention_findings(rows)
    assert paired.verdict == SUPPORTS and len(paired.pooled) == 1
    assert paired.reason().startswith("pooled +0.15 [") and "over 2 groups (paired on 300 frames" in paired.reason()
    assert "apart in 2, in the same direction in 2" in paired.reason()
    # the CNN ahead on the same frames: contradicts
    swapped = [dict(r, family="cnn" if r["family"] == "ncp" else "ncp") for r in rows]
    assert attention_findings(swapped).verdict == CONTRADICTS


def test_the_stratified_bootstrap_leaves_out_the_spread_between_groups() -> None:
    import numpy as np

    from causalnav.evaluation.paired_means import paired_bootstrap

    rng = np.random.default_rng(0)
    one = rng.normal(0.5, 1.0, size=400)
    mean, low, high, p = paired_bootstrap([one])
    assert mean == pytest.approx(one.mean()) and p == pytest.approx(2 / 4001)  # no resample reached 0
    half = 1.96 * one.std(ddof=1) / np.sqrt(400)  # the normal interval of a mean
    assert low == pytest.approx(mean - half, abs=0.02) and high == pytest.approx(mean + half, abs=0.02)
    groups = [rng.normal(-2.0, 0.1, size=100), rng.normal(2.0, 0.1, size=100)]
    _, low, high, _ = paired_bootstrap(groups)
    assert high - low < 0.05  # resampled within groups: only the 0.1 spread inside each counts
    assert paired_bootstrap([]) == (0.0, -np.inf, np.inf, 1.0)
