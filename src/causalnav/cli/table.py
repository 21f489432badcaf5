"""`causalnav table ...`: result tables. ``table validation`` is the paper's Tables 1-3.

Other modules may add commands to :data:`table_app` (e.g. the closed-loop success table).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

table_app = typer.Typer(help="Result tables (Markdown + CSV).", no_args_is_help=True)


@table_app.command("validation")
def validation_command(
    runs: Annotated[Path, typer.Argument(help="Runs folder written by causalnav train.")] = Path("runs"),
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder for validation.md/.csv (default: RUNS).")] = None,
) -> None:
    """Best validation loss per model x task x world, mean ± std over seeds, beside the paper's;
    then per task x world the held-out test loss and the verdict against the best constant."""
    import sys

    from rich.console import Console

    from causalnav.training.validation_table import LEGEND, build_validation_table

    table = build_validation_table(runs)
    # a pipe or a file gets the wide tables whole; a terminal keeps its own width
    console = Console(width=None if sys.stdout.isatty() else 160)
    for rich_table in table.rich_tables():
        console.print(rich_table)
    console.print(LEGEND, highlight=False)
    md_path, csv_path = table.write(out if out is not None else runs)
    console.print(f"wrote {md_path} and {csv_path}")


@table_app.command("ood")
def ood_command(
    evals: Annotated[list[Path], typer.Argument(help="Evaluation folder(s) written by causalnav evaluate (e.g. --cells ood).")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder for ood.md/.csv (default: the first EVALS).")] = None,
    world: Annotated[str, typer.Option(help="The training world: the reference cell's, and the runs shown (trained on static there).")] = "forest",
) -> None:
    """Out of distribution: success per family x condition beside the baselines, each family's
    drop from static clear in the training world (Newcombe's 95% interval), and the verdict."""
    from rich.console import Console

    from causalnav.evaluation.ood_table import build_ood_table
    from causalnav.report.ood import ood_finding

    table = build_ood_table(evals, world=world)
    console = Console()
    for rich_table in table.rich_tables():
        console.print(rich_table)
    finding = ood_finding(table)
    console.print(f"{finding.claim}: {finding.verdict} ({finding.reason()})", highlight=False)
    md, csv = table.write(out if out is not None else evals[0])
    console.print(f"wrote {md} and {csv}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to the top-level app."""
    app.add_typer(table_app, name="table")
