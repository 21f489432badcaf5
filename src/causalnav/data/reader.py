"""Reading a dataset folder: :func:`open_dataset` -> :class:`Dataset`.

Readers see exactly the episodes the manifest lists whose groups pass the checks; an episode
that fails them is reported with a :class:`~causalnav.data.store.CorruptEpisodeWarning` and
skipped, never read as zeros. Groups on disk that the manifest does not list (a writer was killed
between the rename and the manifest update) are ignored until a writer adopts them.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any, Literal

import numpy as np

from causalnav.data.manifest import SPLITS, EpisodeEntry, Manifest, read_manifest
from causalnav.data.schema import ARRAY_NAMES, ARRAY_SPECS, IMAGE, LABEL_ARRAYS, Episode
from causalnav.data.store import (
    EPISODE_META,
    EPISODES_GROUP,
    CorruptEpisodeWarning,
    check_episode_group,
    episode_checksum,
    stored_arrays,
    verify_episode_data,
)
from causalnav.errors import ConfigError, DataError

Verify = Literal["none", "quick", "full"]
VERIFY_LEVELS = ("none", "quick", "full")


class Dataset:
    """A dataset folder opened for reading (see :func:`open_dataset`).

    ``entries``: the readable episodes sorted by slot; ``skipped``: group name -> reason for the
    episodes left out; ``image_size``: (H, W) pixels. Zarr arrays are opened lazily and cached per
    process (the object pickles without them, for ``DataLoader`` workers).
    """

    def __init__(self, root: Path, manifest: Manifest, entries: list[EpisodeEntry],
                 skipped: dict[str, str], attrs: dict[int, dict[str, Any]]) -> None:
        self.root = root
        self.manifest = manifest
        self.entries = entries
        self.skipped = skipped
        self._attrs = attrs
        self._by_slot = {e.slot: e for e in entries}
        self._arrays: dict[tuple[int, str], Any] = {}
        self._pid = os.getpid()

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_arrays"] = {}
        return state

    def __len__(self) -> int:
        return len(self.entries)

    @property
    def image_size(self) -> tuple[int, int]:
        """(H, W) of every image, pixels."""
        if self.manifest.image_size is None:
            raise DataError(f"{self.root} holds no episodes yet")
        return self.manifest.image_size

    @property
    def config(self) -> dict[str, Any]:
        """The dataset config stored in the manifest."""
        return self.manifest.config

    def split(self, name: str) -> list[EpisodeEntry]:
        """The readable episodes of split ``"train"`` or ``"val"``."""
        if name not in SPLITS:
            raise ConfigError(f"split {name!r} is not one of {list(SPLITS)}")
        return [e for e in self.entries if e.split == name]

    def entry(self, slot: int) -> EpisodeEntry:
        """The manifest entry of a readable slot; ``DataError`` when absent or skipped."""
        if slot not in self._by_slot:
            have = [e.slot for e in self.entries]
            raise DataError(
                f"{self.root} has no readable episode in slot {slot}; readable slots: {have}"
            )
        return self._by_slot[slot]

    def attrs(self, slot: int) -> dict[str, Any]:
        """Group attributes of an episode (env id, world spec, task, weather, seeds, ...)."""
        self.entry(slot)
        return self._attrs[slot]

    def array_names(self, slot: int) -> tuple[str, ...]:
        """The schema arrays episode ``slot`` holds (format 1 episodes: no label arrays)."""
        return stored_arrays(self.attrs(slot))

    def has_expert_labels(self, slot: int) -> bool:
        """Whether episode ``slot`` carries the expert labels (dataset format 2)."""
        return all(n in self.array_names(slot) for n in LABEL_ARRAYS)

    def array(self, slot: int, name: str) -> Any:
        """The ``zarr.Array`` ``name`` of episode ``slot`` (opened once per process)."""
        import zarr

        if os.getpid() != self._pid:
            self._arrays, self._pid = {}, os.getpid()
        key = (slot, name)
        if key not in self._arrays:
            if name not in ARRAY_SPECS:
                raise ConfigError(f"unknown array {name!r}; arrays: {list(ARRAY_NAMES)}")
            if name not in self.array_names(slot):
                raise DataError(f"episode {self.entry(slot).name} of {self.root} holds no {name!r} "
                                "array (written in dataset format 1, before expert labels); "
                                "re-collect it to get them")
            path = self.root / EPISODES_GROUP / self.entry(slot).name / name
            self._arrays[key] = zarr.open_array(str(path), mode="r", zarr_format=3)
        return self._arrays[key]

    def read(self, slot: int, name: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Records ``start:stop`` of array ``name`` in episode ``slot`` (only the chunks needed).

        Raises ``DataError`` naming the episode when a chunk is damaged (CRC mismatch, bad blosc
        frame, missing file).
        """
        arr = self.array(slot, name)
        try:
            return np.asarray(arr[start:stop])
        except Exception as err:  # any codec/IO failure means the stored chunk is damaged
            raise DataError(
                f"{self.root / EPISODES_GROUP / self.entry(slot).name / name}: records "
                f"{start}:{stop} cannot be decoded ({type(err).__name__}: {err}); the episode is "
                "corrupt: run `causalnav data info --verify` and re-collect it"
            ) from err

    def read_episode(self, slot: int) -> Episode:
        """The whole episode ``slot``, checked against its stored SHA-256."""
        arrays = {name: self.read(slot, name) for name in self.array_names(slot)}
        got, want = episode_checksum(arrays), self.entry(slot).checksum
        if got != want:
            raise DataError(
                f"{self.root / EPISODES_GROUP / self.entry(slot).name}: checksum {got} differs "
                f"from the stored {want}; the episode is corrupt: re-collect it"
            )
        attrs = {k: v for k, v in self.attrs(slot).items() if k != EPISODE_META}
        return Episode(arrays=arrays, attrs=attrs)

    def image_shape(self) -> tuple[int, int, int]:
        """(H, W, 3) of the stored images."""
        h, w = self.image_size
        return h, w, 3


