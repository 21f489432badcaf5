"""`causalnav dagger`: teach a trained learner to recover (fly under the expert's shadow,
relabel, retrain, evaluate; resumable)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def dagger_command(
    run: Annotated[Path, typer.Option(help="The learner to start from: a run folder of causalnav train.")],
    out: Annotated[Path, typer.Option(help="DAgger folder (rounds' data, runs, evaluations, the table); rerun to resume.")],
    rounds: Annotated[int, typer.Option(help="DAgger rounds.")] = 3,
    episodes: Annotated[int, typer.Option(help="Flights per round.")] = 20,
    protocol: Annotated[str, typer.Option(help="free (the learner turns the drone itself) or paper (the yaw faces the marker).")] = "free",
    task: Annotated[str | None, typer.Option(help="Task (default: the run's; another is refused).")] = None,
    world: Annotated[str | None, typer.Option(help="World: forest or neighborhood (default: the run's).")] = None,
    image_size: Annotated[int | None, typer.Option(help="Camera side in px (default: the run's; another is refused).")] = None,
    data: Annotated[Path | None, typer.Option(help="The expert dataset retrained on beside the rounds (default: the run's).")] = None,
    workers: Annotated[int, typer.Option(min=1, help="Parallel processes for the flights; the records do not depend on it.")] = 1,
    ray_address: Annotated[str | None, typer.Option(help="Run the flights on Ray ('local' or a cluster address).")] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seeds the rounds' flights (disjoint from the evaluation's).")] = 0,
    beta: Annotated[float, typer.Option(help="The expert's share of control in round 1.")] = 0.5,
    beta_decay: Annotated[float, typer.Option(help="beta is multiplied by this each round.")] = 0.5,
    hold: Annotated[float, typer.Option(help="Seconds of each control period (who flies is drawn per period).")] = 1.0,
    epochs: Annotated[int, typer.Option(help="Training epochs per round (warm start from the previous round).")] = 5,
    label: Annotated[str | None, typer.Option(help="Retrain on expert (the shadow expert's command), target (the straight line to the target) or avoid (around what each frame shows: each round's flights are relabelled as `causalnav data relabel` does; the expert dataset must be relabelled first) labels; default: the run's, if one of these, else expert.")] = None,
    time_limit: Annotated[float, typer.Option(help="Simulated seconds per flight (rounds and evaluation).")] = 30.0,
    eval_trials: Annotated[int, typer.Option(help="Evaluation trials per round and cell.")] = 20,
    eval_seed: Annotated[int, typer.Option(min=0, help="Evaluation seed (the same starts for every round and baseline).")] = 777,
    cell: Annotated[list[str] | None, typer.Option("--cell", help="Evaluation cell, repeatable (default: <task>-clear).")] = None,
    progress: Annotated[bool, typer.Option(help="Show progress bars.")] = True,
) -> None:
    """Run DAgger rounds from a trained run; rerun the same command to resume (or with more --rounds)."""
    from rich.console import Console

    from causalnav.dagger import DaggerConfig, dagger

    config = DaggerConfig(
        run=str(run), rounds=rounds, episodes=episodes, protocol=protocol, out=out, task=task,
        world=world, image_size=image_size, data=None if data is None else str(data), workers=workers,
        ray_address=ray_address, seed=seed, beta=beta, beta_decay=beta_decay, hold_s=hold,
        epochs=epochs, label=label, time_limit_s=time_limit, eval_trials=eval_trials, eval_seed=eval_seed,
        eval_cells=tuple(cell or ()), progress=progress)
    folder = dagger(config)
    console = Console()
    console.print((folder / "dagger.md").read_text(), soft_wrap=True)
    console.print(f"[bold]{folder}[/bold]: dagger.md, dagger.csv, dagger.png")


def register(app: typer.Typer) -> None:
    """Add this module's commands to the top-level app."""
    app.command("dagger")(dagger_command)
