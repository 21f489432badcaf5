"""The dataset-level ``manifest.json``: dataset config, episode list with split, code version.

The manifest is written atomically (:func:`causalnav.files.write_atomic`: a temporary file, then ``os.replace``) and holds
nothing that depends on timing or on the number of workers, so two runs of the same collection
write the same bytes. Layout::

    {
      "format": "causalnav-dataset", "format_version": 1,
      "code_version": "0.1.0+g...",
      "config": {...},                 # dataset config (task, world, weather, image size, seed, ...)
      "requested_episodes": 200,
      "image_size": [128, 128] | null, # (H, W) of every image in the store
      "split": {"val_fraction": 0.2, "test_fraction": 0.2, "seed": 0},
      "episodes": [{"slot": 0, "name": "000000", "seed": 123, "attempt": 0, "length": 412,
                    "split": "train", "checksum": "sha256:..."}, ...]
    }

Splits are by episode and seeded: the ``requested_episodes`` slots are permuted with
``numpy.random.default_rng([seed, SPLIT_STREAM])``; the first ``n_test`` slots of the permutation
are the held-out test split, the next ``n_val`` the validation split and the rest train (see
:func:`split_counts`). A slot's split therefore does not depend on the order in which episodes
finish, and re-splitting validation with another ``val_fraction`` leaves the test split as it was.
Manifests written before test splits existed have no ``test_fraction`` (read as 0: no test
split) and keep exactly the train/val split they were written with.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.errors import ConfigError, DataError
from causalnav.files import write_atomic

MANIFEST_NAME = "manifest.json"
FORMAT = "causalnav-dataset"
FORMAT_VERSION = 1
SPLITS = ("train", "val", "test")
#: Sub-stream id of the split permutation (``default_rng([seed, SPLIT_STREAM])``).
SPLIT_STREAM = 0x5B11
#: The config key of the collection's flight function (``CollectConfig.flight_fn``); datasets
#: written before the rename store it as ``"pilot"``.
FLIGHT_FN_KEY, LEGACY_FLIGHT_FN_KEY = "flight_fn", "pilot"


@dataclass(frozen=True)
class EpisodeEntry:
    """One stored episode as listed in the manifest.

    ``slot``: index 0..requested-1; ``name``: group name under ``episodes/`` (zero-padded slot);
    ``seed``: the episode seed it was flown with; ``attempt``: which attempt filled the slot;
    ``length``: records T; ``split``: ``"train"``, ``"val"`` or ``"test"``; ``checksum``:
    ``"sha256:<hex>"`` over all arrays (see :func:`causalnav.data.store.episode_checksum`);
    ``failures``: the abort reasons of the attempts before the kept one (``"collision"``,
    ``"timeout"``, ...).
    """

    slot: int
    name: str
    seed: int
    attempt: int
    length: int
    split: str
    checksum: str
    failures: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        d = asdict(self)
        d["failures"] = list(self.failures)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeEntry:
        """Inverse of :meth:`to_dict`; raises ``DataError`` on missing keys."""
        try:
            return cls(
                slot=int(d["slot"]), name=str(d["name"]), seed=int(d["seed"]),
                attempt=int(d["attempt"]), length=int(d["length"]), split=str(d["split"]),
                checksum=str(d["checksum"]),
                failures=tuple(str(r) for r in d.get("failures", ())),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise DataError(f"manifest episode entry {d!r} is malformed ({err})") from err


def slot_name(slot: int) -> str:
    """Group name of a slot: ``000042``."""
    return f"{slot:06d}"


def validate_split_settings(val_fraction: float, test_fraction: float = 0.0) -> None:
    """Raise ``ConfigError`` unless ``0 <= val_fraction < 1``, ``0 <= test_fraction < 1`` and
    their sum is below 1 (training keeps a share)."""
    for name, value in (("val_fraction", val_fraction), ("test_fraction", test_fraction)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not 0.0 <= float(value) < 1.0:
            raise ConfigError(f"{name}={value!r}; use a number in [0, 1), e.g. 0.2")
    if float(val_fraction) + float(test_fraction) >= 1.0:
        raise ConfigError(
            f"val_fraction={val_fraction!r} + test_fraction={test_fraction!r} leave no episode "
            "for training; make their sum smaller than 1, e.g. 0.2 and 0.2"
        )


def split_counts(n_slots: int, val_fraction: float, test_fraction: float = 0.0) -> tuple[int, int]:
    """``(n_val, n_test)`` episodes of a dataset of ``n_slots`` slots.

    ``n_val = round(n_slots * val_fraction)``, at least 1 when ``val_fraction > 0`` and
    ``n_slots >= 2``, at most ``n_slots - 1``; ``n_test = round(n_slots * test_fraction)``, at
    least 1 when ``test_fraction > 0`` and ``n_slots >= 3``, at most what leaves training one
    episode. With ``test_fraction = 0`` this is the rule of datasets written before test splits.
    """
    validate_split_settings(val_fraction, test_fraction)
    if n_slots <= 0:
        return 0, 0
    n_val = round(n_slots * val_fraction)
    if val_fraction > 0 and n_slots >= 2:
        n_val = min(max(n_val, 1), n_slots - 1)
    n_test = round(n_slots * test_fraction)
    if test_fraction > 0 and n_slots >= 3:
        n_test = max(n_test, 1)
    n_test = max(0, min(n_test, n_slots - 1 - n_val))
    return n_val, n_test


def assign_splits(n_slots: int, val_fraction: float, seed: int,
                  test_fraction: float = 0.0) -> list[str]:
    """Split of each slot 0..n_slots-1 (``"train"``/``"val"``/``"test"``), seeded, by episode.

    The slots are permuted with ``default_rng([seed, SPLIT_STREAM])``; the first ``n_test`` are
    test, the next ``n_val`` validation (counts from :func:`split_counts`), the rest training.
    """
    n_val, n_test = split_counts(n_slots, val_fraction, test_fraction)
    if n_slots <= 0:
        return []
    order = np.random.default_rng([int(seed), SPLIT_STREAM]).permutation(n_slots)
    splits = ["train"] * n_slots
    for slot in order[:n_test]:
        splits[int(slot)] = "test"
    for slot in order[n_test:n_test + n_val]:
        splits[int(slot)] = "val"
    return splits


@dataclass
class Manifest:
    """In-memory manifest. ``episodes`` maps slot -> entry."""

    config: dict[str, Any]
    requested_episodes: int
    val_fraction: float
    split_seed: int
    code_version: str
    image_size: tuple[int, int] | None = None
    episodes: dict[int, EpisodeEntry] | None = None
    #: share of episodes in the held-out test split (0: none, as in datasets written before it)
    test_fraction: float = 0.0

    def __post_init__(self) -> None:
        if self.episodes is None:
            self.episodes = {}
        validate_split_settings(self.val_fraction, self.test_fraction)
        if self.requested_episodes < 1:
            raise ConfigError(
                f"requested_episodes={self.requested_episodes}; ask for at least 1 episode"
            )

    def split_of(self, slot: int) -> str:
        """The split a slot belongs to (from the seeded permutation)."""
        return self.splits()[slot]

    def splits(self) -> list[str]:
        """The split of every slot 0..requested_episodes-1."""
        return assign_splits(self.requested_episodes, self.val_fraction, self.split_seed,
                             self.test_fraction)

    @property
    def has_test_split(self) -> bool:
        """Whether the dataset holds out test episodes (``False`` for older datasets)."""
        return "test" in self.splits()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form; episodes sorted by slot."""
        assert self.episodes is not None
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "code_version": self.code_version,
            "config": self.config,
            "requested_episodes": self.requested_episodes,
            "image_size": list(self.image_size) if self.image_size else None,
            "split": {"val_fraction": self.val_fraction, "test_fraction": self.test_fraction,
                      "seed": self.split_seed},
            "episodes": [self.episodes[k].to_dict() for k in sorted(self.episodes)],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: Path) -> Manifest:
        """Parse; raises ``DataError`` naming ``source`` when it is not a causalnav manifest."""
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise DataError(
                f"{source} is not a causalnav dataset manifest (no \"format\": \"{FORMAT}\"); "
                "point to a folder written by `causalnav collect`"
            )
        if d.get("format_version") != FORMAT_VERSION:
            raise DataError(
                f"{source} has format_version {d.get('format_version')!r}; this code reads "
                f"version {FORMAT_VERSION}: re-collect the dataset or use a matching causalnav"
            )
        try:
            entries = [EpisodeEntry.from_dict(e) for e in d["episodes"]]
            size = d["image_size"]
            return cls(
                config=dict(d["config"]),
                requested_episodes=int(d["requested_episodes"]),
                val_fraction=float(d["split"]["val_fraction"]),
                # absent in manifests written before test splits: no test split
                test_fraction=float(d["split"].get("test_fraction", 0.0)),
                split_seed=int(d["split"]["seed"]),
                code_version=str(d["code_version"]),
                image_size=(int(size[0]), int(size[1])) if size else None,
                episodes={e.slot: e for e in entries},
            )
        except (KeyError, TypeError, ValueError) as err:
            raise DataError(f"{source} is a malformed causalnav manifest ({err!r})") from err


