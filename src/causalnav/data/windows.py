"""Training windows: :class:`WindowDataset` cuts episodes into windows of ``window + 1`` records.

Item ``i`` is ``(images, labels float32 (window, 3))``: ``images`` are the window's uint8 frames
``(window, H, W, 3)`` turned into the model input by ``transform`` (the policy's own recipe,
:func:`causalnav.models.inputs.frames_to_input`, which training passes: ``float32 (window, 3, H,
W)`` in [0, 1]; data does not import the models), or the uint8 frames as a tensor without one.
Label j is the unit direction of ``p(s+j+1) - p(s+j)`` in the heading frame of record ``s+j``
(see :mod:`causalnav.data.labels`; hovering records carry the previous label). Windows start
every ``stride`` records (default 1: dense windows; the paper took one window per run). The split
(``train``, ``val``, and ``test`` in datasets that hold one out) is by episode and seeded: by
default the one stored in the manifest.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset as TorchDataset

from causalnav.data.labels import direction_labels
from causalnav.data.manifest import SPLITS, assign_splits
from causalnav.data.reader import Dataset, Verify, open_dataset
from causalnav.data.schema import IMAGE, POSITION, QUATERNION
from causalnav.errors import ConfigError, DataError

log = logging.getLogger(__name__)

DEFAULT_WINDOW = 64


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
            dataset holds no test split: see :attr:`Manifest.has_test_split`).
        window: steps per item (records read: ``window + 1``), default 64.
        stride: records between window starts, default 1 (dense).
        val_fraction, test_fraction, split_seed: override the split stored in the manifest (by
            episode, seeded; ``None`` keeps the stored value).
        in_memory: load the split's images into RAM once (small datasets; fastest).
        verify: episode checks when opening (see :func:`open_dataset`).
        transform: uint8 frames ``(window, H, W, 3)`` (numpy) -> the images of an item; the
            model's input is :func:`causalnav.models.inputs.frames_to_input`. None: the uint8
            frames as a tensor ``(window, H, W, 3)``.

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
    ) -> None:
        if split not in SPLITS:
            raise ConfigError(f"split={split!r}; use one of {list(SPLITS)}")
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
        starts: list[tuple[int, int]] = []
        short, still = [], []
        for slot in self.slots:
            length = self.dataset.entry(slot).length
            if length < window + 1:
                short.append(slot)
                continue
            labels = direction_labels(
                self.dataset.read(slot, POSITION), self.dataset.read(slot, QUATERNION)
            )
            if labels is None:
                still.append(slot)
                continue
            self._labels[slot] = labels
            starts += [(slot, s) for s in window_starts(length, window, stride)]
        if short or still:
            log.info("%s split %s: left out %d episodes shorter than %d records, %d that never "
                     "move", self.dataset.root, split, len(short), window + 1, len(still))
        if not starts:
            longest = max((self.dataset.entry(s).length for s in self.slots), default=0)
            raise DataError(
                f"no window of {window + 1} records fits in the {split!r} split of "
                f"{self.dataset.root} ({len(self.slots)} episodes, longest {longest} records, "
                f"{len(still)} never move); use a smaller window or collect longer/more episodes"
            )
        self.windows = np.asarray(starts, dtype=np.int64)
        self._images: dict[int, np.ndarray] = {}
        if in_memory:
            for slot in self._labels:
                self._images[slot] = self.dataset.read(slot, IMAGE)

    def _split_slots(self, val_fraction: float | None, test_fraction: float | None,
                     split_seed: int | None) -> list[int]:
        manifest = self.dataset.manifest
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
        """All labels ``float32 (T-1, 3)`` of a contributing episode."""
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
        stop = start + self.window
        if slot in self._images:
            frames = self._images[slot][start:stop]
        else:
            frames = self.dataset.read(slot, IMAGE, start, stop)
        frames = np.ascontiguousarray(frames)
        images = self.transform(frames) if self.transform is not None else torch.from_numpy(frames)
        labels = torch.from_numpy(self._labels[slot][start:stop].copy())
        return images, labels

    def describe(self) -> dict[str, Any]:
        """Counts for logs: split, episodes, windows, window, stride, image size."""
        return {"split": self.split, "episodes": len(self._labels), "windows": len(self),
                "window": self.window, "stride": self.stride, "image_size": list(self.image_size)}
