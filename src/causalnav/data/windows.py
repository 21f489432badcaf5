"""Training windows: :class:`WindowDataset` cuts episodes into windows of ``window + 1`` records.

Item ``i`` is ``(images, labels float32 (window, 3))``: ``images`` are the window's uint8 frames
``(window, H, W, 3)`` turned into the model input by ``transform`` (the policy's own recipe,
:func:`causalnav.models.inputs.frames_to_input`, which training passes: ``float32 (window, 3, H,
W)`` in [0, 1]; data does not import the models), or the uint8 frames as a tensor without one.
With ``label="displacement"`` (the paper's) label j is the unit direction of ``p(s+j+1) -
p(s+j)`` in the heading frame of record ``s+j`` (see :mod:`causalnav.data.labels`; hovering
records carry the previous label); with ``label="expert"`` it is the expert's recorded label of
record ``s+j`` (the ``label`` array of dataset format 2: what the expert wanted to fly from that
state, NaN where it could not label it, which the loss leaves out); with ``label="target"`` it
is the unit direction from record ``s+j``'s position to the target, in its heading frame (the
straight line; privileged state, at training time only; NaN where there is no target); with
``label="avoid"`` it is record ``s+j``'s avoid label (:mod:`causalnav.expert.avoid`: the target
direction where its corridor is free in the frame's depth, else the free direction in view
closest to it), computed into the dataset by :func:`causalnav.data.relabel.relabel`. Windows start every
``stride`` records (default 1: dense windows; the paper took one window per run). The split
(``train``, ``val``, and ``test`` in datasets that hold one out; ``all``: every episode) is by
episode and seeded: by default the one stored in the manifest. :class:`ConcatWindows` joins the
windows of several datasets (DAgger's rounds beside the expert's data).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset as TorchDataset

from causalnav.data.labels import direction_labels, target_labels
from causalnav.data.manifest import SPLITS, assign_splits
from causalnav.data.reader import Dataset, Verify, open_dataset
from causalnav.data.relabel import read_relabelled
from causalnav.data.schema import IMAGE, LABEL, POSITION, QUATERNION, TARGET
from causalnav.errors import ConfigError, DataError

log = logging.getLogger(__name__)

DEFAULT_WINDOW = 64
#: What a window's labels are: the direction of the flown displacement (the paper's), the
#: expert's recorded label of each state, the straight direction to the target from each state, or
#: the direction around what is in view (computed by ``causalnav data relabel DATA --label avoid``).
LABEL_KINDS = ("displacement", "expert", "target", "avoid")
#: The pseudo-split of every episode of a dataset (extra training data).
ALL_EPISODES = "all"


def check_label_kind(label: object) -> str:
    """``label`` if it is one of :data:`LABEL_KINDS`, else ``ConfigError``."""
    if label not in LABEL_KINDS:
        raise ConfigError(f"label={label!r}; use one of {', '.join(LABEL_KINDS)}")
    return str(label)


def window_starts(length: int, window: int, stride: int) -> range:
    """Start records of the windows cut from an episode of ``length`` records: a window of
    ``window`` steps needs ``window + 1`` records (its last label looks one record ahead)."""
    return range(0, length - window, stride)


class WindowDataset(TorchDataset[tuple[torch.Tensor, torch.Tensor]]):
    """Windows of one split of a dataset folder, as a ``torch.utils.data.Dataset``.

    Args:
        path: dataset folder (written by ``causalnav collect`` or :class:`DatasetWriter`), or a
            :class:`~causalnav.data.reader.Dataset` already opened (then ``verify`` is unused).
        split: ``"train"``, ``"val"`` or ``"test"`` (``DataError`` for ``"test"`` when the
            dataset holds no test split: see :attr:`Manifest.has_test_split`), or ``"all"``.
        window: steps per item (records read: ``window + 1``), default 64.
        stride: records between window starts, default 1 (dense).
        val_fraction, test_fraction, split_seed: override the split stored in the manifest (by
            episode, seeded; ``None`` keeps the stored value).
        in_memory: load the split's images into RAM once (small datasets; fastest).
        verify: episode checks when opening (see :func:`open_dataset`).
        transform: uint8 frames ``(window, H, W, 3)`` (numpy) -> the images of an item; the
            model's input is :func:`causalnav.models.inputs.frames_to_input`. None: the uint8
            frames as a tensor ``(window, H, W, 3)``.
        label: ``"displacement"`` or ``"expert"`` (see the module docstring; ``DataError`` when
            an episode holds no expert labels: one written in dataset format 1).
        whole_episodes: use every labelled record, however short the episode (DAgger's crashes
            end early, and their last records are the ones that matter): an episode shorter
            than a window gives one window padded with its last frame and NaN labels (left out
            of the loss), and every longer one also gives the window that ends at its end.

    Raises ``DataError`` when no episode of the split has ``window + 1`` records. Episodes that
    are too short, or in which the drone never moves, are left out (logged).
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | Dataset,
        split: str = "train",
        window: int = DEFAULT_WINDOW,
        stride: int | None = None,
        *,
        val_fraction: float | None = None,
        test_fraction: float | None = None,
        split_seed: int | None = None,
        in_memory: bool = False,
        verify: Verify = "quick",
        transform: Callable[[np.ndarray], torch.Tensor] | None = None,
        label: str = "displacement",
        whole_episodes: bool = False,
    ) -> None:
        if split not in (*SPLITS, ALL_EPISODES):
            raise ConfigError(f"split={split!r}; use one of {[*SPLITS, ALL_EPISODES]}")
        self.label = check_label_kind(label)
        if not isinstance(window, int) or window < 1:
            raise ConfigError(f"window={window!r}; use a positive number of steps, e.g. 64")
        stride = 1 if stride is None else stride
        if not isinstance(stride, int) or stride < 1:
            raise ConfigError(f"stride={stride!r}; use a positive number of records, e.g. 1 or 64")
        self.dataset: Dataset = path if isinstance(path, Dataset) else open_dataset(path, verify=verify)
        self.split, self.window, self.stride = split, window, stride
        self.transform = transform
        self.slots = self._split_slots(val_fraction, test_fraction, split_seed)
        if split == "test" and not self.slots:
            raise DataError(
                f"{self.dataset.root} holds no test split (its manifest has test_fraction "
                f"{self.dataset.manifest.test_fraction}, or no readable test episode); collect "
                "with --test-fraction 0.2, or pass test_fraction to re-split"
            )
        self._labels: dict[int, np.ndarray] = {}
        #: records of the episodes shorter than a window (padded to one), by slot
        self._short: dict[int, int] = {}
        starts: list[tuple[int, int]] = []
        short, still = [], []
        for slot in self.slots:
            length = self.dataset.entry(slot).length
            if length < window + 1 and not (whole_episodes and length >= 2):
                short.append(slot)
                continue
            labels = self._read_labels(slot)
            if labels is None:
                still.append(slot)
                continue
            if length < window + 1:  # whole_episodes: one padded window
                pad = np.full((window - len(labels), 3), np.nan, dtype=np.float32)
                self._labels[slot] = np.concatenate([labels, pad]) if len(pad) else labels[:window]
                self._short[slot] = length
                starts.append((slot, 0))
                continue
            self._labels[slot] = labels
            mine = list(window_starts(length, window, stride))
            if whole_episodes and mine[-1] != length - window - 1:
                mine.append(length - window - 1)  # the window that ends at the episode's end
            starts += [(slot, s) for s in mine]
        if short or still:
            log.info("%s split %s: left out %d episodes shorter than %d records, %d without a "
                     "label", self.dataset.root, split, len(short), window + 1, len(still))
        if not starts:
            longest = max((self.dataset.entry(s).length for s in self.slots), default=0)
            raise DataError(
                f"no window of {window + 1} records fits in the {split!r} split of "
                f"{self.dataset.root} ({len(self.slots)} episodes, longest {longest} records, "
                f"{len(still)} without a label); use a smaller window or collect longer/more episodes"
            )
        self.windows = np.asarray(starts, dtype=np.int64)
        self._images: dict[int, np.ndarray] = {}
        if in_memory:
            for slot in self._labels:
                self._images[slot] = self.dataset.read(slot, IMAGE)

    def _read_labels(self, slot: int) -> np.ndarray | None:
        """Labels of a whole episode, ``float32 (T-1 or T, 3)``, or None when there are none."""
        if self.label == "displacement":
            return direction_labels(self.dataset.read(slot, POSITION), self.dataset.read(slot, QUATERNION))
        if self.label == "target":
            return target_labels(self.dataset.read(slot, POSITION), self.dataset.read(slot, TARGET),
                                 self.dataset.read(slot, QUATERNION), task=self.dataset.attrs(slot).get("task"),
                                 where=f"episode {self.dataset.entry(slot).name} of {self.dataset.root}")
        if self.label == "avoid":  # DataError with the relabel command when not computed yet
            labels = read_relabelled(self.dataset, slot, "avoid")[0]
            return labels if np.isfinite(labels).all(axis=1).any() else None
        if not self.dataset.has_expert_labels(slot):
            raise DataError(
                f"episode {self.dataset.entry(slot).name} of {self.dataset.root} holds no expert "
                "labels (dataset format 1, collected before they were recorded); train with "
                "--label displacement, or collect the dataset again")
        labels = np.asarray(self.dataset.read(slot, LABEL), dtype=np.float32)
        return labels if np.isfinite(labels).all(axis=1).any() else None

    def _split_slots(self, val_fraction: float | None, test_fraction: float | None,
                     split_seed: int | None) -> list[int]:
        manifest = self.dataset.manifest
        if self.split == ALL_EPISODES:
            return [e.slot for e in self.dataset.entries]
        if val_fraction is None and test_fraction is None and split_seed is None:
            return [e.slot for e in self.dataset.split(self.split)]
        vf = manifest.val_fraction if val_fraction is None else val_fraction
        tf = manifest.test_fraction if test_fraction is None else test_fraction
        seed = manifest.split_seed if split_seed is None else split_seed
        splits = assign_splits(manifest.requested_episodes, vf, seed, tf)
        return [e.slot for e in self.dataset.entries if splits[e.slot] == self.split]

    @property
    def image_size(self) -> tuple[int, int]:
        """(H, W) pixels."""
        return self.dataset.image_size

    @property
    def episodes(self) -> list[int]:
        """Slots that contribute windows."""
        return sorted(self._labels)

    def labels(self, slot: int) -> np.ndarray:
        """All labels ``float32 (T-1, 3)`` (expert labels: ``(T, 3)``) of a contributing episode."""
        return self._labels[slot]

    def __len__(self) -> int:
        return len(self.windows)

    def window_index(self, index: int) -> tuple[int, int]:
        """``(slot, first record)`` of item ``index``."""
        slot, start = self.windows[index]
        return int(slot), int(start)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        if not -len(self) <= index < len(self):
            raise IndexError(f"window {index} out of range for {len(self)} windows")
        slot, start = self.window_index(index)
        stop = min(start + self.window, self._short.get(slot, start + self.window))
        if slot in self._images:
            frames = self._images[slot][start:stop]
        else:
            frames = self.dataset.read(slot, IMAGE, start, stop)
        if len(frames) < self.window:  # a short episode: its last frame held
            frames = np.concatenate([frames, np.repeat(frames[-1:], self.window - len(frames), axis=0)])
        frames = np.ascontiguousarray(frames)
        stop = start + self.window
        images = self.transform(frames) if self.transform is not None else torch.from_numpy(frames)
        labels = torch.from_numpy(self._labels[slot][start:stop].copy())
        return images, labels

    def describe(self) -> dict[str, Any]:
        """Counts for logs: split, episodes, windows, window, stride, image size."""
        return {"split": self.split, "episodes": len(self._labels), "windows": len(self),
                "window": self.window, "stride": self.stride, "image_size": list(self.image_size),
                "label": self.label}


