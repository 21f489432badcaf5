"""`causalnav train`: train one model on one dataset, for one or several seeds."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["units=64", "solver=rk4"]`` -> ``{"units": 64, "solver": "rk4"}`` (values read as JSON,
    else kept as strings)."""
    from causalnav.errors import ConfigError

    overrides: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {item!r}; write model settings as KEY=VALUE, e.g. units=64")
        try:
            overrides[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            overrides[key.strip()] = raw
    return overrides


def _summary_of(run_dir: Path) -> dict[str, Any] | None:
    """The run's summary, or ``None`` in a DDP process other than rank 0 (it prints nothing)."""
    import os

    if int(os.environ.get("LOCAL_RANK", "0") or 0) != 0 or int(os.environ.get("NODE_RANK", "0") or 0) != 0:
        return None
    return dict(json.loads((run_dir / "summary.json").read_text()))


def register(app: typer.Typer) -> None:
    """Add this module's commands to the top-level app."""

    @app.command("train")
    def train_command(
        data: Annotated[Path, typer.Option("--data", "-d", help="Dataset folder (causalnav collect).")],
        model: Annotated[list[str] | None, typer.Option("--model", "-m", help="Model name: ncp, lstm, odernn, ctgru, cnn, ...; repeat for several (default ncp).")] = None,
        seed: Annotated[list[int] | None, typer.Option("--seed", "-s", help="Seed; repeat for several seeds (default 0).")] = None,
        out: Annotated[Path, typer.Option("--out", "-o", help="Runs root; the run goes to OUT/<task>-<world>/<model>/seed<k>.")] = Path("runs"),
        epochs: Annotated[int, typer.Option(help="Epochs (at most 30, the paper's protocol).")] = 30,
        batch_size: Annotated[int, typer.Option(help="Windows per batch.")] = 8,
        lr: Annotated[float, typer.Option(help="Adam learning rate.")] = 5e-4,
        window: Annotated[int, typer.Option(help="Steps per window.")] = 64,
        stride: Annotated[int | None, typer.Option(help="Records between training windows (default: the dataset's, 1).")] = None,
        val_stride: Annotated[int | None, typer.Option(help="Records between validation and test windows (default: 8, overlapping windows).")] = None,
        val_fraction: Annotated[float | None, typer.Option(help="Re-split episodes (default: the dataset's split).")] = None,
        test_fraction: Annotated[float | None, typer.Option(help="Re-split the held-out test episodes (default: the dataset's split; 0: none).")] = None,
        workers: Annotated[int, typer.Option(help="DataLoader worker processes.")] = 0,
        device: Annotated[str, typer.Option(help="auto, cpu, gpu, cuda or mps.")] = "auto",
        devices: Annotated[int, typer.Option(help="Number of devices, or CPU processes (more than 1: data-parallel, DDP); --batch-size is shared by them.")] = 1,
        strategy: Annotated[str, typer.Option(help="auto or ddp (one process per device; gloo on CPU).")] = "auto",
        precision: Annotated[str, typer.Option(help="Lightning precision, e.g. 32-true, bf16-mixed.")] = "32-true",
        limit_batches: Annotated[int | None, typer.Option(help="At most this many training batches per epoch.")] = None,
        limit_val_batches: Annotated[int | None, typer.Option(help="At most this many validation batches per epoch.")] = None,
        threads: Annotated[int | None, typer.Option(help="torch.set_num_threads (default: torch's).")] = None,
        in_memory: Annotated[bool, typer.Option(help="Load the images into RAM once.")] = False,
        progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
        set_: Annotated[list[str] | None, typer.Option("--set", help="Model setting KEY=VALUE, repeatable.")] = None,
        label: Annotated[str, typer.Option(help="Training labels: displacement (the paper's: the flown motion), expert (the expert's label of each state; datasets collected since format 2) target (the straight direction to the target from each recorded state) or avoid (around what the frame shows; first `causalnav data relabel DATA --label avoid`).")] = "displacement",
        extra_data: Annotated[list[Path] | None, typer.Option("--extra-data", help="Another dataset whose every episode trains too (e.g. a DAgger round); repeatable. Validation and test stay on --data.")] = None,
        init_from: Annotated[Path | None, typer.Option(help="Warm start: begin from this run's best weights (same model and image size).")] = None,
        augment: Annotated[list[str] | None, typer.Option(help="Training augmentation, repeatable: flip (half the windows mirrored left-right, their labels' lateral part negated); photometric (haze, exposure, blur and sensor noise drawn per window on the clear training frames: a robustness ablation). Validation and test windows stay unchanged.")] = None,
    ) -> None:
        """Train a model on a dataset with the paper's protocol; rerun to resume."""
        from rich.console import Console

        from causalnav.training import TrainConfig, train

        overrides = parse_overrides(set_ or [])
        configs = [
            TrainConfig(
                model=m, data=str(data), seed=s, epochs=epochs, batch_size=batch_size, lr=lr,
                window=window, stride=stride, val_stride=val_stride, val_fraction=val_fraction,
                test_fraction=test_fraction, num_workers=workers, out=str(out), device=device,
                devices=devices, strategy=strategy,
                precision=precision, limit_train_batches=limit_batches,
                limit_val_batches=limit_val_batches, model_overrides=overrides,
                threads=threads, in_memory=in_memory, progress_bar=progress, label=label,
                extra_data=tuple(str(p) for p in extra_data or ()),
                init_from=None if init_from is None else str(init_from),
                augment=tuple(augment or ()),
            )
            for m in (model or ["ncp"])
            for s in (seed or [0])
        ]
        console = Console()
        for config in configs:
            run_dir = train(config)
            summary = _summary_of(run_dir)
            if summary is None:  # a DDP process other than rank 0: the files are rank 0's
                continue
            test = ("no test split" if summary.get("test_loss") is None
                    else f"test loss {summary['test_loss']:.4f}")
            constant = summary.get("constant_val_loss")
            console.print(
                f"[bold]{run_dir}[/bold]: best val loss {summary['best_val_loss']:.4f} "
                f"(epoch {summary['best_epoch']}), {test}, best constant "
                f"{float('nan') if constant is None else constant:.4f} (val), untrained "
                f"{summary['untrained_val_loss']:.4f}, "
                f"{summary['windows_per_s'] or float('nan'):.1f} windows/s", soft_wrap=True,
            )
