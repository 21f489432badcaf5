"""Episodes in a Zarr v3 store: atomic writer and checked reader.

A dataset folder is one Zarr v3 store::

    DATASET/
      zarr.json             root group, attrs {"causalnav": "dataset", "format_version": 2}
      manifest.json         see :mod:`causalnav.data.manifest`
      episodes/zarr.json    group
      episodes/000042/      one group per episode: attrs = episode attrs + "causalnav_episode"
        image/ position/ ...  chunked arrays (Blosc zstd + CRC32C per chunk)
      .partial/             episodes being written (never read); removed on the next open

Writing an episode is atomic: the group is written under ``.partial/`` and then renamed into
``episodes/`` in one ``os.rename``; the manifest is then updated with write-tmp + ``os.replace``.
A killed writer leaves at most a ``.partial`` folder (ignored and cleaned up) or an episode group
that the manifest does not list yet (verified and adopted on the next open for writing).

Every chunk carries a CRC32C (``crc32c`` codec) so a damaged chunk raises on read instead of
decoding to garbage; every chunk is written even when it equals the fill value
(``write_empty_chunks``), so a missing chunk file is detected instead of reading as zeros; and
the episode's SHA-256 over all arrays is stored in its attrs and the manifest (checked by
``verify="full"``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import uuid
import warnings
from pathlib import Path
from typing import Any

# numcodecs and zarr are imported at module level on purpose: Blosc's zstd must bind to the copy
# bundled with numcodecs. If Mesa (loaded by the first EGL render) brings the system libzstd in
# first, a later-loaded Blosc binds to that one and compresses to different (still valid) bytes,
# and the dataset would no longer be byte-identical whatever the number of workers.
import numcodecs.blosc
import numpy as np
import zarr
from zarr.codecs import BloscCodec, Crc32cCodec

from causalnav.data.manifest import (
    EpisodeEntry,
    Manifest,
    manifest_path,
    read_manifest,
    slot_name,
    write_manifest,
)
from causalnav.data.schema import ARRAY_SPECS, BASE_ARRAYS, IMAGE, Episode, present_arrays
from causalnav.errors import ConfigError, DataError

# Multi-threaded Blosc writes the blocks of a chunk in the order its threads finish them: valid,
# but not the same bytes twice. One thread per chunk keeps stores byte-identical (zarr already
# compresses several chunks at once).
numcodecs.blosc.use_threads = False

EPISODES_GROUP = "episodes"
PARTIAL_DIR = ".partial"
CORRUPT_DIR = ".corrupt"
EPISODE_META = "causalnav_episode"
#: format 2 added the expert-label arrays (:data:`causalnav.data.schema.LABEL_ARRAYS`); the
#: readers take both formats.
ROOT_ATTRS = {"causalnav": "dataset", "format_version": 2}
#: Frames per image chunk: a 65-record window touches 3 chunks.
IMAGE_CHUNK_FRAMES = 32


class CorruptEpisodeWarning(UserWarning):
    """An episode on disk failed its checks and is skipped by readers."""


def _compressors(name: str) -> list[Any]:
    if name == IMAGE:
        blosc = BloscCodec(cname="zstd", clevel=3, shuffle="noshuffle")  # uint8: shuffles only cost ratio
    else:
        blosc = BloscCodec(cname="zstd", clevel=5, shuffle="shuffle")
    return [blosc, Crc32cCodec()]


def _chunks(name: str, shape: tuple[int, ...]) -> tuple[int, ...]:
    first = IMAGE_CHUNK_FRAMES if name == IMAGE else shape[0]
    return (max(1, min(first, shape[0])), *(max(1, d) for d in shape[1:]))


def episode_checksum(arrays: dict[str, np.ndarray]) -> str:
    """``"sha256:<hex>"`` over the name, dtype, shape and bytes of every schema array present, in
    schema order (an episode of format 1, without label arrays, keeps the checksum it had)."""
    h = hashlib.sha256()
    for name in present_arrays(arrays):
        arr = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{arr.dtype.str}|{arr.shape}|".encode())
        h.update(arr.tobytes())
    return "sha256:" + h.hexdigest()


def _is_empty_dir(path: Path) -> bool:
    return path.is_dir() and not any(path.iterdir())


def make_partial_dir(tmp: Path) -> None:
    """Create the unique folder ``tmp`` inside a ``.partial/`` folder that other writers remove
    once it is empty (``rmdir``): retried while another writer removes the parent in between."""
    for _ in range(1000):
        try:
            tmp.parent.mkdir(parents=True, exist_ok=True)
            tmp.mkdir()
            return
        except (FileNotFoundError, FileExistsError):  # the parent vanished between the two calls
            if tmp.is_dir():
                return
    raise DataError(f"could not create {tmp}: its parent folder keeps disappearing")


def _init_store(root: Path) -> None:
    zarr.open_group(str(root), mode="w", zarr_format=3, attributes=dict(ROOT_ATTRS))
    zarr.open_group(str(root / EPISODES_GROUP), mode="w", zarr_format=3)


def write_episode_group(
    root: Path, slot: int, episode: Episode, *, seed: int, attempt: int, split: str,
    failures: tuple[str, ...] = (),
) -> EpisodeEntry:
    """Validate ``episode`` and write it atomically as ``root/episodes/<slot>``; return its entry.

    Does not touch the manifest (so worker processes may call it); the caller records the entry
    with :meth:`DatasetWriter.record`. When the slot already holds the same episode (same
    SHA-256; e.g. written by a worker orphaned by a killed collector) the new copy is dropped;
    a different episode there raises ``DataError``. Atomic against killed processes; files are
    not fsync'ed, so a power loss may still leave a damaged episode (found by the checks).
    """
    from causalnav import code_version

    episode.validate()
    root = Path(root)
    name = slot_name(slot)
    final = root / EPISODES_GROUP / name
    checksum = episode_checksum(episode.arrays)
    meta = {
        "slot": slot, "seed": int(seed), "attempt": int(attempt), "length": episode.length,
        "split": split, "checksum": checksum, "failures": list(failures),
        "arrays": {n: [ARRAY_SPECS[n][0].str, list(episode.arrays[n].shape)] for n in episode.array_names},
    }
    attrs = {"code_version": code_version(), **episode.attrs, EPISODE_META: meta}
    tmp = root / PARTIAL_DIR / f"{name}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    make_partial_dir(tmp)
    # "w-": create in the (empty, unique) folder; "w" would first delete it, and a concurrent
    # writer's rmdir of the emptied .partial/ could then pull the parent from under this one
    group = zarr.open_group(str(tmp), mode="w-", zarr_format=3, attributes=attrs)
    for arr_name in episode.array_names:
        data = episode.arrays[arr_name]
        arr = group.create_array(
            arr_name, shape=data.shape, dtype=data.dtype, chunks=_chunks(arr_name, data.shape),
            compressors=_compressors(arr_name), config={"write_empty_chunks": True},
        )
        if data.size:
            arr[...] = data
    try:
        os.rename(tmp, final)
    except OSError:
        # another writer (e.g. a worker orphaned by a killed collector) filled the slot first;
        # episodes are deterministic, so the same checksum means the same episode
        shutil.rmtree(tmp, ignore_errors=True)
        if not final.is_dir() or check_episode_group(final)[EPISODE_META]["checksum"] != checksum:
            raise DataError(f"{final} exists and holds a different episode; remove it") from None
    try:
        tmp.parent.rmdir()  # only succeeds when no other write is in progress
    except OSError:
        pass
    return EpisodeEntry(
        slot=slot, name=name, seed=int(seed), attempt=int(attempt), length=episode.length,
        split=split, checksum=checksum, failures=tuple(failures),
    )


def check_episode_group(group_dir: Path) -> dict[str, Any]:
    """Quick check of one episode group from its metadata files alone (no chunk is decoded).

    Checks that the group and all schema arrays exist with the recorded dtype and shape, that
    every array has the same length T, and that every chunk file is present. Returns the group
    attributes; raises ``DataError`` saying what is wrong.
    """
    try:
        meta_doc = json.loads((group_dir / "zarr.json").read_text())
        attrs = meta_doc["attributes"]
        meta = attrs[EPISODE_META]
        length = int(meta["length"])
        recorded = meta["arrays"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise DataError(f"{group_dir}: episode metadata missing or unreadable ({err!r})") from err
    missing = [n for n in BASE_ARRAYS if n not in recorded]
    if missing:
        raise DataError(f"{group_dir}: the episode metadata lists no {missing} arrays")
    for name in stored_arrays(attrs):
        adir = group_dir / name
        try:
            doc = json.loads((adir / "zarr.json").read_text())
            shape = tuple(int(s) for s in doc["shape"])
            chunk = tuple(int(c) for c in doc["chunk_grid"]["configuration"]["chunk_shape"])
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise DataError(f"{adir}: array metadata missing or unreadable ({err!r})") from err
        if name not in recorded or list(shape) != list(recorded[name][1]):
            raise DataError(f"{adir}: shape {shape} differs from the recorded {recorded.get(name)}")
        if np.dtype(doc.get("data_type")) != ARRAY_SPECS[name][0]:
            raise DataError(f"{adir}: dtype {doc.get('data_type')} is not {ARRAY_SPECS[name][0]}")
        if shape[0] != length:
            raise DataError(f"{adir}: {shape[0]} records but the episode has {length}")
        expected = math.prod(math.ceil(s / c) for s, c in zip(shape, chunk, strict=True))
        found = sum(len(files) for _, _, files in os.walk(adir / "c")) if (adir / "c").is_dir() else 0
        if found != expected:
            raise DataError(f"{adir}: {found} of {expected} chunk files present (truncated episode)")
    return attrs


def stored_arrays(attrs: dict[str, Any]) -> tuple[str, ...]:
    """The schema arrays an episode group holds, from its attributes (``EPISODE_META``), in
    storage order: every array for format 2, no label arrays for format 1."""
    return present_arrays(attrs[EPISODE_META]["arrays"])


def verify_episode_data(group_dir: Path, checksum: str) -> None:
    """Full check of one episode group: decode every array and compare the episode's SHA-256
    with ``checksum``; ``DataError`` saying what is wrong (a damaged chunk fails its CRC32C)."""
    arrays = {}
    meta = json.loads((group_dir / "zarr.json").read_text())["attributes"]
    for name in stored_arrays(meta):
        try:
            arrays[name] = np.asarray(zarr.open_array(str(group_dir / name), mode="r", zarr_format=3)[...])
        except Exception as err:  # any codec/IO failure means the stored chunk is damaged
            raise DataError(f"{group_dir / name} cannot be decoded ({type(err).__name__}: {err})") from err
    got = episode_checksum(arrays)
    if got != checksum:
        raise DataError(f"{group_dir}: checksum {got} differs from the stored {checksum}")


class DatasetWriter:
    """Create a dataset folder or reopen it to resume.

    ``config`` (JSON-able dict: task, world, weather, image size, seed, ...) together with
    ``requested_episodes``, ``val_fraction``, ``test_fraction`` and ``split_seed`` identify the
    dataset: reopening a folder with different values raises ``ConfigError`` naming the
    differences (a dataset written before test splits stores ``test_fraction`` 0). A non-empty
    folder that is not a causalnav dataset raises ``DataError``. On reopening, every stored
    episode is checked (``verify="full"``: decoded and compared with its SHA-256; ``"quick"``:
    metadata and chunk files only) and one that fails is set aside in ``.corrupt/`` so that its
    slot is collected again.
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        config: dict[str, Any],
        *,
        requested_episodes: int,
        val_fraction: float = 0.2,
        split_seed: int = 0,
        test_fraction: float = 0.0,
        verify: str = "full",
    ) -> None:
        from causalnav import code_version

        if verify not in ("quick", "full"):
            raise ConfigError(f"verify={verify!r}; use 'quick' or 'full'")
        self.verify = verify
        self.root = Path(root)
        json.dumps(config, allow_nan=False)  # must be JSON-able
        wanted = Manifest(
            config=json.loads(json.dumps(config)), requested_episodes=requested_episodes,
            val_fraction=float(val_fraction), split_seed=int(split_seed),
            test_fraction=float(test_fraction), code_version=code_version(),
        )
        if self.root.exists() and not self.root.is_dir():
            raise DataError(f"{self.root} is a file; give a folder for the dataset")
        if not self.root.exists() or _is_empty_dir(self.root):
            self.root.mkdir(parents=True, exist_ok=True)
            _init_store(self.root)
            self.manifest = wanted
            write_manifest(self.root, self.manifest)
        else:
            if not manifest_path(self.root).is_file():
                raise DataError(
                    f"{self.root} is not empty and is not a causalnav dataset (no manifest.json); "
                    "choose a new or empty --out folder"
                )
            self.manifest = read_manifest(self.root)
            self._check_same(wanted)
            self._reconcile()

    def _check_same(self, wanted: Manifest) -> None:
        have, want = self.manifest.to_dict(), wanted.to_dict()
        diffs = [
            f"{key}: stored {have[key]!r}, given {want[key]!r}"
            for key in ("requested_episodes", "split")
            if have[key] != want[key]
        ]
        keys = sorted(set(have["config"]) | set(want["config"]))
        diffs += [
            f"config.{k}: stored {have['config'].get(k)!r}, given {want['config'].get(k)!r}"
            for k in keys
            if have["config"].get(k) != want["config"].get(k)
        ]
        if diffs:
            hint = (" (the split: --val-fraction/--test-fraction of causalnav collect; a dataset "
                    "written before test splits has test_fraction 0)"
                    if have["split"] != want["split"] else "")
            raise ConfigError(
                f"{self.root} holds a dataset made with a different config ({'; '.join(diffs)}); "
                f"rerun with the same settings{hint} to resume, or choose a new --out folder"
            )
        complete = len(self.manifest.episodes) >= wanted.requested_episodes  # nothing new to write
        if self.manifest.code_version != wanted.code_version and not complete:
            warnings.warn(
                f"{self.root} was written by causalnav {self.manifest.code_version}, resuming with "
                f"{wanted.code_version}: new episodes may differ from an uninterrupted run",
                stacklevel=3,
            )

    def _reconcile(self) -> None:
        """Drop ``.partial`` and manifest-tmp leftovers, adopt complete groups the manifest misses,
        set aside bad ones."""
        shutil.rmtree(self.root / PARTIAL_DIR, ignore_errors=True)
        for stale in self.root.glob(manifest_path(self.root).name + ".tmp*"):
            stale.unlink(missing_ok=True)
        episodes_dir = self.root / EPISODES_GROUP
        on_disk = sorted(p for p in episodes_dir.iterdir() if p.is_dir()) if episodes_dir.is_dir() else []
        assert self.manifest.episodes is not None
        found: dict[int, EpisodeEntry] = {}
        for gdir in on_disk:
            try:
                attrs = check_episode_group(gdir)
                meta = attrs[EPISODE_META]
                entry = EpisodeEntry.from_dict({**meta, "name": gdir.name})
                listed = self.manifest.episodes.get(entry.slot)
                if listed is not None and listed != entry:
                    raise DataError(f"{gdir}: differs from its manifest entry {listed}")
                if self.verify == "full":
                    verify_episode_data(gdir, entry.checksum)
                found[entry.slot] = entry
            except DataError as err:
                dest = self.root / CORRUPT_DIR / f"{gdir.name}-{uuid.uuid4().hex[:8]}"
                dest.parent.mkdir(exist_ok=True)
                os.rename(gdir, dest)
                warnings.warn(
                    f"{err}; moved to {dest}, the slot will be collected again",
                    CorruptEpisodeWarning, stacklevel=3,
                )
        for slot in sorted(set(self.manifest.episodes) - set(found)):
            warnings.warn(
                f"{episodes_dir / slot_name(slot)} is listed in the manifest but missing or "
                "corrupt; the slot will be collected again", CorruptEpisodeWarning, stacklevel=3,
            )
        changed = found != self.manifest.episodes
        self.manifest.episodes = found
        if found and self.manifest.image_size is None:
            first = found[min(found)]
            shape = json.loads((episodes_dir / first.name / IMAGE / "zarr.json").read_text())["shape"]
            self.manifest.image_size = (int(shape[1]), int(shape[2]))
            changed = True
        if changed:
            write_manifest(self.root, self.manifest)

    @property
    def finished_slots(self) -> set[int]:
        """Slots already stored."""
        assert self.manifest.episodes is not None
        return set(self.manifest.episodes)

    def split_of(self, slot: int) -> str:
        """The (seeded) split of ``slot``."""
        return self.manifest.split_of(slot)

    def check_image_size(self, episode: Episode) -> None:
        """``DataError`` when the episode's image size differs from the store's."""
        size = episode.image_size
        if self.manifest.image_size is not None and size != self.manifest.image_size:
            h, w = self.manifest.image_size
            raise DataError(
                f"episode images are {size[0]}x{size[1]} but {self.root} stores {h}x{w}; "
                "all images in one dataset have one size: use another --out for another size"
            )

    def write(self, slot: int, episode: Episode, *, seed: int, attempt: int,
              failures: tuple[str, ...] = ()) -> EpisodeEntry:
        """Write ``episode`` into ``slot`` (atomically) and record it in the manifest."""
        self._check_slot(slot)
        self.check_image_size(episode)
        entry = write_episode_group(
            self.root, slot, episode, seed=seed, attempt=attempt, split=self.split_of(slot),
            failures=failures,
        )
        self.record(entry, episode.image_size)
        return entry

    def record(self, entry: EpisodeEntry, image_size: tuple[int, int]) -> None:
        """Add an entry written by :func:`write_episode_group` (e.g. in a worker) to the manifest."""
        assert self.manifest.episodes is not None
        self._check_slot(entry.slot)
        stored = self.manifest.image_size
        if stored is not None and tuple(image_size) != stored:
            shutil.rmtree(self.root / EPISODES_GROUP / entry.name, ignore_errors=True)
            raise DataError(
                f"episode images are {image_size[0]}x{image_size[1]} but {self.root} stores "
                f"{stored[0]}x{stored[1]}; all images in one dataset have one size"
            )
        if self.manifest.image_size is None:
            self.manifest.image_size = (int(image_size[0]), int(image_size[1]))
        self.manifest.episodes[entry.slot] = entry
        write_manifest(self.root, self.manifest)

    def _check_slot(self, slot: int) -> None:
        if not 0 <= slot < self.manifest.requested_episodes:
            raise ConfigError(
                f"slot {slot} is outside 0..{self.manifest.requested_episodes - 1} of this dataset"
            )
        assert self.manifest.episodes is not None
        if slot in self.manifest.episodes:
            raise DataError(f"slot {slot} of {self.root} is already stored")
