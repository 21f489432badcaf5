"""Two pilots compared on the same starts: per cell and pooled over cells.

Every pilot of an evaluation flies the same starts: trial ``t`` of evaluation seed ``s`` places
the same world, start and target for every pilot (:func:`causalnav.evaluation.config.trial_seeds`),
and its record keeps ``seed``, ``trial`` and the ``episode_seed`` actually flown. Two pilots'
records of one cell are *paired* when they were flown on the same evaluation seeds; each start
then gives one pair of outcomes, counted in a paired 2 x 2 table (both succeed, only the first,
only the second, neither). Where the seeds differ the comparison falls back to two independent
samples and says "unpaired".

Per cell (:class:`CellComparison`): the difference in success with Newcombe's (1998) paired
interval (method 10, from the two Wilson intervals and the pairs' correlation) and McNemar's exact
test; unpaired: Newcombe's hybrid score interval for independent rates and Fisher's exact test.

Pooled over cells (:class:`Pooled`): the difference over every start of every cell (cells weighted
by their starts) with the paired interval of the summed table, and the Cochran-Mantel-Haenszel test
with one stratum per start (a paired start is a 2 x 2 table pilot x outcome with one flight per
row; an unpaired cell is one stratum). With every cell paired that test is McNemar's on the summed
discordant starts; the interval of the summed table is at least as wide as a stratified one.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from causalnav.errors import DataError
from causalnav.evaluation.stats import newcombe_difference, wilson_interval

Record = Mapping[str, Any]


@dataclass(frozen=True)
class PairedCounts:
    """The paired 2 x 2 table of two pilots on shared starts: ``both`` succeed, ``only_a``
    (the first succeeds, the second fails), ``only_b``, ``neither``."""

    both: int
    only_a: int
    only_b: int
    neither: int
    #: ``(seed, trial, difference)`` of every pair (difference 1: only the first succeeded, -1:
    #: only the second, 0: alike), for the bootstrap clustered by start
    starts: tuple[tuple[int, int, int], ...] = field(default=(), compare=False, repr=False)

    @property
    def n(self) -> int:
        return self.both + self.only_a + self.only_b + self.neither

    @property
    def difference(self) -> float:
        """Success of the first minus the second, as a fraction."""
        return (self.only_a - self.only_b) / self.n if self.n else 0.0

    def __add__(self, other: PairedCounts) -> PairedCounts:
        return PairedCounts(self.both + other.both, self.only_a + other.only_a,
                            self.only_b + other.only_b, self.neither + other.neither,
                            self.starts + other.starts)

    def interval(self) -> tuple[float, float]:
        """95% interval of :attr:`difference`: Newcombe (1998, Stat. Med. 17:2635), method 10
        (the Wilson intervals of the two margins, combined with the pairs' correlation phi,
        corrected as Newcombe gives when ``both * neither > only_a * only_b``)."""
        a, b, c, d, n = self.both, self.only_a, self.only_b, self.neither, self.n
        if n == 0:
            return -1.0, 1.0
        p1, p2 = (a + b) / n, (a + c) / n
        l1, u1 = wilson_interval(a + b, n)
        l2, u2 = wilson_interval(a + c, n)
        margins = (a + b) * (c + d) * (a + c) * (b + d)
        cross = a * d - b * c
        corrected = cross - n / 2 if cross > n / 2 else cross if cross < 0 else 0.0
        phi = corrected / math.sqrt(margins) if margins > 0 else 0.0
        low = p1 - p2 - math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2))
        high = p1 - p2 + math.sqrt(max(0.0, (p2 - l2) ** 2 - 2 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2))
        return max(-1.0, low), min(1.0, high)

    def mcnemar(self) -> float:
        """McNemar's exact (binomial) test on the discordant starts: its two-sided p-value."""
        from statsmodels.stats.contingency_tables import mcnemar

        if self.only_a + self.only_b == 0:
            return 1.0
        return float(mcnemar([[self.both, self.only_a], [self.only_b, self.neither]], exact=True).pvalue)


def unpaired_interval(a_successes: int, a_n: int, b_successes: int, b_n: int) -> tuple[float, float]:
    """95% interval of the difference of two independent rates: Newcombe (1998, Stat. Med.
    17:873), method 10, from the two Wilson intervals."""
    return newcombe_difference(a_successes / a_n, wilson_interval(a_successes, a_n),
                               b_successes / b_n, wilson_interval(b_successes, b_n))