def _check_entry(root: Path, entry: EpisodeEntry) -> dict[str, Any]:
    attrs = check_episode_group(root / EPISODES_GROUP / entry.name)
    meta = attrs[EPISODE_META]
    if int(meta["length"]) != entry.length or meta["checksum"] != entry.checksum:
        raise DataError(
            f"{root / EPISODES_GROUP / entry.name}: attrs (length {meta['length']}, "
            f"{meta['checksum']}) differ from the manifest (length {entry.length}, {entry.checksum})"
        )
    return attrs


def open_dataset(path: str | os.PathLike[str], verify: Verify = "quick") -> Dataset:
    """Open a dataset folder for reading.

    ``verify``: ``"quick"`` (default) checks each episode's metadata, array shapes and lengths and
    that every chunk file is present, without decoding; ``"full"`` also decodes every array and
    compares the episode's SHA-256; ``"none"`` trusts the manifest. Episodes failing a check are
    skipped with a ``CorruptEpisodeWarning``. Raises ``DataError`` for a missing folder or one
    that is not a causalnav dataset.
    """
    if verify not in VERIFY_LEVELS:
        raise ConfigError(f"verify={verify!r}; use one of {list(VERIFY_LEVELS)}")
    root = Path(path)
    if not root.exists():
        raise DataError(f"dataset folder {root} does not exist; collect one with `causalnav collect`")
    if not root.is_dir():
        raise DataError(f"{root} is a file, not a dataset folder")
    manifest = read_manifest(root)
    assert manifest.episodes is not None
    entries: list[EpisodeEntry] = []
    skipped: dict[str, str] = {}
    attrs: dict[int, dict[str, Any]] = {}
    for slot in sorted(manifest.episodes):
        entry = manifest.episodes[slot]
        try:
            if verify == "none":
                doc = json.loads((root / EPISODES_GROUP / entry.name / "zarr.json").read_text())
                attrs[slot] = doc["attributes"]
            else:
                attrs[slot] = _check_entry(root, entry)
        except (DataError, OSError, ValueError, KeyError) as err:
            skipped[entry.name] = str(err)
            continue
        entries.append(entry)
    if verify == "full":
        for entry in list(entries):
            try:
                verify_episode_data(root / EPISODES_GROUP / entry.name, entry.checksum)
            except DataError as err:
                skipped[entry.name] = str(err)
        entries = [e for e in entries if e.name not in skipped]
    dataset = Dataset(root, manifest, entries, skipped, attrs)
    for name, reason in skipped.items():
        warnings.warn(f"skipping corrupt episode {name}: {reason}", CorruptEpisodeWarning, stacklevel=2)
    _check_image_sizes(dataset)
    return dataset


def _check_image_sizes(dataset: Dataset) -> None:
    if dataset.manifest.image_size is None:
        return
    for entry in dataset.entries:
        shape = tuple(dataset.attrs(entry.slot)[EPISODE_META]["arrays"][IMAGE][1][1:3])
        if shape != dataset.manifest.image_size:
            raise DataError(
                f"{dataset.root}: episode {entry.name} has {shape[0]}x{shape[1]} images but the "
                f"dataset's size is {dataset.image_size}; one dataset holds one image size"
            )
