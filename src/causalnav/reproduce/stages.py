"""The last two stages of ``reproduce``: the analysis of the trained runs, and the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def _held_out(path: Path) -> int:
    """The first episode of the test split (else of the validation split) of a dataset."""
    from causalnav.data.reader import open_dataset

    ds = open_dataset(path)
    for split in ("test", "val", "train"):
        try:
            entries = ds.split(split)
        except Exception:  # an older dataset without this split
            continue
        if entries:
            return entries[0].slot
    return ds.entries[0].slot


def _held_out_split(path: Path) -> str:
    from causalnav.data.reader import open_dataset

    ds = open_dataset(path)
    try:
        return "test" if ds.split("test") else "val"
    except Exception:  # an older dataset without a test split
        return "val"


def analysis_items(plan: Any) -> list[tuple[str, Path, Any]]:
    """``(kind, out folder, config)`` of every analysis the plan asks for."""
    from causalnav.analysis.attention_eval import AttentionConfig
    from causalnav.analysis.causal import CAUSAL_MODELS
    from causalnav.analysis.causal_report import CausalConfig
    from causalnav.analysis.explain import ExplainConfig

    a = plan.preset.analysis
    root = plan.out / "analysis"
    items: list[tuple[str, Path, Any]] = []
    for ds in plan.datasets:
        runs = tuple(r.path for r in plan.runs if r.dataset == ds and (r.path / "best.ckpt").is_file())
        if not runs:
            continue
        name = ds.path.name
        out = root / "explain" / name
        items.append(("explain", out, ExplainConfig(runs=runs, data=ds.path, episode=_held_out(ds.path),
                                                   out=out, frames=a.frames, progress=False)))
        out = root / "attention" / name
        items.append(("attention", out, AttentionConfig(runs=runs, data=ds.path, out=out,
                                                       split=_held_out_split(ds.path),
                                                       weathers=a.weathers, max_frames=a.attention_frames,
                                                       seed=plan.preset.seed, progress=False)))
        for run in plan.runs:
            if run.dataset == ds and run.model in CAUSAL_MODELS and (run.path / "best.ckpt").is_file():
                out = root / "causal" / f"{name}-{run.model}-seed{run.seed}"
                items.append(("causal", out, CausalConfig(run=run.path, out=out)))
        # the same saliency on a closed-loop flight of the runs (evaluate --video wrote it)
        flights = sorted((plan.out / "evals").glob(f"{plan.runs[0].model}-seed*-{ds.task}-{ds.world}/"
                                                    f"{ds.protocol}/{ds.world}/{ds.task}-clear/flights"))
        if flights and (flights[0] / "manifest.json").is_file():
            from causalnav.data.reader import open_dataset

            entries = open_dataset(flights[0]).entries
            if entries:
                out = root / "explain" / f"{name}-closed-loop"
                items.append(("explain", out, ExplainConfig(runs=runs, data=flights[0], episode=entries[0].slot,
                                                           out=out, frames=a.frames, progress=False)))
    return items


def _done(kind: str, out: Path) -> bool:
    from causalnav.analysis.attention_eval import SKIPPED_FILE

    marker = {"explain": "*-figure.png", "attention": "attention.csv", "causal": "causal.npz"}[kind]
    return out.is_dir() and (any(out.glob(marker)) or (out / SKIPPED_FILE).is_file())


def stage_analysis(plan: Any, view: Any) -> None:
    """Saliency figures and videos, attention tables, causal coefficients (each reused when its
    files exist)."""
    import warnings

    from causalnav.analysis.attention_eval import (
        SKIPPED_FILE,
        NoTargetFramesError,
        attention_on_target,
    )
    from causalnav.analysis.causal_report import causal_report
    from causalnav.analysis.explain import explain
    from causalnav.files import write_atomic

    items = analysis_items(plan)
    advance = view.stage("analysis", len(items), "items")
    run = {"explain": explain, "attention": attention_on_target, "causal": causal_report}
    for kind, out, config in items:
        if not _done(kind, out):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # e.g. a run flown on a world it was not trained in
                try:
                    run[kind](config)
                except NoTargetFramesError as err:  # e.g. hiking: its markers are rarely 4 px wide
                    out.mkdir(parents=True, exist_ok=True)
                    # atomic: the file marks the item done (:func:`_done`)
                    write_atomic(out / SKIPPED_FILE, f"Skipped: {err}\n")
                    view.log(f"analysis: {kind} of {out.name} skipped: {err}")
        advance(1)
    view.done("analysis")


def stage_report(plan: Any, view: Any, seconds: dict[str, float], total: dict[str, float]) -> Path:
    from causalnav.report import build_report

    advance = view.stage("report", 1, "report")
    path = build_report(plan.out, seconds, total)
    advance(1)
    return path
