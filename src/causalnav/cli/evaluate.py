"""`causalnav evaluate`: fly pilots closed loop; `causalnav table closed-loop`: the success table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def evaluate_command(
    pilot: Annotated[list[str], typer.Option("--pilot", "-p", help="A run folder (runs/<task>-<world>/<model>/seed<k>) or expert, straight, forward; repeatable.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Evaluation folder (one sub-folder per pilot x protocol x world x cell).")] = Path("evals"),
    task: Annotated[str, typer.Option(help="Task of the cell (static, static-detour, occlusion, chase, hiking).")] = "static",
    weather: Annotated[str, typer.Option(help="Weather of the cell (clear, fog, light-rain, heavy-rain, ...).")] = "clear",
    cells: Annotated[list[str] | None, typer.Option("--cells", help="Cells instead of --task/--weather: names (static-fog), names flown in another world than --world (static-clear@neighborhood) or a set: paper (Table 4 + detour), table4, detour, ood (out of distribution: static-clear, the neighborhood, dusk, snow, noise, motion blur, 25-40 m targets); repeatable.")] = None,
    world: Annotated[str, typer.Option(help="World: forest or neighborhood.")] = "forest",
    protocol: Annotated[str, typer.Option(help="paper: the yaw faces the marker (the authors' oracle); free: nothing from the simulator enters the command.")] = "paper",
    trials: Annotated[int, typer.Option(help="Trials per pilot x cell (the paper: 50).")] = 10,
    seed: Annotated[int, typer.Option(help="Evaluation seed: the same worlds and starts for every pilot.")] = 0,
    workers: Annotated[int, typer.Option(help="Parallel worker processes (records do not depend on it).")] = 1,
    video: Annotated[int, typer.Option(help="Write the first N flights of each pilot x cell as videos (and as a flights dataset).")] = 0,
    image_size: Annotated[int | None, typer.Option(help="Camera side in px (default: each run's own; 32 for pilots that do not look).")] = None,
    time_limit: Annotated[float, typer.Option(help="Simulated seconds per trial (the authors': 30).")] = 30.0,
    target_size: Annotated[float | None, typer.Option(help="Edge of the static tasks' red cube, m (default 0.5; give what the run's data was collected with).")] = None,
    target_distance: Annotated[str | None, typer.Option(help="LOW,HIGH: distance of the static tasks' red cube from the start, m (default: the task's own, static 8,24; the range test: 25,40; at most the lidar's 45 m). Saved in each cell's settings.json: fly it into its own --out.")] = None,
    max_attempts: Annotated[int, typer.Option(help="Attempts per trial whose task placement may fail.")] = 20,
    intervention: Annotated[str | None, typer.Option(help="Change the scene 2 s into each flight: move-target or distractor (static tasks).")] = None,
    ray_address: Annotated[str | None, typer.Option(help="Run on Ray: 'local' or a cluster address (pip install -e '.[cluster]').")] = None,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
) -> None:
    """Fly pilots through closed-loop cells; rerun the same command to resume or reuse."""
    from rich.console import Console

    from causalnav.evaluation import EvalConfig, evaluate_all
    from causalnav.evaluation.ood import cells_by_world
    from causalnav.evaluation.table import build_closed_loop_table
    from causalnav.tasks.far import parse_distance

    # one config per world (cells may name theirs: static-clear@neighborhood), flown as one set
    configs = [EvalConfig(
        pilots=tuple(pilot), cells=names, world=where,
        protocol=protocol, trials=trials, seed=seed, workers=workers, out=out, video=video,
        image_size=image_size, time_limit_s=time_limit, max_attempts=max_attempts,
        intervention=intervention, ray_address=ray_address, progress=progress, target_size=target_size,
        target_distance=parse_distance(target_distance) if target_distance is not None else None,
    ) for where, names in cells_by_world(cells or [f"{task}-{weather}"], world).items()]
    evaluate_all(configs)
    root = out
    console = Console()
    from causalnav.cli.table import print_tables

    print_tables(build_closed_loop_table(root).rich_tables())
    console.print(f"records under {root}; `causalnav table closed-loop {root}` writes the tables")


def register(app: typer.Typer) -> None:
    """Add ``evaluate`` and ``table closed-loop``."""
    from causalnav.cli.table import table_app

    app.command("evaluate")(evaluate_command)

    @table_app.command("closed-loop")
    def closed_loop_command(
        evals: Annotated[Path, typer.Argument(help="Evaluation folder written by causalnav evaluate.")] = Path("evals"),
        out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder for closed_loop.md/.csv/.png (default: EVALS).")] = None,
        layout: Annotated[str, typer.Option(help="cells: the cells flown; paper: the paper's Table 4, its ten "
                                            "cells as columns, its five families and the baselines as rows.")] = "cells",
        paired: Annotated[bool, typer.Option("--paired", help="Also the paired differences on the same starts "
                                             "(closed_loop_paired.md): every model against forward and every two "
                                             "models, per cell and pooled; an error where two pilots were "
                                             "flown on different trial seeds.")] = False,
    ) -> None:
        """Success per pilot x cell with 95% Wilson intervals, beside the paper's Table 4."""
        from rich.console import Console

        from causalnav.evaluation.table import build_closed_loop_table

        table = build_closed_loop_table(evals)
        comparisons = None
        if paired:
            from causalnav.evaluation.paired import closed_loop_comparisons

            comparisons = closed_loop_comparisons(table, strict=True)  # before anything is written
        console = Console()
        from causalnav.cli.table import print_tables

        print_tables(table.rich_tables(layout))  # to a pipe or a file as Markdown: whole headers
        written = table.write(out if out is not None else evals)
        if comparisons is not None:
            from causalnav.evaluation.paired import comparisons_markdown

            text = comparisons_markdown(comparisons)
            console.print(text, highlight=False, markup=False, soft_wrap=True)  # Markdown lines unbroken
            path = Path(out if out is not None else evals) / "closed_loop_paired.md"
            path.write_text(text)
            written = (*written, path)
        console.print("wrote " + ", ".join(str(p) for p in written))
