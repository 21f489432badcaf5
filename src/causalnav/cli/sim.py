"""`causalnav sim`: look at the simulator (`causalnav sim preview`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

sim_app = typer.Typer(help="Look at the simulator: worlds, weathers, the drone's camera.", no_args_is_help=True)


@sim_app.command("preview")
def preview_command(
    world: Annotated[str, typer.Option(help="World: forest or neighborhood.")] = "forest",
    weather: Annotated[str | None, typer.Option(help="Weather id or alias shown first (clear, fog, light-rain, heavy-rain, ...).")] = None,
    seed: Annotated[int, typer.Option(min=0, help="Episode seed: world, start pose and weather derive from it.")] = 0,
    out: Annotated[Path, typer.Option(help="Contact sheet PNG (rows = weathers, columns = frames).")] = Path("preview.png"),
    video: Annotated[Path | None, typer.Option(help="Also write a fly-through under the first weather (.mp4 or .gif).")] = None,
    image_size: Annotated[int, typer.Option(help="Camera resolution in pixels (64, 128, 256).")] = 128,
    columns: Annotated[int, typer.Option(help="Frames per row.")] = 6,
    seconds: Annotated[float, typer.Option(help="Flight duration in seconds.")] = 6.0,
    only: Annotated[bool, typer.Option("--only/--all", help="Only the chosen weather, or every registered weather.")] = False,
) -> None:
    """Fly a short free flight and write a contact sheet of the camera under each weather."""
    from causalnav.sim.preview import PreviewConfig, make_preview

    config = PreviewConfig(world=world, weather=weather, all_weathers=not only, seed=seed, image_size=image_size,
                           columns=columns, seconds=seconds)
    path = make_preview(config, out=out, video=video)
    typer.echo(f"wrote {path}" + (f" and {video}" if video is not None else ""))


def register(app: typer.Typer) -> None:
    """Add this module's commands to the top-level app."""
    app.add_typer(sim_app, name="sim")
