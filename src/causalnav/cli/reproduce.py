"""`causalnav reproduce`: every stage from nothing to the report; `causalnav report`: rebuild it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from causalnav.reproduce.preset import preset_descriptions


def reproduce_command(
    preset: Annotated[str, typer.Option(help="A shipped preset, or a preset file (copy one from causalnav/reproduce/presets/). "
                                         + "; ".join(f"{n}: {d}" for n, d in preset_descriptions().items()) + ".")] = "smoke",
    out: Annotated[Path, typer.Option("--out", "-o", help="Results folder; rerun the same command to continue an interrupted run.")] = Path("results"),
    ray_address: Annotated[str | None, typer.Option(help="Collect and evaluate on Ray: 'local' or a cluster address.")] = None,
    devices: Annotated[int, typer.Option(help="Training devices (more than 1: data-parallel).")] = 1,
    strategy: Annotated[str | None, typer.Option(help="Lightning strategy for training, e.g. ddp.")] = None,
    progress: Annotated[bool, typer.Option(help="Show the live view.")] = True,
) -> None:
    """Collect, train, validate, fly closed loop, analyse and write the report into OUT."""
    from rich.console import Console
    from rich.table import Table

    from causalnav.reproduce import load_preset, reproduce

    result = reproduce(load_preset(preset), out, ray_address=ray_address, devices=devices,
                       strategy=strategy, progress=progress)
    table = Table(title=f"time per stage ({result.out})")
    for col in ("stage", "this run", "all runs"):
        table.add_column(col)
    for stage, sec in result.seconds.items():
        table.add_row(stage, f"{sec:.0f} s", f"{result.total_seconds.get(stage, sec):.0f} s")
    table.add_row("all", f"{sum(result.seconds.values()):.0f} s", f"{sum(result.total_seconds.values()):.0f} s")
    console = Console()
    console.print(table)
    console.print(f"report: {result.report}")


def report_command(
    results: Annotated[Path, typer.Argument(help="Results folder written by causalnav reproduce.")] = Path("results"),
    markdown: Annotated[Path | None, typer.Option("--markdown", help="Write the results page for the docs site here instead (e.g. docs/results/smoke.md): the folder, preset and code that made it, the closed-loop tables, Table 4 in the paper's layout, the verdicts, the validation tables and the DAgger ablation.")] = None,
) -> None:
    """Rebuild the report of a results folder from what is on disk (or, with --markdown, write
    its results page for the docs site)."""
    if markdown is not None:
        from causalnav.report.page import write_results_page

        command = f"causalnav report {results} --markdown {markdown}"
        typer.echo(f"results page: {write_results_page(results, markdown, command=command)}")
        return
    from causalnav.report import build_report

    typer.echo(f"report: {build_report(results)}")


def register(app: typer.Typer) -> None:
    """Add ``reproduce`` and ``report``."""
    app.command("reproduce")(reproduce_command)
    app.command("report")(report_command)
