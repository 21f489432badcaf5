"""`causalnav table ...`: result tables. ``table validation`` is the paper's Tables 1-3.

Other modules may add commands to :data:`table_app` (e.g. the closed-loop success table).
Every command prints its tables through :func:`print_tables`: Rich tables on a terminal, their
Markdown when stdout is a pipe or a file (where Rich, without a terminal's width, would cut the
column names to fit 80 columns).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Annotated, Any

import typer

table_app = typer.Typer(help="Result tables (Markdown + CSV).", no_args_is_help=True)


def _plain(cell: Any) -> str:
    """A Rich cell (markup string or ``Text``) as plain text, ``|`` escaped for Markdown."""
    from rich.text import Text

    if isinstance(cell, Text):
        text = cell.plain
    elif isinstance(cell, str):
        text = Text.from_markup(cell).plain
    else:
        text = str(cell)
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_of(table: Any) -> str:
    """A ``rich.table.Table`` as Markdown: its title as a heading, every column name whole, every
    row, its caption below."""
    header = [_plain(column.header) for column in table.columns]
    lines = [f"### {_plain(table.title)}", ""] if table.title else []
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in zip(*(list(column.cells) for column in table.columns), strict=True):
        lines.append("| " + " | ".join(_plain(cell) for cell in row) + " |")
    if table.caption:
        lines += ["", _plain(table.caption)]
    return "\n".join(lines) + "\n"


def print_tables(tables: Iterable[Any]) -> None:
    """Print Rich tables to a terminal as they are; to a pipe or a file as Markdown (whole
    column names, one table after another)."""
    if sys.stdout.isatty():
        from rich.console import Console

        console = Console()
        for table in tables:
            console.print(table)
        return
    typer.echo("\n".join(markdown_of(table) for table in tables))


@table_app.command("validation")
def validation_command(
    runs: Annotated[Path, typer.Argument(help="Runs folder written by causalnav train.")] = Path("runs"),
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder for validation.md/.csv (default: RUNS).")] = None,
) -> None:
    """Best validation loss per model x task x world, mean ± std over seeds, beside the paper's;
    then per task x world the held-out test loss and the verdict against the best constant."""
    from causalnav.training.validation_table import LEGEND, build_validation_table

    table = build_validation_table(runs)
    print_tables(table.rich_tables())
    typer.echo(LEGEND)
    md_path, csv_path = table.write(out if out is not None else runs)
    typer.echo(f"wrote {md_path} and {csv_path}")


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
    print_tables(table.rich_tables())  # to a pipe or a file as Markdown: whole headers
    finding = ood_finding(table)
    console.print(f"{finding.claim}: {finding.verdict} ({finding.reason()})", highlight=False)
    md, csv = table.write(out if out is not None else evals[0])
    console.print(f"wrote {md} and {csv}")


@table_app.command("rows")
def rows_command(
    rows: Annotated[list[str], typer.Argument(help="The ablation's rows in order, each NAME=EVALS (an evaluation "
                                              "folder of causalnav evaluate), e.g. target=abl/eval-target avoid=abl/eval-avoid.")],
    model: Annotated[list[str] | None, typer.Option("--model", "-m", help="A model family to compare (repeatable; "
                                                   "default: every non-baseline pilot the rows flew).")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Also write the tables to this Markdown file.")] = None,
) -> None:
    """Ablation rows flown on the same starts: why each row's flights failed (collisions,
    timeouts), and each row's models paired against the row before it and the first row, per
    cell and pooled (Newcombe's paired interval, McNemar, CMH)."""
    from causalnav.evaluation.rows import build_rows, parse_rows

    text = build_rows(parse_rows(rows), model or ()).markdown()
    typer.echo(text)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
        typer.echo(f"wrote {out}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to the top-level app."""
    app.add_typer(table_app, name="table")