def start_key(record: Record) -> tuple[int, int]:
    """The start a record was flown on: (evaluation seed, trial index)."""
    return int(record["seed"]), int(record["trial"])


def trial_seeds_of(records: Iterable[Record]) -> list[int]:
    """The evaluation seeds the records were flown on, sorted."""
    return sorted({int(r["seed"]) for r in records})


def pair_records(a: Sequence[Record], b: Sequence[Record]) -> tuple[PairedCounts | None, str]:
    """The paired table of two pilots' records of one cell, or ``(None, why)`` when they cannot
    be paired: other evaluation seeds, no start in common, or a shared trial that placed a
    different start (other ``episode_seed``). Starts flown by one pilot only are left out; a
    pilot that pools several runs gives one pair per run and start."""
    seeds_a, seeds_b = trial_seeds_of(a), trial_seeds_of(b)
    if seeds_a != seeds_b:
        return None, f"flown on trial seeds {_seeds(seeds_a)} and {_seeds(seeds_b)}"
    by_a: dict[tuple[int, int], list[Record]] = defaultdict(list)
    by_b: dict[tuple[int, int], list[Record]] = defaultdict(list)
    for r in a:
        by_a[start_key(r)].append(r)
    for r in b:
        by_b[start_key(r)].append(r)
    shared = sorted(set(by_a) & set(by_b))
    if not shared:
        return None, "no start flown by both"
    counts = [0, 0, 0, 0]
    starts = []
    for key in shared:
        flown = {r.get("episode_seed") for r in (*by_a[key], *by_b[key])} - {None}
        if len(flown) > 1:
            return None, f"trial {key[1]} of seed {key[0]} placed different starts (episode seeds {sorted(flown)})"
        for ra in by_a[key]:
            for rb in by_b[key]:
                sa, sb = bool(ra["success"]), bool(rb["success"])
                counts[0 if sa and sb else 1 if sa else 2 if sb else 3] += 1
                starts.append((key[0], key[1], int(sa) - int(sb)))
    return PairedCounts(counts[0], counts[1], counts[2], counts[3], tuple(starts)), ""


def p_text(p: float) -> str:
    """``"=0.25"``, or ``"<1e-06"`` below that."""
    return "<1e-06" if p < 1e-6 else f"={p:.2g}"


def _seeds(seeds: Sequence[int]) -> str:
    return str(seeds[0]) if len(seeds) == 1 else "{" + ", ".join(map(str, seeds)) + "}"


@dataclass(frozen=True)
class CellComparison:
    """Pilot ``a`` against pilot ``b`` in one cell (``where``): paired when ``paired`` is set,
    else two independent samples (``why_unpaired`` says why)."""

    where: str
    a: str
    b: str
    a_successes: int
    a_n: int
    b_successes: int
    b_n: int
    paired: PairedCounts | None = None
    why_unpaired: str = ""

    @property
    def n(self) -> int:
        return self.paired.n if self.paired is not None else min(self.a_n, self.b_n)

    @property
    def difference(self) -> float:
        if self.paired is not None:
            return self.paired.difference
        return self.a_successes / self.a_n - self.b_successes / self.b_n

    def interval(self) -> tuple[float, float]:
        if self.paired is not None:
            return self.paired.interval()
        return unpaired_interval(self.a_successes, self.a_n, self.b_successes, self.b_n)

    def p_value(self) -> float:
        """McNemar's exact test (paired) or Fisher's exact test (unpaired), two-sided."""
        if self.paired is not None:
            return self.paired.mcnemar()
        from scipy.stats import fisher_exact

        table = [[self.a_successes, self.a_n - self.a_successes], [self.b_successes, self.b_n - self.b_successes]]
        return float(fisher_exact(table).pvalue)

    def sign(self) -> int:
        """+1 when ``a`` is above ``b`` (the interval excludes 0), -1 below, 0 not apart."""
        low, high = self.interval()
        return 1 if low > 0 else -1 if high < 0 else 0

    def text(self) -> str:
        low, high = self.interval()
        if self.paired is not None:
            t = self.paired
            how = (f"paired on {t.n} starts (both {t.both}, only {self.a} {t.only_a}, only {self.b} "
                   f"{t.only_b}, neither {t.neither}), McNemar p{p_text(self.p_value())}")
        else:
            how = f"unpaired ({self.why_unpaired}), Fisher p{p_text(self.p_value())}"
        return f"{self.a} - {self.b} {100 * self.difference:+.0f} points [{100 * low:+.0f}, {100 * high:+.0f}], {how}"


