"""`causalnav data info|export|target-pixels|probe|relabel`: look at a dataset folder, or
compute labels into it from its stored states."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

data_app = typer.Typer(help="Inspect dataset folders written by `causalnav collect`.",
                       no_args_is_help=True)


@data_app.command("info")
def info_command(
    path: Annotated[Path, typer.Argument(help="Dataset folder.")],
    verify: Annotated[bool, typer.Option(help="Decode every episode and check its SHA-256.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON line.")] = False,
) -> None:
    """Counts, sizes on disk, splits, episode lengths and label statistics.

    Exits with status 2 when an episode fails its checks (after printing the summary).
    """
    import json
    import warnings

    from causalnav.data.info import dataset_summary, print_summary
    from causalnav.data.store import CorruptEpisodeWarning
    from causalnav.errors import DataError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorruptEpisodeWarning)  # listed in the summary instead
        summary = dataset_summary(path, verify="full" if verify else "quick")
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        print_summary(summary)
    if summary["skipped"]:
        raise DataError(
            f"{len(summary['skipped'])} corrupt episode(s) in {path}: "
            f"{', '.join(sorted(summary['skipped']))}; rerun the same `causalnav collect` "
            "command to collect them again"
        )


@data_app.command("export")
def export_command(
    path: Annotated[Path, typer.Argument(help="Dataset folder.")],
    episode: Annotated[int, typer.Option(help="Slot of the episode to export.")],
    out: Annotated[Path, typer.Option(help="Video file: .mp4 or .gif.")],
    fps: Annotated[float | None, typer.Option(help="Frames per second of the video (default: the recording rate, real time).")] = None,
    scale: Annotated[int, typer.Option(help="Upscale factor of the frames (0: to about 384 px).")] = 0,
    horizon: Annotated[int, typer.Option(help="Future records of the path drawn on each frame.")] = 40,
) -> None:
    """Write a video of one episode with the target and the future path drawn on the frames."""
    from causalnav.data.export import ExportConfig, export_episode

    written = export_episode(ExportConfig(path=path, episode=episode, out=out, fps=fps,
                                          scale=scale, horizon=horizon))
    typer.echo(f"wrote {written}")


@data_app.command("target-pixels")
def target_pixels_command(
    path: Annotated[Path, typer.Argument(help="Dataset folder.")],
    stride: Annotated[int, typer.Option(help="Re-render every STRIDE-th record (and each first one).")] = 10,
    episodes: Annotated[int | None, typer.Option(help="Only the first N episodes (default: all).")] = None,
    min_pixels: Annotated[int, typer.Option(help="The share of first frames with at least this many target pixels is reported.")] = 3,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON line.")] = False,
) -> None:
    """How many pixels the target cube covers: at each episode's first frame and over the frames
    (re-rendered from the stored simulator state with the cube's exact mask)."""
    import json

    from causalnav.analysis.target_pixels import target_pixels
    from causalnav.data.reader import open_dataset

    result = target_pixels(open_dataset(path), stride=stride, episodes=episodes)
    summary = result.summary(min_pixels)
    if as_json:
        typer.echo(json.dumps(summary))
        return
    for key, value in summary.items():
        typer.echo(f"  {key:<28} {value:.3g}" if isinstance(value, float) else f"  {key:<28} {value}")
    typer.echo("  first frames (px @ m): " + ", ".join(
        f"{p} @ {d:.1f}" for p, d in zip(result.first.tolist(), result.first_distance.tolist(), strict=True)))


@data_app.command("probe")
def probe_command(
    path: Annotated[Path, typer.Argument(help="Dataset folder (with a target: static, chase, ...).")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder for probe.md and probe.json (default: print only).")] = None,
    epochs: Annotated[int, typer.Option(help="Epochs of each head over the train split's frames.")] = 15,
    max_frames: Annotated[int | None, typer.Option(help="At most this many frames per split, evenly spaced (default: all).")] = None,
    seed: Annotated[int, typer.Option(help="Torch seed of the heads and the batch order.")] = 0,
    flip: Annotated[bool, typer.Option(help="Also train on the mirror images (lateral angles negated).")] = False,
    readout: Annotated[str, typer.Option(help="Image encoder probed: flatten (the paper's conv head) or keypoints (full-resolution conv + spatial softmax).")] = "flatten",
    quantity: Annotated[list[str] | None, typer.Option(help="Probe only this quantity (repeatable): target bearing, target elevation, label lateral, label vertical, avoid lateral, avoid vertical, avoid detour (default: all the dataset has).")] = None,
) -> None:
    """Can the conv head read the target from the frames? A fresh head per quantity (the
    target's bearing and elevation, the expert label's angles, the avoid label's angles once
    relabelled) trained on the train split, scored on the validation split beside the best
    constant."""
    from causalnav.analysis.probe import ProbeConfig, markdown, probe, write_probe
    from causalnav.data.reader import open_dataset

    config = ProbeConfig(epochs=epochs, max_frames=max_frames, seed=seed, flip=flip, readout=readout,
                         quantities=tuple(quantity) if quantity else None)
    rows = probe(open_dataset(path), config)
    typer.echo(markdown(rows, str(path), config))
    if out is not None:
        typer.echo("wrote " + ", ".join(str(p) for p in write_probe(rows, out, str(path), config)))


@data_app.command("relabel")
def relabel_command(
    path: Annotated[Path, typer.Argument(help="Dataset folder (collected in a MuJoCo world: forest, neighborhood).")],
    label: Annotated[str, typer.Option(help="Label to compute: avoid (the target direction where the frame's depth shows its corridor free, else the free direction in view closest to it).")] = "avoid",
    lookahead: Annotated[float, typer.Option(help="Corridor length D, m (shorter when the target is nearer).")] = 6.0,
    margin: Annotated[float, typer.Option(help="Corridor radius beyond the drone's half span (0.15 m), m.")] = 0.25,
    progress: Annotated[bool, typer.Option(help="Print each episode as it is done.")] = True,
) -> None:
    """Compute a label for every episode from its stored simulator states (re-rendering each
    record's depth) into DATASET/relabel/LABEL/, beside the episodes; rerun to resume. Train on
    it with `causalnav train --label avoid`."""
    from causalnav.data.relabel import relabel
    from causalnav.expert.avoid import AvoidConfig

    config = AvoidConfig(lookahead_m=lookahead, margin_m=margin)

    def report(done: int, total: int) -> None:
        typer.echo(f"  {done}/{total} episodes")

    summary = relabel(path, label, config, progress=report if progress else None)
    share = ", ".join(f"{k} {v} ({v / max(summary.records, 1):.1%})" for k, v in summary.counts.items())
    typer.echo(f"{label} labels in {summary.folder}: {summary.written} episodes written, "
               f"{summary.kept} already done; {summary.records} records: {share}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to the top-level app."""
    app.add_typer(data_app, name="data")