class ConcatWindows(TorchDataset[tuple[torch.Tensor, torch.Tensor]]):
    """The windows of several :class:`WindowDataset` parts (the same window, stride and image
    size), one after the other; an episode is keyed ``(part, slot)``."""

    def __init__(self, parts: list[WindowDataset]) -> None:
        if not parts:
            raise ConfigError("ConcatWindows needs at least one WindowDataset")
        first = parts[0]
        for part in parts[1:]:
            if (part.window, part.image_size, part.label) != (first.window, first.image_size, first.label):
                raise DataError(
                    f"{part.dataset.root} ({part.image_size[0]} px, window {part.window}, "
                    f"{part.label} labels) cannot train beside {first.dataset.root} "
                    f"({first.image_size[0]} px, window {first.window}, {first.label} labels)")
        self.parts = parts
        self.window, self.stride, self.label = first.window, first.stride, first.label
        self.offsets = np.cumsum([0] + [len(p) for p in parts])

    @property
    def image_size(self) -> tuple[int, int]:
        return self.parts[0].image_size

    @property
    def episodes(self) -> list[tuple[int, int]]:
        return [(i, slot) for i, part in enumerate(self.parts) for slot in part.episodes]

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def _locate(self, index: int) -> tuple[int, int]:
        if not -len(self) <= index < len(self):
            raise IndexError(f"window {index} out of range for {len(self)} windows")
        index %= len(self)
        part = int(np.searchsorted(self.offsets, index, side="right") - 1)
        return part, index - int(self.offsets[part])

    def window_index(self, index: int) -> tuple[tuple[int, int], int]:
        part, local = self._locate(index)
        slot, start = self.parts[part].window_index(local)
        return (part, slot), start

    def labels(self, key: tuple[int, int]) -> np.ndarray:
        return self.parts[key[0]].labels(key[1])

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        part, local = self._locate(index)
        return self.parts[part][local]