def manifest_path(root: Path) -> Path:
    """``root / manifest.json``."""
    return Path(root) / MANIFEST_NAME


def read_manifest(root: Path) -> Manifest:
    """Read ``root/manifest.json``; ``DataError`` when missing, unreadable or foreign."""
    path = manifest_path(root)
    if not path.is_file():
        raise DataError(
            f"{root} is not a causalnav dataset: it has no {MANIFEST_NAME}; "
            "point to a folder written by `causalnav collect`"
        )
    try:
        raw = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise DataError(f"{path} cannot be read as JSON ({err}); the dataset is corrupt") from err
    return Manifest.from_dict(raw, path)


def write_manifest(root: Path, manifest: Manifest) -> None:
    """Write atomically and durably (:func:`causalnav.files.write_atomic`): a reader never sees half a file."""
    path = manifest_path(root)
    text = json.dumps(manifest.to_dict(), indent=1, sort_keys=True, allow_nan=False) + "\n"
    write_atomic(path, text, durable=True)


def identity_config(config: dict[str, Any]) -> dict[str, Any]:
    """The manifest ``config`` in the form that identifies the data (dataset ids hash it): keys
    renamed since keep their first name, so the same collection has the same id whichever
    causalnav version wrote its manifest."""
    out = dict(config)
    if FLIGHT_FN_KEY in out and LEGACY_FLIGHT_FN_KEY not in out:
        out[LEGACY_FLIGHT_FN_KEY] = out.pop(FLIGHT_FN_KEY)
    return out


def episode_seed(seed: int, slot: int, attempt: int) -> int:
    """Episode seed of attempt ``attempt`` at slot ``slot``: ``SeedSequence([seed, slot, attempt])``
    reduced to one uint32 (an ``int`` for ``env.reset(seed=...)``)."""
    return int(np.random.SeedSequence([int(seed), int(slot), int(attempt)]).generate_state(1)[0])
