"""`causalnav collect`: fly the expert and record a dataset folder (resumable, parallel)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def collect_command(
    out: Annotated[Path, typer.Option(help="Dataset folder (created, or resumed when it holds the same config).")],
    task: Annotated[str, typer.Option(help="Task: static, occlusion, chase or hiking.")] = "static",
    world: Annotated[str, typer.Option(help="World: forest or neighborhood.")] = "forest",
    episodes: Annotated[int, typer.Option(min=1, help="Episodes (slots) to fill.")] = 10,
    workers: Annotated[int, typer.Option(min=1, help="Parallel worker processes; the dataset does not depend on it.")] = 1,
    seed: Annotated[int, typer.Option(min=0, help="Dataset seed; episode seeds derive from it.")] = 0,
    image_size: Annotated[int, typer.Option(help="Square image side in pixels (64, 128, 256).")] = 128,
    weather: Annotated[str, typer.Option(help="Weather id or alias (clear, fog, light-rain, heavy-rain, ...).")] = "clear",
    max_attempts: Annotated[int, typer.Option(min=1, help="Attempts per slot before the collection fails.")] = 20,
    val_fraction: Annotated[float, typer.Option(help="Share of episodes in the validation split (chooses the epoch).")] = 0.2,
    test_fraction: Annotated[float, typer.Option(help="Share of episodes held out for the test split (0: none).")] = 0.2,
    yaw: Annotated[str, typer.Option(help="Expert's heading while recording: target (faces the marker, the paper's) or velocity (follows its motion; for the free protocol).")] = "target",
    ray_address: Annotated[str | None, typer.Option(help="Run on Ray: 'local' starts one on this machine, else a cluster address (pip install -e '.[cluster]'; every node must see --out).")] = None,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
    noise: Annotated[float, typer.Option(help="DART: std of the noise (m/s) added to each horizontal component of the expert's executed command; the label stays its clean command (0: none).")] = 0.0,
    noise_hold: Annotated[float, typer.Option(help="Seconds each noise draw is held (time-correlated noise).")] = 0.5,
    target_size: Annotated[float, typer.Option(help="Edge of the red target cube, m (static-target tasks; the paper's voxel: 1.0).")] = 0.5,
    start_yaw_offset: Annotated[float, typer.Option(help="The target starts at least this many degrees off the camera axis, still in view (static-target tasks; < 35 with the default camera).")] = 0.0,
) -> None:
    """Collect expert episodes into OUT; rerun the same command to resume after an interruption."""
    from causalnav.data.collect import CollectConfig, collect
    from causalnav.data.info import dataset_summary
    from causalnav.models.conv_head import conv_output_shape

    conv_output_shape(image_size)  # a dataset no model could be trained on is refused up front

    config = CollectConfig(
        task=task, world=world, episodes=episodes, seed=seed, image_size=image_size,
        weather=weather, out=out, workers=workers, max_attempts=max_attempts,
        val_fraction=val_fraction, test_fraction=test_fraction, ray_address=ray_address,
        progress=progress,
        expert={"yaw": yaw}, noise=noise, noise_hold=noise_hold, start_yaw_offset=start_yaw_offset,
        target_size=target_size,
    )
    root = collect(config)
    summary = dataset_summary(root, labels=False)
    typer.echo(
        f"{root}: {summary['episodes']} episodes, {summary['records']} records, "
        f"{summary['bytes_on_disk'] / 1e6:.1f} MB ({summary['bytes_per_record']:.0f} bytes/record), "
        f"kept {summary['episodes']} of {summary['attempts']} attempts"
    )


def register(app: typer.Typer) -> None:
    """Add this module's commands to the top-level app."""
    app.command("collect")(collect_command)
