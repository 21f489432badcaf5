"""Paired comparisons on the same starts: each formula against a published example, the pairing
of real records by trial seed, and ``table closed-loop --paired`` on real evaluation folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from causalnav.errors import DataError
from causalnav.evaluation.paired import (
    CellComparison,
    PairedCounts,
    Pooled,
    cluster_bootstrap,
    compare_cell,
    holm,
    pair_records,
    unpaired_interval,
)


def records(outcomes: list[int], seed: int = 0) -> list[dict[str, object]]:
    """One record per trial, as ``episodes.jsonl`` keeps them (the episode seed follows the trial)."""
    return [{"seed": seed, "trial": t, "success": bool(s), "episode_seed": 1000 * seed + t}
            for t, s in enumerate(outcomes)]


def test_paired_interval_matches_newcombes_paired_example() -> None:
    # Newcombe (1998), Stat. Med. 17:2635, Table II example (a): 36 / 12 / 2 / 0 pairs, method 10
    table = PairedCounts(36, 12, 2, 0)
    assert table.difference == pytest.approx(0.2)
    low, high = table.interval()
    assert low == pytest.approx(0.0569, abs=5e-4) and high == pytest.approx(0.3404, abs=5e-4)
    # Fagerland, Lydersen & Laake (2017), Statistical Analysis of Contingency Tables, ch. 8
    # (the R package contingencytables' test): 59 / 6 / 16 / 80 -> -0.0621 [-0.1186, -0.0046]
    other = PairedCounts(59, 6, 16, 80)
    assert other.difference == pytest.approx(-0.0621, abs=5e-5)
    assert other.interval() == pytest.approx((-0.1186, -0.0046), abs=5e-5)


def test_mcnemar_matches_agrestis_presidential_approval_example() -> None:
    from statsmodels.stats.contingency_tables import mcnemar

    # Agresti, Categorical Data Analysis (2002) 10.1: approval in two surveys, 794 / 150 / 86 / 570;
    # McNemar z = (86 - 150) / sqrt(236) = -4.17, z^2 = 17.36, p < 0.001
    table = PairedCounts(794, 150, 86, 570)
    chi2 = mcnemar([[794, 150], [86, 570]], exact=False, correction=False).statistic
    assert chi2 == pytest.approx(17.36, abs=0.01)
    assert table.mcnemar() < 1e-4  # the exact test agrees
    assert table.difference == pytest.approx((944 - 880) / 1600)
    assert PairedCounts(10, 0, 0, 5).mcnemar() == 1.0
    # exact binomial on 3 discordant starts all one way: 2 * 0.5**3
    assert PairedCounts(21, 3, 0, 6).mcnemar() == pytest.approx(0.25)


def test_cmh_matches_the_penicillin_rabbits_example() -> None:
    from statsmodels.stats.contingency_tables import StratifiedTable

    # Agresti (1990) p. 233, R's mantelhaen.test example: penicillin given at once or later,
    # cured or died, in 5 strata of dose: X-squared = 3.9286 (continuity corrected), p = 0.0475,
    # common odds ratio 7
    flat = [0, 0, 6, 5, 3, 0, 3, 6, 6, 2, 0, 4, 5, 6, 1, 0, 2, 5, 0, 0]
    strata = [np.array(flat[4 * k:4 * k + 4], dtype=float).reshape(2, 2, order="F") for k in range(5)]
    test = StratifiedTable(strata).test_null_odds(correction=True)
    assert test.statistic == pytest.approx(3.9286, abs=1e-4) and test.pvalue == pytest.approx(0.0475, abs=1e-4)
    assert StratifiedTable(strata).oddsratio_pooled == pytest.approx(7.0)


def test_pooled_cmh_over_starts_is_mcnemar_on_the_summed_discordant_starts() -> None:
    cells = [CellComparison(f"c{k}", "ncp", "cnn", 0, 30, 0, 30, PairedCounts(20, b, c, 30 - 20 - b - c))
             for k, (b, c) in enumerate([(3, 0), (2, 1), (4, 2)])]
    pooled = Pooled("ncp", "cnn", tuple(cells))
    b, c = 9, 3
    from scipy.stats import chi2

    assert pooled.cmh() == pytest.approx(chi2.sf((b - c) ** 2 / (b + c), 1))
    assert pooled.difference == pytest.approx((b - c) / 90)
    assert pooled.interval() == pytest.approx(PairedCounts(60, 9, 3, 18).interval())
    assert pooled.paired and pooled.counts() == (0, 3)


def test_pooling_ten_cells_narrows_the_interval_more_than_twofold() -> None:
    # the static clear cell, ten times: 21 both, 3 only the NCP, 0 only the CNN, 6 neither
    cell = CellComparison("static-clear", "ncp", "cnn", 24, 30, 21, 30, PairedCounts(21, 3, 0, 6))
    single = unpaired_interval(24, 30, 21, 30)
    low, high = Pooled("ncp", "cnn", (cell,) * 10).interval()
    assert single[0] < 0 < single[1]  # 80% against 70% cannot be told apart on its own ...
    assert low > 0  # ... 30 of 300 starts, all for the NCP, can
    assert (high - low) <= (single[1] - single[0]) / 2
    assert cell.interval()[1] - cell.interval()[0] < single[1] - single[0]  # pairing narrows it too


def test_pairs_of_one_start_in_several_cells_are_resampled_together() -> None:
    """One flight of forward standing for five weathers: the five cells' pairs share their
    starts, so pooling them is worth one cell, not five; five cells of other starts narrow it."""
    ncp, fwd = [1] * 20 + [0] * 10, [1] * 6 + [0] * 24
    same = [compare_cell(f"static-{w}", "ncp", records(ncp), "forward", records(fwd)) for w in range(5)]
    one = Pooled("ncp", "forward", same[:1]).interval()
    shared = Pooled("ncp", "forward", tuple(same)).interval()
    assert shared[1] - shared[0] >= 0.8 * (one[1] - one[0])  # not the sqrt(5) narrower of five cells
    other = [compare_cell(f"static-{w}", "ncp", records(ncp, seed=w), "forward", records(fwd, seed=w)) for w in range(5)]
    apart = Pooled("ncp", "forward", tuple(other)).interval()
    assert apart[1] - apart[0] < 0.6 * (one[1] - one[0])
    assert cluster_bootstrap([(0, t, d) for t, d in enumerate([1, -1] * 50)]) == pytest.approx((-0.2, 0.2), abs=0.03)


def test_records_pair_by_trial_seed_and_fall_back_when_the_seeds_differ() -> None:
    table, why = pair_records(records([1, 1, 0, 0]), records([1, 0, 1, 0]))
    assert why == "" and table == PairedCounts(1, 1, 1, 1)
    # a partial cell: only the starts both flew are paired
    table, _ = pair_records(records([1, 1, 0]), records([1, 0, 1, 0, 1]))
    assert table == PairedCounts(1, 1, 1, 0)
    # two runs of one model: each run's start pairs with the other pilot's
    table, _ = pair_records(records([1, 0]) + records([0, 0]), records([0, 0]))
    assert table == PairedCounts(0, 1, 0, 3)
    assert pair_records(records([1, 0]), records([1, 0], seed=7)) == (None, "flown on trial seeds 0 and 7")
    moved = [dict(r, episode_seed=5) for r in records([1, 0])]
    assert "placed different starts" in pair_records(records([1, 0]), moved)[1]
    unpaired = compare_cell("static-clear", "ncp", records([1] * 8 + [0] * 2), "forward", records([0] * 10, seed=3))
    assert unpaired.paired is None and "unpaired (flown on trial seeds 0 and 3)" in unpaired.text()
    assert unpaired.interval() == pytest.approx(unpaired_interval(8, 10, 0, 10))
    assert not Pooled("ncp", "forward", (unpaired,)).paired and "(unpaired," in Pooled("ncp", "forward", (unpaired,)).text()
    with pytest.raises(DataError, match="forward has no finished trial"):
        compare_cell("static-clear", "ncp", records([1]), "forward", [])


def test_holm_adjusts_step_down() -> None:
    # Holm (1979): sorted p 0.01, 0.04, 0.03 over 3 -> 0.03, 0.06, 0.06
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([]) == []


def test_table_closed_loop_paired_names_the_two_seeds(tiny_run: Path, tmp_path: Path) -> None:
    """Real flights: a trained run and ``forward`` on one seed pair; ``forward`` flown on another
    seed into a second folder cannot be paired and ``--paired`` says so."""
    from typer.testing import CliRunner

    from causalnav.cli.main import app

    runner = CliRunner()
    same, other = tmp_path / "same", tmp_path / "other"
    for out, pilot, seed in ((same, str(tiny_run), 0), (same, "forward", 0), (other, str(tiny_run), 0),
                             (other, "forward", 4)):
        result = runner.invoke(app, ["evaluate", "--pilot", pilot, "--trials", "2", "--seed", str(seed),
                                     "--time-limit", "3", "--out", str(out), "--no-progress"])
        assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["table", "closed-loop", str(same), "--paired"], env={"COLUMNS": "300"})
    assert result.exit_code == 0, result.output
    text = (same / "closed_loop_paired.md").read_text()
    assert "## ncp - forward" in text and "paired on 2 starts" in text and "unpaired" not in text.split("##", 1)[1]
    result = runner.invoke(app, ["table", "closed-loop", str(other), "--paired"])
    assert result.exit_code != 0 and isinstance(result.exception, DataError)
    assert "flown on trial seeds 0 and 4" in str(result.exception) and "--seed" in str(result.exception)
    assert not (other / "closed_loop_paired.md").exists()
    # without --paired the same folders still give the table (the findings then say "unpaired")
    assert runner.invoke(app, ["table", "closed-loop", str(other)]).exit_code == 0
