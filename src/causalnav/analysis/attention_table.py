"""The attention-on-target results: the per-frame scores (:class:`AttentionScores`), the table
of runs x weathers beside its references (:class:`AttentionTable`, :func:`build_table`), and the
files :func:`causalnav.analysis.attention_eval.attention_on_target` writes (:func:`write_outputs`:
``attention.md``, ``attention.csv``, ``attention.json``, ``attention_scores.npz`` and the
histogram of :func:`plot_histograms`).

Score = (share of saliency mass inside the target's mask) / (share of the image the mask
covers); 1 = a uniform map, the mask itself scores the maximum.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.files import write_csv

if TYPE_CHECKING:
    from rich.table import Table

UNIFORM_LABEL, MASK_LABEL, ANY_WEATHER = "uniform map (reference)", "mask itself (maximum)", "any"
CSV_COLUMNS = ("model", "run", "weather", "mean", "ci_lo", "ci_hi", "median", "frames", "reference")


@dataclass(frozen=True)
class AttentionRow:
    """One row: a run (``model`` = its label) or a reference under one weather.

    ``mean``, ``ci_lo``, ``ci_hi``: the mean score and its 95% bootstrap interval; ``median``;
    ``frames``: frames scored; ``reference``: True for the uniform-map and mask rows.
    """

    model: str
    run: str
    weather: str
    mean: float
    ci_lo: float
    ci_hi: float
    median: float
    frames: int
    reference: bool = False


@dataclass(frozen=True, eq=False)
class AttentionScores:
    """Per-frame scores.

    Attributes:
        labels: ``(R,)`` run labels; weathers: ``(W,)`` weather ids.
        scores: ``float64 (R, W, K)``, ``nan`` where a map was all zero.
        slots, records: ``int64 (K,)``: the scored frames (episode slot, record index).
        mask_pixels: ``int64 (K,)`` target pixels (undilated).
        uniform, mask: ``float64 (K,)`` the two references' scores.
        sampled: records re-rendered (visible target or not).
        reproduction_error: the largest per-episode mean |recorded - re-rendered|, 0..255.
    """

    labels: tuple[str, ...]
    weathers: tuple[str, ...]
    scores: NDArray[np.float64]
    slots: NDArray[np.int64]
    records: NDArray[np.int64]
    mask_pixels: NDArray[np.int64]
    uniform: NDArray[np.float64]
    mask: NDArray[np.float64]
    sampled: int
    reproduction_error: float

    def save_npz(self, path: Path) -> Path:
        """Write every field (no pickles)."""
        np.savez_compressed(path, labels=np.array(self.labels), weathers=np.array(self.weathers),
                            scores=self.scores, slots=self.slots, records=self.records,
                            mask_pixels=self.mask_pixels, uniform=self.uniform, mask=self.mask,
                            sampled=np.array(self.sampled),
                            reproduction_error=np.array(self.reproduction_error))  # fmt: skip
        return path


@dataclass(frozen=True, eq=False)
class AttentionTable:
    """The rows (runs x weathers, then the two references) and the settings they came from."""

    rows: tuple[AttentionRow, ...]
    settings: dict[str, Any]

    def markdown(self) -> str:
        """A Markdown table with a header saying what was scored and how to read it."""
        s = self.settings
        lines = [
            "# Attention on the target",
            "",
            f"Dataset `{s['data']}`, split `{s['split']}`: {s['scored']} frames with the target "
            f"visible (>= {s['min_pixels']} px) of {s['sampled']} sampled (seed {s['seed']}); "
            f"saliency `{s['method']}`, mask dilated by {s['dilate']} px.",
            "",
            "Score = share of saliency mass inside the target's mask / share of the image the "
            "mask covers: 1 = no preference (uniform map), higher = on the target, 0 = never "
            "on it; the mask itself scores the maximum. Mean with 95% bootstrap interval. "
            "`<model> untrained`: the same architecture with fresh weights on the same frames "
            "(first weather): a saturated red cube lifts even a random conv head above 1, so a "
            "trained model's score is read against its untrained twin (VisualBackProp reads only "
            "the conv head, which every family initialises alike from the seed, so with it the "
            "twins agree).",
            "",
            "| model | weather | mean | 95% interval | median | frames |",
            "|---|---|---:|---:|---:|---:|",
        ]
        for row in self.rows:
            name = f"*{row.model}*" if row.reference else row.model
            lines.append(f"| {name} | {row.weather} | {_fmt(row.mean)} | "
                         f"[{_fmt(row.ci_lo)}, {_fmt(row.ci_hi)}] | {_fmt(row.median)} | "
                         f"{row.frames} |")  # fmt: skip
        return "\n".join(lines) + "\n"

    def write_csv(self, path: Path) -> Path:
        """One line per row, :data:`CSV_COLUMNS`."""
        return write_csv(path, CSV_COLUMNS, (asdict(row) for row in self.rows))

    def rich_table(self) -> Table:
        """The same rows as a rich table for the console."""
        from rich.table import Table

        table = Table(title=f"attention on the target ({self.settings['scored']} frames, "
                            f"split {self.settings['split']})")  # fmt: skip
        for name, justify in (("model", "left"), ("weather", "left"), ("mean", "right"),
                              ("95% interval", "right"), ("median", "right"), ("frames", "right")):
            table.add_column(name, justify=justify)  # type: ignore[arg-type]
        for row in self.rows:
            table.add_row(row.model, row.weather, _fmt(row.mean),
                          f"[{_fmt(row.ci_lo)}, {_fmt(row.ci_hi)}]", _fmt(row.median),
                          str(row.frames), style="dim" if row.reference else None)  # fmt: skip
        return table


def _fmt(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.2f}" if abs(x) < 1000 else f"{x:.0f}"


def build_table(scores: AttentionScores, run_paths: list[str], settings: dict[str, Any],
                resamples: int = 2000, seed: int = 0,
                untrained: dict[str, NDArray[np.float64]] | None = None) -> AttentionTable:
    """Rows per run x weather (in that order), the two reference rows, and a reference row per
    model family untrained (on the first weather)."""
    from causalnav.analysis.attention import bootstrap_mean

    def row(model: str, run: str, weather: str, values: NDArray[np.float64],
            reference: bool = False) -> AttentionRow:
        stat = bootstrap_mean(values, resamples=resamples, seed=seed)
        finite = values[np.isfinite(values)]
        median = float(np.median(finite)) if len(finite) else float("nan")
        return AttentionRow(model, run, weather, stat.mean, stat.lo, stat.hi, median, stat.n,
                            reference)

    rows = [row(label, run, weather, scores.scores[r, w])
            for r, (label, run) in enumerate(zip(scores.labels, run_paths, strict=True))
            for w, weather in enumerate(scores.weathers)]  # fmt: skip
    rows.append(row(UNIFORM_LABEL, "", ANY_WEATHER, scores.uniform, reference=True))
    rows.append(row(MASK_LABEL, "", ANY_WEATHER, scores.mask, reference=True))
    for family, values in (untrained or {}).items():
        rows.append(row(f"{family} untrained", "", scores.weathers[0], values, reference=True))
    return AttentionTable(tuple(rows), settings)


def write_outputs(table: AttentionTable, scores: AttentionScores, out: Path) -> dict[str, Path]:
    """Write ``attention.md/.csv/.json``, ``attention_scores.npz`` and ``attention_hist.png``."""
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "markdown": out / "attention.md",
        "csv": out / "attention.csv",
        "json": out / "attention.json",
        "scores": out / "attention_scores.npz",
        "histogram": out / "attention_hist.png",
    }
    files["markdown"].write_text(table.markdown())
    table.write_csv(files["csv"])
    doc = {"settings": table.settings, "rows": [asdict(r) for r in table.rows]}
    files["json"].write_text(json.dumps(doc, indent=2, allow_nan=True) + "\n")
    scores.save_npz(files["scores"])
    plot_histograms(scores, files["histogram"])
    return files


def plot_histograms(scores: AttentionScores, path: Path, floor: float | None = None) -> Path:
    """Per-frame score histograms: one panel per run, one step histogram per weather, log x;
    the mask's scores (the maximum) in grey, the uniform map's 1 as a dashed line. Scores below
    ``floor`` (including 0: no saliency on the target) are drawn at ``floor`` (None: the lowest
    positive score, at least 1e-3 and at most 0.1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    finite = scores.scores[np.isfinite(scores.scores)]
    if floor is None:
        positive = finite[finite > 0]
        floor = float(np.clip(positive.min() / 1.5, 1e-3, 0.1)) if len(positive) else 0.1
    top = max(float(np.nanmax(scores.mask)), float(finite.max(initial=1.0)), 2.0) * 1.2
    bins = np.geomspace(floor, top, 40)
    runs = len(scores.labels)
    fig, axes = plt.subplots(runs, 1, figsize=(7.0, 0.8 + 1.9 * runs), squeeze=False,
                             sharex=True, constrained_layout=True)  # fmt: skip
    for r, label in enumerate(scores.labels):
        ax = axes[r, 0]
        ax.hist(np.clip(scores.mask, floor, None), bins=bins, color="0.85", label="mask itself (max)")
        for w, weather in enumerate(scores.weathers):
            values = scores.scores[r, w]
            values = values[np.isfinite(values)]
            ax.hist(np.clip(values, floor, None), bins=bins, histtype="step", linewidth=1.5,
                    label=f"{weather} (mean {values.mean():.2g})" if len(values) else weather)
        ax.axvline(1.0, color="black", linestyle="--", linewidth=1.0, label="uniform map (1)")
        ax.set_xscale("log")
        ax.set_ylabel("frames")
        ax.set_title(label, fontsize=10, loc="left")
        ax.legend(fontsize=7, loc="upper left")
    axes[-1, 0].set_xlabel("attention-on-target score (log scale)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
