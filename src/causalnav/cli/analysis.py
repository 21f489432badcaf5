"""`causalnav explain`, `causalnav attention`, `causalnav causal`: what the networks look at, and why."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

RUN_HELP = "Run folder (runs/<task>-<world>/<model>/seed<k>) or checkpoint file"


def explain_command(
    run: Annotated[list[Path], typer.Option("--run", "-r", help=f"{RUN_HELP}; repeat for several (one column/row each).")],
    data: Annotated[Path, typer.Option("--data", "-d", help="Dataset folder, or an evaluation cell's flights/ folder (causalnav evaluate --video N).")],
    episode: Annotated[int, typer.Option("--episode", "-e", help="Episode slot (flights/: the trial number).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for episode<K>-saliency.mp4, -figure.png, -maps.npz.")],
    frames: Annotated[int, typer.Option(help="Columns of the Figure-1 layout, evenly spaced over the flight.")] = 6,
    method: Annotated[str, typer.Option(help="Saliency: visual-backprop (the paper's) or integrated-gradients.")] = "visual-backprop",
    fps: Annotated[float | None, typer.Option(help="Video frame rate (default: the control rate, real time).")] = None,
    scale: Annotated[int, typer.Option(help="Video tile upscale (0: to about 256 px).")] = 0,
    progress: Annotated[bool, typer.Option(help="Show progress bars.")] = True,
) -> None:
    """Saliency video, Figure-1 layout and maps of one flight, for each run."""
    from rich.console import Console

    from causalnav.analysis.explain import ExplainConfig, explain

    result = explain(ExplainConfig(runs=tuple(run), data=data, episode=episode, out=out,
                                   frames=frames, method=method, fps=fps, scale=scale,
                                   progress=progress))  # fmt: skip
    Console().print(
        f"episode {episode} ({result.length} frames, {len(result.labels)} runs: "
        f"{', '.join(result.labels)}): wrote {result.video}, {result.figure}, {result.maps}"
    )


def attention_command(
    run: Annotated[list[Path], typer.Option("--run", "-r", help=f"{RUN_HELP}; repeat for several.")],
    data: Annotated[Path, typer.Option("--data", "-d", help="Dataset folder (or a flights/ folder with --split all).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for attention.md/.csv/.json, attention_scores.npz, attention_hist.png.")],
    split: Annotated[str, typer.Option(help="train, val, test (held out) or all.")] = "test",
    weather: Annotated[list[str] | None, typer.Option("--weather", "-w", help="Weather applied to the clear re-render; repeatable (default: clear, fog, light-rain, heavy-rain).")] = None,
    max_frames: Annotated[int | None, typer.Option(help="Re-render at most this many records (seeded sample); only those with the target visible are scored.")] = 1000,
    seed: Annotated[int, typer.Option(help="Seed of the frame sample and of the bootstrap.")] = 0,
    method: Annotated[str, typer.Option(help="Saliency: visual-backprop or integrated-gradients.")] = "visual-backprop",
    dilate: Annotated[int, typer.Option(help="Dilate the target mask by this many pixels.")] = 2,
    min_pixels: Annotated[int, typer.Option(help="Score a frame when the target covers at least this many pixels.")] = 4,
    progress: Annotated[bool, typer.Option(help="Show progress bars.")] = True,
) -> None:
    """Attention-on-target score per run x weather, with the uniform-map and mask references."""
    from rich.console import Console

    from causalnav.analysis.attention_eval import (
        PAPER_WEATHERS,
        AttentionConfig,
        attention_on_target,
    )

    result = attention_on_target(AttentionConfig(
        runs=tuple(run), data=data, out=out, split=split,
        weathers=tuple(weather) if weather else PAPER_WEATHERS, max_frames=max_frames, seed=seed,
        method=method, dilate=dilate, min_pixels=min_pixels, progress=progress,
    ))  # fmt: skip
    console = Console()
    from causalnav.cli.table import print_tables

    print_tables([result.table.rich_table()])  # to a pipe or a file as Markdown: whole headers
    console.print("wrote " + ", ".join(str(p) for p in result.files.values()))


def causal_command(
    run: Annotated[Path, typer.Option("--run", "-r", help=f"{RUN_HELP} of a continuous-time model (ncp, odernn).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for causal.npz, causal.png, causal.json.")],
) -> None:
    """Proposition 1's causal coefficients A, B, C of a run's cell, saved and drawn."""
    from rich.console import Console

    from causalnav.analysis.causal_report import CausalConfig, causal_report

    report = causal_report(CausalConfig(run=run, out=out))
    s = report.summary
    Console().print(
        f"{s['label']}: N = {s['state_size']} neurons {s['neurons_per_layer']}, F = "
        f"{s['input_size']} inputs; |A| = {s['norms']['A']:.3g}, |B| = {s['norms']['B']:.3g}, "
        f"|C| = {s['norms']['C']:.3g}, max Re eig(A) = {s['max_real_eigenvalue_A']:.3g}; wrote "
        f"{report.npz}, {report.figure}, {report.summary_path}"
    )


def register(app: typer.Typer) -> None:
    """Add ``explain``, ``attention`` and ``causal``."""
    app.command("explain")(explain_command)
    app.command("attention")(attention_command)
    app.command("causal")(causal_command)
