"""`causalnav data info`: what a dataset folder holds (counts, sizes, splits, lengths, labels)."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.data.labels import direction_labels
from causalnav.data.manifest import SPLITS
from causalnav.data.reader import Verify, open_dataset
from causalnav.data.schema import (
    FLOWN_BY,
    FLOWN_BY_NAMES,
    IMAGE,
    LABEL,
    LABELLED,
    POSITION,
    QUATERNION,
)
from causalnav.data.store import EPISODES_GROUP


def folder_bytes(path: Path) -> int:
    """Bytes of all files under ``path``."""
    return sum(
        os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(path) for f in files
    )


def dataset_summary(path: str | os.PathLike[str], verify: Verify = "quick",
                    labels: bool = True) -> dict[str, Any]:
    """A JSON-able summary of a dataset folder.

    Keys: ``path``, ``config``, ``code_version``, ``requested``, ``episodes`` (readable),
    ``skipped`` (name -> reason), ``records``, ``attempts`` (attempts flown for the stored
    episodes: sum of attempt + 1), ``kept_fraction`` (episodes / attempts), ``failures``
    (abort reason -> count over the failed attempts), ``image_size``,
    ``splits`` ({split: {episodes, records}}), ``length`` ({min, mean, max} records),
    ``duration_s`` (total, at the control rate), ``bytes_on_disk``, ``bytes_per_record`` (episode
    groups / records), ``image_bytes_per_record``, and with ``labels``: ``label_mean`` (3,) and
    ``label_abs_mean`` (3,) over all displacement labels (heading frame: x forward, y left, z
    up); and ``expert_labels``: None for a dataset without them (format 1), else ``{episodes,
    labelled, flown_by: {expert, learner, noise}, label_mean, label_abs_mean}`` over the records.
    """
    ds = open_dataset(path, verify=verify)
    entries = ds.entries
    records = sum(e.length for e in entries)
    lengths = np.array([e.length for e in entries], dtype=np.float64)
    attempts = sum(e.attempt + 1 for e in entries)
    image_bytes = sum(folder_bytes(ds.root / EPISODES_GROUP / e.name / IMAGE) for e in entries)
    episode_bytes = sum(folder_bytes(ds.root / EPISODES_GROUP / e.name) for e in entries)
    summary: dict[str, Any] = {
        "path": str(ds.root),
        "config": ds.config,
        "code_version": ds.manifest.code_version,
        "requested": ds.manifest.requested_episodes,
        "episodes": len(entries),
        "skipped": dict(ds.skipped),
        "records": records,
        "attempts": attempts,
        "kept_fraction": len(entries) / attempts if attempts else None,
        "failures": dict(Counter(r for e in entries for r in e.failures).most_common()),
        "image_size": list(ds.manifest.image_size) if ds.manifest.image_size else None,
        "splits": {
            s: {"episodes": len(ds.split(s)), "records": sum(e.length for e in ds.split(s))}
            for s in SPLITS
        },
        "length": {
            "min": int(lengths.min()) if entries else 0,
            "mean": float(lengths.mean()) if entries else 0.0,
            "max": int(lengths.max()) if entries else 0,
        },
        "duration_s": sum(e.length / float(ds.attrs(e.slot)["control_rate_hz"]) for e in entries),
        "bytes_on_disk": folder_bytes(ds.root),
        "bytes_per_record": episode_bytes / records if records else None,
        "image_bytes_per_record": image_bytes / records if records else None,
    }
    if labels:
        all_labels = [
            lab for e in entries
            if (lab := direction_labels(ds.read(e.slot, POSITION), ds.read(e.slot, QUATERNION)))
            is not None
        ]
        stacked = np.concatenate(all_labels) if all_labels else np.zeros((0, 3), np.float32)
        summary["label_mean"] = stacked.mean(axis=0).tolist() if len(stacked) else None
        summary["label_abs_mean"] = np.abs(stacked).mean(axis=0).tolist() if len(stacked) else None
        summary["expert_labels"] = expert_label_counts(ds)
    return summary


def expert_label_counts(ds: Any) -> dict[str, Any] | None:
    """Over the readable episodes of an opened dataset that carry expert labels: ``{episodes,
    labelled, flown_by: {expert, learner, noise}, label_mean, label_abs_mean}`` (records);
    None when none does (dataset format 1)."""
    with_labels = [e for e in ds.entries if ds.has_expert_labels(e.slot)]
    if not with_labels:
        return None
    flown: Counter[str] = Counter()
    labelled, vectors = 0, []
    for e in with_labels:
        who = ds.read(e.slot, FLOWN_BY)
        flown.update(FLOWN_BY_NAMES[int(c)] for c in who)
        ok = ds.read(e.slot, LABELLED)
        labelled += int(ok.sum())
        vectors.append(ds.read(e.slot, LABEL)[ok])
    stacked = np.concatenate(vectors) if vectors else np.zeros((0, 3), np.float32)
    return {"episodes": len(with_labels), "labelled": labelled,
            "flown_by": {name: flown.get(name, 0) for name in FLOWN_BY_NAMES.values()},
            "label_mean": stacked.mean(axis=0).tolist() if len(stacked) else None,
            "label_abs_mean": np.abs(stacked).mean(axis=0).tolist() if len(stacked) else None}


def print_summary(summary: dict[str, Any]) -> None:
    """Print a summary from :func:`dataset_summary` as rich tables."""
    from rich.console import Console
    from rich.table import Table

    console = Console()
    cfg = summary["config"]
    head = Table(title=f"dataset {summary['path']}", show_header=False)
    head.add_column("key", style="bold")
    head.add_column("value")
    size = summary["image_size"]
    rows = [
        ("config", ", ".join(f"{k}={v}" for k, v in cfg.items() if k != "expert")),
        ("code version", summary["code_version"]),
        ("episodes", f"{summary['episodes']} of {summary['requested']} requested"
         + (f", {len(summary['skipped'])} corrupt skipped" if summary["skipped"] else "")),
        ("attempts", f"{summary['attempts']} (kept {_pct(summary['kept_fraction'])})"
         + "".join(f", {r} x{n}" for r, n in summary["failures"].items())),
        ("records", f"{summary['records']} ({summary['duration_s']:.0f} s of flight)"),
        ("image size", f"{size[0]}x{size[1]}" if size else "-"),
        ("length (records)", "min {min}, mean {mean:.1f}, max {max}".format(**summary["length"])),
        ("on disk", f"{summary['bytes_on_disk'] / 1e6:.2f} MB"),
        ("bytes/record", _num(summary["bytes_per_record"])
         + f" (images {_num(summary['image_bytes_per_record'])})"),
    ]
    for key, value in rows:
        head.add_row(key, value)
    console.print(head)
    splits = Table(title="splits")
    for col in ("split", "episodes", "records"):
        splits.add_column(col)
    for name, s in summary["splits"].items():
        splits.add_row(name, str(s["episodes"]), str(s["records"]))
    console.print(splits)
    if summary.get("label_mean") is not None:
        lab = Table(title="labels (heading frame)")
        for col in ("statistic", "x forward", "y left", "z up"):
            lab.add_column(col)
        lab.add_row("mean", *(f"{v:+.3f}" for v in summary["label_mean"]))
        lab.add_row("mean |label|", *(f"{v:.3f}" for v in summary["label_abs_mean"]))
        expert = summary.get("expert_labels")
        if expert and expert["label_mean"] is not None:
            lab.add_row("expert mean", *(f"{v:+.3f}" for v in expert["label_mean"]))
            lab.add_row("expert mean |label|", *(f"{v:.3f}" for v in expert["label_abs_mean"]))
        console.print(lab)
        if expert:
            who = ", ".join(f"{k} {v}" for k, v in expert["flown_by"].items())
            console.print(f"expert labels: {expert['labelled']} of {summary['records']} records labelled; "
                          f"flown by {who}")
        else:
            console.print("expert labels: none (dataset format 1: train with --label displacement)")
    for name, reason in summary["skipped"].items():
        console.print(f"[red]skipped {name}[/red]: {reason}")


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:,.0f}"