def compare_cell(where: str, a: str, a_records: Sequence[Record], b: str, b_records: Sequence[Record]) -> CellComparison:
    """``a`` against ``b`` in one cell from their records (paired where :func:`pair_records`
    can); ``DataError`` when either has no record."""
    if not a_records or not b_records:
        raise DataError(f"{where}: {a if not a_records else b} has no finished trial to compare")
    paired, why = pair_records(a_records, b_records)
    return CellComparison(where, a, b, sum(bool(r["success"]) for r in a_records), len(a_records),
                          sum(bool(r["success"]) for r in b_records), len(b_records), paired, why)


def compare_counts(where: str, a: str, a_successes: int, a_n: int, b: str, b_successes: int, b_n: int,
                   why_unpaired: str) -> CellComparison:
    """An unpaired comparison from success counts alone (no per-trial records)."""
    return CellComparison(where, a, b, a_successes, a_n, b_successes, b_n, None, why_unpaired)


@dataclass(frozen=True)
class Pooled:
    """One comparison of ``a`` against ``b`` pooled over its cells."""

    a: str
    b: str
    cells: tuple[CellComparison, ...]

    @property
    def paired(self) -> bool:
        return all(c.paired is not None for c in self.cells)

    def _summed(self) -> PairedCounts:
        total = PairedCounts(0, 0, 0, 0)
        for c in self.cells:
            assert c.paired is not None
            total = total + c.paired
        return total

    @property
    def n(self) -> int:
        return sum(c.n for c in self.cells)

    @property
    def difference(self) -> float:
        """Over every start of every cell (cells weighted by their starts)."""
        if self.paired:
            return self._summed().difference
        return (sum(c.a_successes for c in self.cells) / sum(c.a_n for c in self.cells)
                - sum(c.b_successes for c in self.cells) / sum(c.b_n for c in self.cells))

    def interval(self) -> tuple[float, float]:
        """Newcombe's paired interval of the summed table, widened where needed to the 95%
        bootstrap interval clustered by start (:func:`cluster_bootstrap`: the pairs of one start
        in several cells, e.g. a pilot that does not look standing with one flight for every
        weather, are not independent); unpaired: Newcombe's interval of the summed successes."""
        if self.paired:
            summed = self._summed()
            low, high = summed.interval()
            if len(summed.starts) == summed.n and summed.n:
                b_low, b_high = cluster_bootstrap(summed.starts)
                low, high = min(low, b_low), max(high, b_high)
            return low, high
        return unpaired_interval(sum(c.a_successes for c in self.cells), sum(c.a_n for c in self.cells),
                                 sum(c.b_successes for c in self.cells), sum(c.b_n for c in self.cells))

    def cmh(self) -> float:
        """The Cochran-Mantel-Haenszel test (statsmodels' ``StratifiedTable``) with one stratum
        per paired start (concordant starts carry no information and are left out) and one per
        unpaired cell: its two-sided p-value."""
        import numpy as np
        from statsmodels.stats.contingency_tables import StratifiedTable

        strata = []
        for c in self.cells:
            if c.paired is not None:
                strata += [np.array([[1.0, 0.0], [0.0, 1.0]])] * c.paired.only_a
                strata += [np.array([[0.0, 1.0], [1.0, 0.0]])] * c.paired.only_b
            else:
                strata.append(np.array([[c.a_successes, c.a_n - c.a_successes],
                                        [c.b_successes, c.b_n - c.b_successes]], dtype=float))
        informative = [s for s in strata if s[:, 0].sum() not in (0, s.sum()) and s[0].sum() and s[1].sum()]
        if not informative:
            return 1.0
        return float(StratifiedTable(informative).test_null_odds(correction=False).pvalue)

    def p_value(self) -> float:
        """The pooled test's p-value (:meth:`cmh`)."""
        return self.cmh()

    def sign(self) -> int:
        low, high = self.interval()
        return 1 if low > 0 else -1 if high < 0 else 0

    def counts(self) -> tuple[int, int]:
        """(cells apart, cells with the pooled difference's sign or none at all)."""
        sign = 1 if self.difference >= 0 else -1
        apart = sum(c.sign() != 0 for c in self.cells)
        same = sum((c.difference * sign) > 0 or (c.difference == 0 and self.difference == 0) for c in self.cells)
        return apart, same

    def text(self, unit: str = "cells", brief: bool = False) -> str:
        """``"pooled +18 points [+9, +27] over 10 cells (paired, CMH p=0.001); apart in 6, in the
        same direction in 9"``; ``brief`` leaves out the parenthesis (the report's first screen)."""
        low, high = self.interval()
        apart, same = self.counts()
        unit = unit if len(self.cells) != 1 else unit.removesuffix("s")
        how = "paired" if self.paired else "unpaired"
        test = "" if brief else f" ({how}, {self.n} starts, CMH p{p_text(self.cmh())})"
        return (f"pooled {100 * self.difference:+.0f} points [{100 * low:+.0f}, {100 * high:+.0f}] over "
                f"{len(self.cells)} {unit}{test}; apart in {apart}, in the same direction in {same}")


