"""Data for training: what a dataset folder holds (:class:`DatasetInfo`), the seeded per-epoch
shuffle (:class:`EpochShuffleSampler`, sharded over processes under DDP), the evaluation shards
(:class:`ShardSampler`) and the Lightning data module of 64-step windows (train, val, test).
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
        dataset_id: ``"sha256:<16 hex>"`` over the manifest config (in the form of
            :func:`causalnav.data.manifest.identity_config`) and the episodes' checksums.
        task: task name (``"static"``, ``"chase"``, ``"hiking"``, ...).
        world: world kind (``"forest"``, ``"neighborhood"``, ...).
        image_size: side of the square images, pixels.
        train_lengths: records of each training episode.
        val_lengths: records of each validation episode.
        test_lengths: records of each held-out test episode (empty: the dataset has no test
            split, e.g. one written before test splits existed).
        speed: the flight speed of the recorded pilot, m/s (the expert's ``speed``; for data
            without one, the median commanded speed; :func:`causalnav.data.flight.recorded_flight`).
        yaw: the recorded pilot's yaw rule (``"target"`` or ``"velocity"``).
        yaw_rate: its turn rate under the ``"velocity"`` rule, rad/s.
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
    test_lengths: tuple[int, ...]
    speed: float
    yaw: str
    yaw_rate: float
    control_rate_hz: float

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for key in ("train_lengths", "val_lengths", "test_lengths"):
            d[key] = list(d[key])
        return d

    def has_test_window(self, window: int) -> bool:
        """Whether a test episode holds the ``window + 1`` records of one window."""
        return any(n >= window + 1 for n in self.test_lengths)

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


def read_dataset_info(path: str | os.PathLike[str] | Any, val_fraction: float | None = None,
                      test_fraction: float | None = None) -> DatasetInfo:
    """Describe a dataset folder (a path, or a :class:`~causalnav.data.reader.Dataset` already
    opened); ``DataError`` when it is not a dataset.

    ``val_fraction`` and ``test_fraction`` re-split the episodes (seeded, by episode, as
    ``WindowDataset`` does); ``None`` keeps the value stored in the manifest.

    Task and world come from the manifest's config (``task``; ``world`` as a name or a world
    spec dict with ``kind``), else from the first episode's attributes (``task``, ``world``,
    ``env_id`` such as ``causalnav/Forest-v0``).
    """
    from causalnav.data.flight import recorded_flight
    from causalnav.data.manifest import assign_splits, identity_config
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
    digest = hashlib.sha256(json.dumps(identity_config(config), sort_keys=True).encode())
    for entry in dataset.entries:
        digest.update(f"{entry.slot}:{entry.checksum}".encode())
    manifest = dataset.manifest
    if val_fraction is None and test_fraction is None:
        split_of = {e.slot: e.split for e in dataset.entries}
    else:
        splits = assign_splits(
            manifest.requested_episodes,
            manifest.val_fraction if val_fraction is None else val_fraction, manifest.split_seed,
            manifest.test_fraction if test_fraction is None else test_fraction)
        split_of = {e.slot: splits[e.slot] for e in dataset.entries}
    flight = recorded_flight(dataset)
    return DatasetInfo(
        path=str(root), name=root.name, dataset_id="sha256:" + digest.hexdigest()[:16],
        task=task.lower(), world=world.lower(), image_size=int(h),
        train_lengths=tuple(e.length for e in dataset.entries if split_of[e.slot] == "train"),
        val_lengths=tuple(e.length for e in dataset.entries if split_of[e.slot] == "val"),
        test_lengths=tuple(e.length for e in dataset.entries if split_of[e.slot] == "test"),
        speed=flight.speed, yaw=flight.yaw, yaw_rate=flight.yaw_rate,
        control_rate_hz=float(first["control_rate_hz"]),
    )


class EpochShuffleSampler(Sampler[int]):
    """A permutation of ``range(n)`` that depends only on ``(seed, epoch)``; under DDP, the share
    of it that one process trains on.

    Lightning calls :meth:`set_epoch` before each epoch, so a resumed run draws the same order
    as an uninterrupted one. ``generator``, when given, is re-seeded from the same pair: it is
    the ``DataLoader``'s generator that seeds worker processes.

    With ``world_size`` processes and global batches of ``batch_size`` windows, global batch b is
    windows ``perm[b * batch_size:(b + 1) * batch_size]`` for every world size, and process
    ``rank`` takes the ``rank``-th of its ``world_size`` equal parts (its loader batches
    ``batch_size / world_size`` windows). A last, partial global batch is padded with the first
    windows of the permutation to a multiple of ``world_size``, so every process takes the same
    number of steps; at most ``world_size - 1`` windows are repeated per epoch. With one process
    this is the permutation itself.
    """

    def __init__(self, n: int, seed: int, epoch: int = 0,
                 generator: torch.Generator | None = None, *, batch_size: int = 1,
                 rank: int = 0, world_size: int = 1) -> None:
        if world_size < 1 or not 0 <= rank < world_size or batch_size % world_size:
            raise ValueError(f"rank {rank} of {world_size} processes with batch_size "
                             f"{batch_size} (which must be divisible by the world size)")
        self.n, self.seed, self.generator = int(n), int(seed), generator
        self.batch_size, self.rank, self.world_size = int(batch_size), int(rank), int(world_size)
        self.set_epoch(epoch)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)
        if self.generator is not None:
            self.generator.manual_seed(
                epoch_seed(self.seed, self.epoch, SHUFFLE_STREAM + 1, self.rank))

    def permutation(self) -> list[int]:
        """The epoch's order of all ``n`` windows (the same on every process)."""
        g = torch.Generator().manual_seed(epoch_seed(self.seed, self.epoch, SHUFFLE_STREAM))
        return torch.randperm(self.n, generator=g).tolist()

    def __iter__(self) -> Iterator[int]:
        perm = self.permutation()
        if self.world_size == 1:
            return iter(perm)
        share = self.batch_size // self.world_size
        mine: list[int] = []
        for start in range(0, self.n, self.batch_size):
            batch = perm[start:start + self.batch_size]
            part = min(share, -(-len(batch) // self.world_size))  # ceil for a partial batch
            missing = part * self.world_size - len(batch)
            if missing:  # the last batch: pad with the first windows of the permutation
                batch = batch + (perm * missing)[:missing]
            mine += batch[self.rank * part:(self.rank + 1) * part]
        return iter(mine)

    def __len__(self) -> int:
        if self.world_size == 1:
            return self.n
        full, rest = divmod(self.n, self.batch_size)
        return full * (self.batch_size // self.world_size) + -(-rest // self.world_size)


class ShardSampler(Sampler[int]):
    """Evaluation windows ``rank, rank + world_size, ...`` of ``range(n)``: every window is scored
    exactly once over all processes, none twice (no padding), so the loss summed over processes
    is the loss of the whole split."""

    def __init__(self, n: int, rank: int = 0, world_size: int = 1) -> None:
        self.n, self.rank, self.world_size = int(n), int(rank), int(world_size)

    def __iter__(self) -> Iterator[int]:
        return iter(range(self.rank, self.n, self.world_size))

    def __len__(self) -> int:
        return len(range(self.rank, self.n, self.world_size))


class WindowDataModule(pl.LightningDataModule):
    """Training, validation and test windows ``(images (64, 3, H, W) in [0, 1], labels (64, 3))``.

    Batches are ``(B, 64, 3, H, W)`` and ``(B, 64, 3)``; the training order is reshuffled each
    epoch from ``(seed, epoch)``; validation and test keep the stored order. Under DDP (Lightning's
    own distributed sampler is switched off) every process takes its share of each global batch
    (:class:`EpochShuffleSampler`) and of the evaluation windows (:class:`ShardSampler`).
    ``test_set`` is ``None`` when the dataset holds no test episode long enough for a window.
    """

    def __init__(self, config: TrainConfig, info: DatasetInfo, dataset: Any = None) -> None:
        super().__init__()
        self.config, self.info = config, info
        #: the opened (and verified) dataset, shared by all splits; None: open ``info.path``
        self.dataset = dataset
        self.train_set: Any = None
        self.val_set: Any = None
        self.test_set: Any = None

    def _windows(self, split: str) -> Any:
        import functools

        import torch

        from causalnav.data.windows import ALL_EPISODES, ConcatWindows, WindowDataset
        from causalnav.models.inputs import frames_to_input

        config = self.config
        stride = config.stride if split == "train" else config.val_stride
        # the policy's own input recipe, the one the pilot and saliency use (contiguous windows)
        transform = functools.partial(frames_to_input, memory_format=torch.contiguous_format)
        windows = WindowDataset(self.dataset or self.info.path, split, window=config.window,
                                stride=stride, val_fraction=config.val_fraction,
                                test_fraction=config.test_fraction, in_memory=config.in_memory,
                                transform=transform, label=config.label)
        if len(windows) == 0:
            raise DataError(f"the {split!r} split of {self.info.path} yields no "
                            f"{self.config.window}-step window; collect longer episodes")
        if split != "train" or not config.extra_data:
            return windows
        # every labelled record of the extra data (DAgger's crashes end early: their last
        # records are the recovery states)
        extra = [WindowDataset(path, ALL_EPISODES, window=config.window, stride=stride,
                               in_memory=config.in_memory, transform=transform, label=config.label,
                               whole_episodes=True)
                 for path in config.extra_data]
        return ConcatWindows([windows, *extra])

    def setup(self, stage: str | None = None) -> None:
        if self.train_set is None:
            self.info.check_window(self.config.window)
            self.train_set = self._windows("train")
            self.val_set = self._windows("val")
            if self.info.has_test_window(self.config.window):
                self.test_set = self._windows("test")

    @property
    def num_train_windows(self) -> int:
        self.setup()
        return len(self.train_set)

    @property
    def num_val_windows(self) -> int:
        self.setup()
        return len(self.val_set)

    def describe(self) -> dict[str, Any]:
        """Episodes, windows and stride of each split (``None`` for a missing test split)."""
        self.setup()
        return {name: (None if ds is None else {"episodes": len(ds.episodes), "windows": len(ds),
                                                "stride": ds.stride})
                for name, ds in (("train", self.train_set), ("val", self.val_set),
                                 ("test", self.test_set))}

    def _rank(self) -> tuple[int, int]:
        if self.trainer is None:
            return 0, 1
        return int(self.trainer.global_rank), int(self.trainer.world_size)

    def _loader(self, dataset: Dataset[Any], sampler: Sampler[int] | None,
                generator: torch.Generator | None, batch_size: int) -> DataLoader[Any]:
        workers = self.config.num_workers
        return DataLoader(
            dataset, batch_size=batch_size, sampler=sampler, shuffle=False,
            num_workers=workers, persistent_workers=False, generator=generator,
            pin_memory=torch.cuda.is_available(), drop_last=False,
        )

    def train_dataloader(self) -> DataLoader[Any]:
        self.setup()
        rank, world = self._rank()
        generator = torch.Generator()
        # The loader may be built after a resume: start from the epoch the trainer is at.
        epoch = self.trainer.current_epoch if self.trainer is not None else 0
        sampler = EpochShuffleSampler(len(self.train_set), self.config.seed, epoch, generator,
                                      batch_size=self.config.batch_size, rank=rank,
                                      world_size=world)
        return self._loader(self.train_set, sampler, generator, self.config.batch_size // world)

    def _eval_loader(self, dataset: Any) -> DataLoader[Any]:
        rank, world = self._rank()
        sampler = None if world == 1 else ShardSampler(len(dataset), rank, world)
        return self._loader(dataset, sampler, None, self.config.batch_size)

    def val_dataloader(self) -> DataLoader[Any]:
        self.setup()
        return self._eval_loader(self.val_set)

    def test_dataloader(self) -> DataLoader[Any]:
        self.setup()
        if self.test_set is None:
            raise DataError(f"{self.info.path} holds no test split with a "
                            f"{self.config.window}-step window; collect with --test-fraction 0.2")
        return self._eval_loader(self.test_set)
