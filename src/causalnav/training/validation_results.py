"""The numbers behind the validation table: one :class:`ModelResult` per (task, world, model), read from
the runs' ``summary.json`` files, and the verdict "beats constant?".
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from causalnav.errors import DataError
from causalnav.training.paper_numbers import PAPER_VALIDATION

SUMMARY_FILE = "summary.json"


def _mean(values: Sequence[float]) -> float | None:
    return statistics.fmean(values) if values else None


def _std(values: Sequence[float]) -> float:
    """Sample standard deviation (0 for fewer than two values)."""
    return statistics.stdev(values) if len(values) > 1 else 0.0


def _finite(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


#: The verdict of a model trained with one seed: no spread to judge a difference by.
ONE_SEED = "can't tell (1 seed)"


def _at(values: Sequence[float | None], i: int) -> float | None:
    return values[i] if i < len(values) else None


def verdict(differences: Sequence[float]) -> str:
    """Whether a model beats a constant, from its per-seed loss minus the constant's loss on the
    same windows (negative: the model is better).

    ``"yes"`` when ``mean + std < 0`` (better by more than the spread over seeds), ``"no
    (worse)"`` when ``mean - std > 0``, ``"no (tie)"`` otherwise (within the spread, or equal);
    ``std`` is the sample standard deviation over seeds. One seed has no spread to go by:
    ``"can't tell (1 seed)"`` whatever its sign (its Δ is in the table). ``"-"`` without numbers.
    """
    if not differences:
        return "-"
    if len(differences) == 1:
        return ONE_SEED
    m, sd = statistics.fmean(differences), _std(differences)
    if m + sd < 0:
        return "yes"
    if m - sd > 0:
        return "no (worse)"
    return "no (tie)"


@dataclass(frozen=True)
class ModelResult:
    """Our result for one (task, world, model): one entry per seed in every tuple.

    ``losses``: best validation loss; ``test_losses``: the best checkpoint's test loss (``None``
    where the run's dataset has no test split or the run has not ended); ``untrained``: the
    untrained model's validation loss; ``constant_val``/``constant_test``: the best constant
    direction's loss on the same windows; ``straight_val``/``straight_test``: "straight ahead"'s;
    ``val_windows``, ``val_episodes``, ``test_windows``, ``test_episodes``, ``val_stride``: what
    each number was measured on; ``run_datasets``: each seed's dataset id.
    """

    task: str
    world: str
    model: str
    seeds: tuple[int, ...]
    losses: tuple[float, ...]
    unfinished: int = 0
    datasets: tuple[str, ...] = ()
    test_losses: tuple[float | None, ...] = ()
    untrained: tuple[float | None, ...] = ()
    constant_val: tuple[float | None, ...] = ()
    constant_test: tuple[float | None, ...] = ()
    straight_val: tuple[float | None, ...] = ()
    straight_test: tuple[float | None, ...] = ()
    val_windows: tuple[int | None, ...] = ()
    val_episodes: tuple[int | None, ...] = ()
    test_windows: tuple[int | None, ...] = ()
    test_episodes: tuple[int | None, ...] = ()
    val_stride: tuple[int | None, ...] = ()
    run_datasets: tuple[str, ...] = ()

    @property
    def mean(self) -> float:
        return statistics.fmean(self.losses)

    @property
    def std(self) -> float:
        """Sample standard deviation over seeds (0 for one seed)."""
        return _std(self.losses)

    @property
    def paper(self) -> tuple[float, float] | None:
        return PAPER_VALIDATION.get(self.task, {}).get(self.world, {}).get(self.model)

    @property
    def tests(self) -> list[float]:
        """The test losses of the seeds that have one."""
        return [t for t in self.test_losses if t is not None]

    @property
    def all_tested(self) -> bool:
        """Every seed has a test loss (then the verdict is taken on the test split)."""
        return bool(self.test_losses) and len(self.tests) == len(self.losses)

    def references(self) -> list[str | None]:
        """Per seed, the constant the model is judged against: ``"constant"`` (fitted on the
        training split) or ``"straight"`` (straight ahead), whichever scored the lower
        *validation* loss on that run's windows (neither uses an image; the test split never
        chooses); ``None`` where the run recorded neither."""
        refs: list[str | None] = []
        for i in range(len(self.losses)):
            fitted, straight = _at(self.constant_val, i), _at(self.straight_val, i)
            if fitted is None and straight is None:
                refs.append(None)
            elif straight is None or (fitted is not None and fitted <= straight):
                refs.append("constant")
            else:
                refs.append("straight")
        return refs

    def deltas(self, split: str) -> list[float]:
        """Per seed, the model's loss minus the reference constant's (:meth:`references`) on the
        same ``"val"`` or ``"test"`` windows (seeds without both numbers left out)."""
        ours = self.losses if split == "val" else self.test_losses
        out = []
        for i, (loss, ref) in enumerate(zip(ours, self.references(), strict=False)):
            base = None if ref is None else _at(getattr(self, f"{ref}_{split}"), i)
            if loss is not None and base is not None:
                out.append(loss - base)
        return out

    @property
    def verdict_split(self) -> str:
        """The split the verdict is taken on: test when every seed has one, else val."""
        return "test" if self.all_tested and len(self.deltas("test")) == len(self.losses) else "val"

    @property
    def beats_constant(self) -> str:
        """:func:`verdict` on :attr:`verdict_split`."""
        return verdict(self.deltas(self.verdict_split))


def read_summaries(runs_dir: str | Path) -> list[dict[str, Any]]:
    """Every run summary under ``runs_dir`` (searched recursively), each with its ``run_dir``."""
    root = Path(runs_dir)
    if not root.is_dir():
        raise DataError(f"runs folder {str(root)!r} does not exist; give the --out of causalnav train")
    summaries = []
    for path in sorted(root.rglob(SUMMARY_FILE)):
        try:
            summary = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise DataError(f"run summary {str(path)!r} cannot be read ({err}); delete it or "
                            "rerun that training") from err
        missing = [k for k in ("task", "world", "model", "seed", "best_val_loss") if k not in summary]
        if missing:
            raise DataError(f"run summary {str(path)!r} lacks {missing}; it was not written by "
                            "causalnav train")
        summary["run_dir"] = str(path.parent)
        summaries.append(summary)
    return summaries


def read_results(runs_dir: str | Path) -> dict[tuple[str, str, str], ModelResult]:
    """The runs under ``runs_dir`` as results keyed by (task, world, model).

    Runs whose best validation loss is missing or not finite (no epoch finished) are skipped;
    summaries written before test splits and constants simply lack those numbers. Raises
    ``DataError`` when the folder holds no usable run.
    """
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for s in read_summaries(runs_dir):
        loss = s["best_val_loss"]
        if loss is None or not math.isfinite(float(loss)):
            continue
        groups.setdefault((str(s["task"]), str(s["world"]), str(s["model"])), []).append(s)
    if not groups:
        raise DataError(f"no finished training run under {str(runs_dir)!r} (no summary.json with a "
                        "best validation loss); run causalnav train --out there first")
    results: dict[tuple[str, str, str], ModelResult] = {}
    for key, runs in groups.items():
        runs.sort(key=lambda s: int(s["seed"]))

        def numbers(name: str, runs: list[dict[str, Any]] = runs) -> tuple[float | None, ...]:
            return tuple(_finite(s.get(name)) for s in runs)

        def counts(name: str, runs: list[dict[str, Any]] = runs) -> tuple[int | None, ...]:
            return tuple(None if s.get(name) is None else int(s[name]) for s in runs)

        results[key] = ModelResult(
            task=key[0], world=key[1], model=key[2],
            seeds=tuple(int(s["seed"]) for s in runs),
            losses=tuple(float(s["best_val_loss"]) for s in runs),
            unfinished=sum(1 for s in runs if not s.get("finished", True)),
            datasets=tuple(sorted({str(s.get("dataset_id", "")) for s in runs} - {""})),
            test_losses=numbers("test_loss"), untrained=numbers("untrained_val_loss"),
            constant_val=numbers("constant_val_loss"), constant_test=numbers("constant_test_loss"),
            straight_val=numbers("straight_val_loss"), straight_test=numbers("straight_test_loss"),
            val_windows=counts("val_windows"), val_episodes=counts("val_episodes"),
            test_windows=counts("test_windows"), test_episodes=counts("test_episodes"),
            val_stride=counts("val_stride"),
            run_datasets=tuple(str(s.get("dataset_id", "")) for s in runs),
        )
    return results