def cluster_bootstrap(starts: Sequence[tuple[int, int, int]], resamples: int = 4000,
                      seed: int = 0) -> tuple[float, float]:
    """95% percentile interval of the mean paired difference over ``(seed, trial, difference)``
    pairs, resampling whole starts (every pair of one start, in every cell, together)."""
    import numpy as np

    keys: dict[tuple[int, int], int] = {}
    index = np.array([keys.setdefault((s, t), len(keys)) for s, t, _ in starts])
    sums = np.bincount(index, weights=[d for _, _, d in starts], minlength=len(keys))
    counts = np.bincount(index, minlength=len(keys)).astype(float)
    draw = np.random.default_rng(seed).integers(0, len(keys), size=(resamples, len(keys)))
    boot = sums[draw].sum(axis=1) / counts[draw].sum(axis=1)
    low, high = np.percentile(boot, [2.5, 97.5])
    return float(low), float(high)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (family-wise error), statsmodels' ``multipletests``."""
    if not p_values:
        return []
    from statsmodels.stats.multitest import multipletests

    return [float(p) for p in multipletests(list(p_values), alpha=0.05, method="holm")[1]]


def closed_loop_comparisons(table: Any, strict: bool = False) -> list[Pooled]:
    """The pairs of the closed-loop table (:class:`causalnav.evaluation.table.ClosedLoopTable`)
    compared cell by cell and pooled over the cells: every model against ``forward`` and every
    two models (interventions apart). ``strict``: a ``DataError`` naming the two trial seeds
    when two pilots of a cell were flown on different ones (instead of comparing them unpaired)."""
    from causalnav.pilots import BASELINES

    found: dict[tuple[str, str], list[CellComparison]] = {}
    for protocol, world in table.groups():
        rows = table.rows(protocol, world)
        models = [r for r in reversed(rows) if r not in BASELINES]  # the newer families first (ncp)
        pairs = [(a, b) for i, a in enumerate(models) for b in models[i + 1:]] + [(m, "forward") for m in models]
        for cell in table.cells(protocol, world):
            if "+" in cell:
                continue
            for a, b in pairs:
                ea, eb = table.entries.get((protocol, world, cell, a)), table.entries.get((protocol, world, cell, b))
                if ea is None or eb is None or not ea.records or not eb.records:
                    continue
                c = compare_cell(f"{protocol}/{world}/{cell}", a, ea.records, b, eb.records)
                if strict and c.paired is None:
                    raise DataError(
                        f"{c.where}: cannot pair {a} ({', '.join(ea.pilots)}) with {b} ({', '.join(eb.pilots)}): "
                        f"{c.why_unpaired}; evaluate both with the same --seed to pair them, or leave out "
                        "--paired for the unpaired comparisons")
                found.setdefault((a, b), []).append(c)
    return [Pooled(a, b, tuple(cells)) for (a, b), cells in found.items()]


def comparisons_markdown(comparisons: Sequence[Pooled]) -> str:
    """``closed_loop_paired.md``: per pair of pilots, each cell's difference and the pooled one."""
    lines = ["# Closed-loop success, paired on the same starts", "",
             "Per cell, the first pilot's success minus the second's in points, with its 95% interval: "
             "Newcombe's paired interval and McNemar's exact test where both flew the same trial seeds, "
             "else Newcombe's interval for independent rates and Fisher's exact test (\"unpaired\"). "
             "Pooled: over every start of the cells, with the Cochran-Mantel-Haenszel test (one stratum "
             "per start).", ""]
    for p in comparisons:
        lines += [f"## {p.a} - {p.b}", "", p.text(), "", "| Cell | Difference | How |", "|---|---|---|"]
        for c in p.cells:
            low, high = c.interval()
            how = c.text().split("], ", 1)[1]
            lines.append(f"| {c.where} | {100 * c.difference:+.0f} [{100 * low:+.0f}, {100 * high:+.0f}] | {how} |")
        lines.append("")
    return "\n".join(lines)
