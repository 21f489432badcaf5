"""Data for training: what a dataset folder holds (:class:`DatasetInfo`), the seeded per-epoch
shuffle (:class:`EpochShuffleSampler`) and the Lightning data module of 64-step windows.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from causalnav.errors import DataError
from causalnav.training.config import TrainConfig
from causalnav.training.module import SHUFFLE_STREAM, epoch_seed


@dataclass(frozen=True)
class DatasetInfo:
    """What training needs to know about a dataset folder (JSON-able, stored in checkpoints).

    Attributes:
        path: absolute path of the dataset folder.
        name: the folder's name.
        dataset_id: ``"sha256:<16 hex>"`` over the manifest config and the episodes' checksums.
        task: task name (``"static"``, ``"chase"``, ``"hiking"``, ...).
        world: world kind (``"forest"``, ``"neighborhood"``, ...).
        image_size: side of the square images, pixels.
        train_lengths: records of each training episode.
        val_lengths: records of each validation episode.
        speed: the flight speed of the recorded pilot, m/s (the expert's ``speed``; for data
            without one, the median commanded speed).
        yaw: the recorded pilot's yaw rule (``"target"`` or ``"velocity"``).
        control_rate_hz: the recording rate, Hz.
    """

    path: str
    name: str
    dataset_id: str
    task: str
    world: str
    image_size: int
    train_lengths: tuple[int, ...]
    val_lengths: tuple[int, ...]
    speed: float
    yaw: str
    control_rate_hz: float

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["train_lengths"], d["val_lengths"] = list(self.train_lengths), list(self.val_lengths)
        return d

    def check_window(self, window: int) -> None:
        """``DataError`` unless both splits hold an episode of at least ``window + 1`` records."""
        for split, lengths in (("train", self.train_lengths), ("val", self.val_lengths)):
            if not any(n >= window + 1 for n in lengths):
                raise DataError(
                    f"no {split!r} episode of {self.path} has the {window + 1} records a "
                    f"{window}-step window needs (its {split} episodes have "
                    f"{sorted(lengths) or 'no'} records); collect longer or more episodes, "
                    "or lower --window"
                )


def _name_of(value: Any) -> str | None:
    if isinstance(value, str) and value:
        return value
    if isinstance(value, dict):
        for key in ("kind", "name"):
            if isinstance(value.get(key), str):
                return value[key]
    return None


def _world_from_env_id(env_id: Any) -> str | None:
    if not isinstance(env_id, str) or not env_id:
        return None
    name = env_id.split("/")[-1].split("-v")[0]
    return name.lower() or None


def read_dataset_info(path: str | os.PathLike[str] | Any, val_fraction: float | None = None) -> DatasetInfo:
    """Describe a dataset folder (a path, or a :class:`~causalnav.data.reader.Dataset` already
    opened); ``DataError`` when it is not a dataset.

    ``val_fraction`` re-splits the episodes (seeded, by episode, as ``WindowDataset`` does);
    ``None`` keeps the split stored in the manifest.

    Task and world come from the manifest's config (``task``; ``world`` as a name or a world
    spec dict with ``kind``), else from the first episode's attributes (``task``, ``world``,
    ``env_id`` such as ``causalnav/Forest-v0``).
    """
    from causalnav.data.manifest import assign_splits
    from causalnav.data.reader import Dataset, open_dataset

    dataset = path if isinstance(path, Dataset) else open_dataset(Path(path).expanduser().resolve())
    root = Path(dataset.root).expanduser().resolve()
    if not dataset.entries:
        raise DataError(f"{root} holds no readable episode; collect some with `causalnav collect`")
    config = dataset.config
    first = dataset.attrs(dataset.entries[0].slot)
    task = _name_of(config.get("task")) or _name_of(first.get("task"))
    world = (_name_of(config.get("world")) or _name_of(first.get("world"))
             or _world_from_env_id(config.get("env_id")) or _world_from_env_id(first.get("env_id")))
    if task is None or world is None:
        raise DataError(f"{root}: the manifest names no task or world (config {config}); "
                        "it was not written by causalnav collect")
    h, w = dataset.image_size
    if h != w:
        raise DataError(f"{root} holds {h}x{w} images; the models take square images")
    digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode())
    for entry in dataset.entries:
        digest.update(f"{entry.slot}:{entry.checksum}".encode())
    manifest = dataset.manifest
    if val_fraction is None:
        split_of = {e.slot: e.split for e in dataset.entries}
    else:
        splits = assign_splits(manifest.requested_episodes, val_fraction, manifest.split_seed)
        split_of = {e.slot: splits[e.slot] for e in dataset.entries}
    expert = config.get("expert") or first.get("expert") or {}
    if "speed" in expert:
        speed = float(expert["speed"])
    else:
        command = dataset.read(dataset.entries[0].slot, "command")
        moving = np.linalg.norm(command[:, :3], axis=1)
        speed = float(np.median(moving[moving > 1e-3])) if (moving > 1e-3).any() else 0.0
    return DatasetInfo(
        path=str(root), name=root.name, dataset_id="sha256:" + digest.hexdigest()[:16],
        task=task.lower(), world=world.lower(), image_size=int(h),
        train_lengths=tuple(e.length for e in dataset.entries if split_of[e.slot] == "train"),
        val_lengths=tuple(e.length for e in dataset.entries if split_of[e.slot] == "val"),
        speed=speed, yaw=str(expert.get("yaw", "target")),
        control_rate_hz=float(first["control_rate_hz"]),
    )


class EpochShuffleSampler(Sampler[int]):
    """A permutation of ``range(n)`` that depends only on ``(seed, epoch)``.

    Lightning calls :meth:`set_epoch` before each epoch, so a resumed run draws the same order
    as an uninterrupted one. ``generator``, when given, is re-seeded from the same pair: it is
    the ``DataLoader``'s generator that seeds worker processes.
    """

    def __init__(self, n: int, seed: int, epoch: int = 0,
                 generator: torch.Generator | None = None) -> None:
        self.n, self.seed, self.generator = int(n), int(seed), generator
        self.set_epoch(epoch)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)
        if self.generator is not None:
            self.generator.manual_seed(epoch_seed(self.seed, self.epoch, SHUFFLE_STREAM + 1))

    def __iter__(self) -> Iterator[int]:
        g = torch.Generator().manual_seed(epoch_seed(self.seed, self.epoch, SHUFFLE_STREAM))
        return iter(torch.randperm(self.n, generator=g).tolist())

    def __len__(self) -> int:
        return self.n


class WindowDataModule(pl.LightningDataModule):
    """Training and validation windows ``(images (64, 3, H, W) in [0, 1], labels (64, 3))``.

    Batches are ``(B, 64, 3, H, W)`` and ``(B, 64, 3)``; the training order is reshuffled each
    epoch from ``(seed, epoch)`` (on several devices by Lightning's ``DistributedSampler``,
    seeded the same way), validation keeps the stored order.
    """

    def __init__(self, config: TrainConfig, info: DatasetInfo, dataset: Any = None) -> None:
        super().__init__()
        self.config, self.info = config, info
        #: the opened (and verified) dataset, shared by both splits; None: open ``info.path``
        self.dataset = dataset
        self.train_set: Dataset[Any] | None = None
        self.val_set: Dataset[Any] | None = None

    def _windows(self, split: str) -> Dataset[Any]:
        from causalnav.data.windows import WindowDataset

        config = self.config
        stride = config.stride if split == "train" else (config.val_stride or config.window)
        windows = WindowDataset(self.dataset or self.info.path, split, window=config.window, stride=stride,
                                val_fraction=config.val_fraction, in_memory=config.in_memory)
        if len(windows) == 0:
            raise DataError(f"the {split!r} split of {self.info.path} yields no "
                            f"{self.config.window}-step window; collect longer episodes")
        return windows

    def setup(self, stage: str | None = None) -> None:
        if self.train_set is None:
            self.info.check_window(self.config.window)
            self.train_set = self._windows("train")
            self.val_set = self._windows("val")

    @property
    def num_train_windows(self) -> int:
        self.setup()
        return len(self.train_set)  # type: ignore[arg-type]

    @property
    def num_val_windows(self) -> int:
        self.setup()
        return len(self.val_set)  # type: ignore[arg-type]

    def _loader(self, dataset: Dataset[Any], sampler: Sampler[int] | None,
                generator: torch.Generator | None) -> DataLoader[Any]:
        workers = self.config.num_workers
        return DataLoader(
            dataset, batch_size=self.config.batch_size, sampler=sampler, shuffle=False,
            num_workers=workers, persistent_workers=False, generator=generator,
            pin_memory=torch.cuda.is_available(), drop_last=False,
        )

    def train_dataloader(self) -> DataLoader[Any]:
        self.setup()
        assert self.train_set is not None
        if self.trainer is not None and self.trainer.world_size > 1:
            # data-parallel: Lightning swaps in a DistributedSampler seeded with the global seed
            # and re-shuffled by epoch, which is what this loader asks for with shuffle=True
            return DataLoader(self.train_set, batch_size=self.config.batch_size, shuffle=True,
                              num_workers=self.config.num_workers)
        generator = torch.Generator()
        # The loader may be built after a resume: start from the epoch the trainer is at.
        epoch = self.trainer.current_epoch if self.trainer is not None else 0
        sampler = EpochShuffleSampler(len(self.train_set), self.config.seed, epoch, generator)  # type: ignore[arg-type]
        return self._loader(self.train_set, sampler, generator)

    def val_dataloader(self) -> DataLoader[Any]:
        self.setup()
        assert self.val_set is not None
        return self._loader(self.val_set, None, None)
