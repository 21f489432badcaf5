"""What the analysis commands read: trained runs and recorded datasets, checked against each other.

- :func:`load_runs`: run folders (or checkpoint files) -> :class:`~causalnav.models.LoadedRun`
  (eval mode, CPU), with unique labels for tables and figures (:func:`run_labels`).
- :func:`open_source`: a dataset folder written by ``causalnav collect``, or the ``flights/``
  folder of a cell written by ``causalnav evaluate --video N`` (the same format).
- :func:`check_image_sizes`: every run takes the dataset's frames (ConfigError naming both sizes).
- :func:`episode_entry`: the episode of a slot, or a ConfigError giving the range of slots.
- :func:`split_entries`: the episodes of a split (``train``, ``val``, ``test``) or ``all``; a
  dataset without episodes in that split is a DataError that lists the splits it has.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from causalnav.errors import ConfigError, DataError

if TYPE_CHECKING:
    from causalnav.data.manifest import EpisodeEntry
    from causalnav.data.reader import Dataset
    from causalnav.models.run import LoadedRun

__all__ = [
    "ALL_SPLITS",
    "camera_of",
    "check_image_sizes",
    "episode_entry",
    "load_runs",
    "open_source",
    "run_labels",
    "split_entries",
]

#: The name that selects every episode, whatever its split (e.g. a ``flights/`` folder).
ALL_SPLITS = "all"


def load_runs(paths: Sequence[str | os.PathLike[str]]) -> list[LoadedRun]:
    """Load each run (``best.ckpt`` of a run folder, or a checkpoint file) on the CPU, eval mode.

    A missing folder or one without a checkpoint is a DataError naming it (from
    :func:`causalnav.models.load_run`); no run at all is a ConfigError.
    """
    from causalnav.models import load_run

    if not paths:
        raise ConfigError("give at least one run folder (--run runs/<task>-<world>/<model>/seed<k>)")
    return [load_run(p) for p in paths]


def run_labels(runs: Sequence[LoadedRun]) -> list[str]:
    """``<model>/seed<k>`` per run; repeated names get ``#2``, ``#3``, ... so each label is unique."""
    seen: Counter[str] = Counter()
    labels = []
    for run in runs:
        seen[run.name] += 1
        labels.append(run.name if seen[run.name] == 1 else f"{run.name}#{seen[run.name]}")
    return labels


def open_source(path: str | os.PathLike[str]) -> Dataset:
    """Open a dataset or flights folder (quick checks); DataError when it is missing or empty."""
    from causalnav.data.reader import open_dataset

    dataset = open_dataset(path)
    if not dataset.entries:
        raise DataError(f"{dataset.root} holds no readable episode; collect some with "
                        "`causalnav collect` or fly some with `causalnav evaluate --video N`")
    return dataset


def check_image_sizes(runs: Sequence[LoadedRun], dataset: Dataset) -> int:
    """The dataset's square image side (px), after checking that every run takes it.

    ConfigError naming both sizes when a run was trained on another size (re-collect, or pick a
    run of that size).
    """
    height, width = dataset.image_size
    for run, label in zip(runs, run_labels(runs), strict=True):
        size = int(run.policy.config.image_size)
        if (height, width) != (size, size):
            raise ConfigError(
                f"run {label} ({run.path.parent}) takes {size}x{size} frames but the dataset "
                f"{dataset.root} holds {height}x{width} frames; use a dataset collected with "
                f"--image-size {size} (or evaluated with that run), or a run trained on "
                f"{height}x{width} frames"
            )
    return int(height)


def episode_entry(dataset: Dataset, episode: int) -> EpisodeEntry:
    """The readable episode in slot ``episode``; ConfigError stating the slots there are."""
    slots = [e.slot for e in dataset.entries]
    if isinstance(episode, bool) or not isinstance(episode, int) or episode not in slots:
        lo, hi = min(slots), max(slots)
        contiguous = slots == list(range(lo, hi + 1))
        have = f"{lo}..{hi}" if contiguous else f"{lo}..{hi} (readable: {slots})"
        raise ConfigError(
            f"--episode {episode!r} is out of range: {dataset.root} holds episodes {have}"
        )
    return dataset.entry(episode)


def split_entries(dataset: Dataset, split: str) -> list[EpisodeEntry]:
    """The readable episodes of ``split`` (``train``, ``val``, ``test``) or all of them (``all``).

    A split with no episode (a dataset collected before test splits existed, one of 2 episodes,
    or a ``flights/`` folder, whose episodes are all ``train``) is a DataError that lists the
    splits the dataset has and how to get a test split.
    """
    if split == ALL_SPLITS:
        return list(dataset.entries)
    counts = Counter(e.split for e in dataset.entries)
    try:
        entries = dataset.split(split)
    except ConfigError as err:  # a reader that predates the test split
        raise ConfigError(f"{err}; or use --split {ALL_SPLITS}") from err
    if not entries:
        have = ", ".join(f"{name} {n}" for name, n in sorted(counts.items()))
        raise DataError(
            f"{dataset.root} has no episode in the {split!r} split (it holds {have}); collect "
            "with --test-fraction > 0 and 3 or more episodes for a test split, or choose "
            f"--split {' | '.join(sorted(counts))} | {ALL_SPLITS}"
        )
    return entries


def camera_of(attrs: dict[str, Any]) -> dict[str, Any]:
    """The episode's camera settings (``fovy_deg``, body-frame ``pos``, ``quat``); episodes that
    predate the attribute were recorded with the default camera."""
    camera = attrs.get("camera")
    if camera:
        return dict(camera)
    from causalnav.sim.drone import camera_settings

    return camera_settings()


def run_folder(run: LoadedRun) -> Path:
    """The folder of a loaded run (its checkpoint's parent)."""
    return run.path.parent
