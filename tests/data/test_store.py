"""The Zarr v3 store: round trip, manifest, splits, bad folders, corruption, resume bookkeeping."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from causalnav.data.manifest import assign_splits, read_manifest
from causalnav.data.reader import open_dataset
from causalnav.data.schema import ARRAY_NAMES
from causalnav.data.store import CorruptEpisodeWarning, DatasetWriter, episode_checksum
from causalnav.data.synthetic import make_synthetic_episode, write_synthetic_dataset
from causalnav.errors import ConfigError, DataError

CONFIG = {"task": "static", "world": "forest", "image_size": 16, "seed": 0}


def _chunk_files(root: Path, slot: str, array: str) -> list[Path]:
    return sorted(p for p in (root / "episodes" / slot / array / "c").rglob("*") if p.is_file())


def test_round_trip_is_bit_exact_with_attrs(tmp_path: Path) -> None:
    writer = DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=2)
    ep = make_synthetic_episode(length=70, image_size=16, seed=3)
    entry = writer.write(1, ep, seed=3, attempt=2)
    ds = open_dataset(tmp_path / "ds")
    back = ds.read_episode(1)
    for name in ARRAY_NAMES:
        assert back[name].dtype == ep[name].dtype
        np.testing.assert_array_equal(back[name], ep[name])
    assert back.attrs["env_id"] == ep.attrs["env_id"]
    assert back.attrs["camera"] == ep.attrs["camera"]
    assert "code_version" in back.attrs
    assert entry.checksum == episode_checksum(ep.arrays)
    assert ds.entry(1).attempt == 2 and ds.entry(1).seed == 3 and ds.entry(1).length == 70
    # partial read touches only the records asked for
    np.testing.assert_array_equal(ds.read(1, "image", 40, 50), ep["image"][40:50])


def test_manifest_describes_dataset(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "ds", episodes=4, length=66, image_size=16)
    doc = json.loads((root / "manifest.json").read_text())
    assert doc["format"] == "causalnav-dataset"
    assert doc["requested_episodes"] == 4
    assert doc["image_size"] == [16, 16]
    assert [e["slot"] for e in doc["episodes"]] == [0, 1, 2, 3]
    assert {e["split"] for e in doc["episodes"]} == {"train", "val"}
    assert doc["config"]["world"] == "synthetic"
    zroot = json.loads((root / "zarr.json").read_text())
    assert zroot["attributes"]["causalnav"] == "dataset" and zroot["zarr_format"] == 3
    img = json.loads((root / "episodes" / "000000" / "image" / "zarr.json").read_text())
    assert img["chunk_grid"]["configuration"]["chunk_shape"][0] == 32
    assert [c["name"] for c in img["codecs"]] == ["bytes", "blosc", "crc32c"]


def test_splits_are_seeded_by_episode_and_order_free() -> None:
    a = assign_splits(10, 0.2, seed=5)
    assert a == assign_splits(10, 0.2, seed=5)
    assert a.count("val") == 2
    assert a != assign_splits(10, 0.2, seed=6) or a != assign_splits(10, 0.2, seed=7)
    assert assign_splits(2, 0.2, seed=0).count("val") == 1  # at least one val episode
    assert assign_splits(3, 0.0, seed=0) == ["train"] * 3
    with pytest.raises(ConfigError, match=r"val_fraction=1\.5"):
        assign_splits(3, 1.5, seed=0)


def test_missing_and_foreign_folders(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        open_dataset(tmp_path / "nope")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("hello")
    with pytest.raises(DataError, match="not a causalnav dataset"):
        open_dataset(foreign)
    with pytest.raises(DataError, match="not a causalnav dataset"):
        DatasetWriter(foreign, CONFIG, requested_episodes=1)
    (foreign / "manifest.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(DataError, match="not a causalnav dataset manifest"):
        open_dataset(foreign)
    (foreign / "manifest.json").write_text("{ truncated")
    with pytest.raises(DataError, match="cannot be read as JSON"):
        open_dataset(foreign)


def test_different_config_into_existing_folder_is_an_error(tmp_path: Path) -> None:
    DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=2)
    DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=2)  # same config: resumes
    with pytest.raises(ConfigError, match=r"config\.world: stored 'forest', given 'neighborhood'"):
        DatasetWriter(tmp_path / "ds", {**CONFIG, "world": "neighborhood"}, requested_episodes=2)
    with pytest.raises(ConfigError, match="requested_episodes: stored 2, given 3"):
        DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=3)


def test_another_version_warns_only_when_it_would_write_episodes(tmp_path: Path) -> None:
    import warnings

    def from_old_version() -> None:
        manifest = json.loads((tmp_path / "ds" / "manifest.json").read_text())
        manifest["code_version"] = "0.0.1+old"
        (tmp_path / "ds" / "manifest.json").write_text(json.dumps(manifest))

    writer = DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=2)
    writer.write(0, make_synthetic_episode(length=20, image_size=16), seed=0, attempt=0)
    from_old_version()
    with pytest.warns(UserWarning, match="written by causalnav 0.0.1"):
        writer = DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=2)
    writer.write(1, make_synthetic_episode(length=20, image_size=16), seed=1, attempt=0)
    from_old_version()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # complete: nothing new is written, nothing to warn about
        DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=2)


def test_one_image_size_per_store(tmp_path: Path) -> None:
    writer = DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=2)
    writer.write(0, make_synthetic_episode(length=20, image_size=16), seed=0, attempt=0)
    with pytest.raises(DataError, match=r"images are 8x8 but .* stores 16x16"):
        writer.write(1, make_synthetic_episode(length=20, image_size=8), seed=1, attempt=0)
    assert not (tmp_path / "ds" / "episodes" / "000001").exists()


def test_slot_written_twice_or_out_of_range(tmp_path: Path) -> None:
    writer = DatasetWriter(tmp_path / "ds", CONFIG, requested_episodes=1)
    ep = make_synthetic_episode(length=20, image_size=16)
    writer.write(0, ep, seed=0, attempt=0)
    with pytest.raises(DataError, match="already stored"):
        writer.write(0, ep, seed=0, attempt=0)
    with pytest.raises(ConfigError, match=r"outside 0\.\.0"):
        writer.write(1, ep, seed=0, attempt=0)


def test_flipped_bytes_fail_crc_on_read_and_full_verify_skips(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "ds", episodes=3, length=70, image_size=16)
    chunk = _chunk_files(root, "000001", "image")[1]
    raw = bytearray(chunk.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    chunk.write_bytes(bytes(raw))
    ds = open_dataset(root)  # quick check cannot see inside chunks
    with pytest.raises(DataError, match="000001/image: records 0:64 cannot be decoded"):
        ds.read(1, "image", 0, 64)
    with pytest.warns(CorruptEpisodeWarning, match="000001"):
        full = open_dataset(root, verify="full")
    assert [e.slot for e in full.entries] == [0, 2]


def test_missing_chunk_is_skipped_not_read_as_zeros(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "ds", episodes=3, length=70, image_size=16)
    _chunk_files(root, "000002", "collision")[0].unlink()  # an all-False array: fill value
    with pytest.warns(CorruptEpisodeWarning, match="000002.*chunk files present"):
        ds = open_dataset(root)
    assert [e.slot for e in ds.entries] == [0, 1]
    assert "000002" in ds.skipped


def test_truncated_chunk_and_missing_group(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "ds", episodes=3, length=70, image_size=16)
    chunk = _chunk_files(root, "000000", "position")[0]
    chunk.write_bytes(chunk.read_bytes()[:10])
    import shutil

    shutil.rmtree(root / "episodes" / "000001")
    with pytest.warns(CorruptEpisodeWarning, match="000001"):
        ds = open_dataset(root)
    assert [e.slot for e in ds.entries] == [0, 2]
    with pytest.raises(DataError, match="000000/position"):
        ds.read_episode(0)


def test_writer_reopen_adopts_unlisted_groups_and_sets_aside_corrupt(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "ds", episodes=3, length=40, image_size=16)
    # a writer killed after the rename but before the manifest update
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["episodes"] = manifest["episodes"][:1]
    (root / "manifest.json").write_text(json.dumps(manifest))
    assert [e.slot for e in open_dataset(root).entries] == [0]  # readers see listed ones only
    (root / ".partial" / "000005-1-x" / "image").mkdir(parents=True)  # a killed write
    (root / "manifest.json.tmp4242").write_text("{ half a manifest")  # a killed manifest update
    _chunk_files(root, "000002", "image")[0].unlink()
    config = {"task": "static", "world": "synthetic", "weather": "Clear-v0",
              "image_size": 16, "seed": 0, "length": 40}
    with pytest.warns(CorruptEpisodeWarning, match="000002"):
        writer = DatasetWriter(root, config, requested_episodes=3, val_fraction=0.34)
    assert writer.finished_slots == {0, 1}
    assert not (root / ".partial").exists()
    assert not (root / "manifest.json.tmp4242").exists()
    assert any((root / ".corrupt").iterdir())
    assert sorted(read_manifest(root).episodes or {}) == [0, 1]
    # finishing the dataset gives the same manifest as an uninterrupted run
    write_synthetic_dataset(root, episodes=3, length=40, image_size=16)
    fresh = write_synthetic_dataset(tmp_path / "fresh", episodes=3, length=40, image_size=16)
    assert (root / "manifest.json").read_bytes() == (fresh / "manifest.json").read_bytes()


def test_dataset_pickles_without_open_arrays(tmp_path: Path) -> None:
    import pickle

    root = write_synthetic_dataset(tmp_path / "ds", episodes=2, length=40, image_size=16)
    ds = open_dataset(root)
    ds.read(0, "image", 0, 2)
    clone = pickle.loads(pickle.dumps(ds))
    np.testing.assert_array_equal(clone.read(0, "image", 0, 2), ds.read(0, "image", 0, 2))
    assert os.fspath(clone.root) == os.fspath(ds.root)


def test_verify_levels(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "ds", episodes=2, length=40, image_size=16)
    _chunk_files(root, "000001", "image")[0].unlink()
    assert len(open_dataset(root, verify="none").entries) == 2  # trusts the manifest
    with pytest.warns(CorruptEpisodeWarning):
        assert len(open_dataset(root, verify="quick").entries) == 1
    with pytest.raises(ConfigError, match="verify='fast'"):
        open_dataset(root, verify="fast")  # type: ignore[arg-type]


def test_second_write_of_a_slot_keeps_the_first_copy(tmp_path: Path) -> None:
    from causalnav.data.store import write_episode_group

    root = write_synthetic_dataset(tmp_path / "ds", episodes=1, length=30, image_size=16)
    before = open_dataset(root).read_episode(0)
    same = open_dataset(root).read_episode(0)
    entry = write_episode_group(root, 0, same, seed=1, attempt=0, split="train")
    assert entry.checksum == open_dataset(root).entry(0).checksum
    assert not (root / ".partial").exists()
    other = make_synthetic_episode(length=30, image_size=16, seed=99)
    with pytest.raises(DataError, match="holds a different episode"):
        write_episode_group(root, 0, other, seed=99, attempt=0, split="train")
    np.testing.assert_array_equal(open_dataset(root).read_episode(0)["image"], before["image"])


def test_a_write_survives_another_writer_removing_partial(tmp_path: Path, monkeypatch) -> None:
    # the race of two collection workers: this one's mkdir of .partial/ finds it present, the
    # other removes it (its own write done, .partial/ empty) before this one checks it, and
    # Path.mkdir(exist_ok=True) raises FileExistsError; the write must retry, not fail
    import pathlib

    from causalnav.data.store import write_episode_group

    root = write_synthetic_dataset(tmp_path / "ds", episodes=1, length=4, image_size=8)
    real_mkdir = pathlib.Path.mkdir
    raced = []

    def mkdir(self, *args, **kwargs):
        if self.name == ".partial" and not raced:
            raced.append(self)
            real_mkdir(self, parents=True, exist_ok=True)
            self.rmdir()  # the other writer's rmdir, between the mkdir and its is_dir check
            raise FileExistsError(17, "File exists", str(self))
        return real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "mkdir", mkdir)
    ep = make_synthetic_episode(length=4, image_size=8, seed=1)
    entry = write_episode_group(root, 1, ep, seed=1, attempt=0, split="train")
    assert raced and entry.checksum == episode_checksum(ep.arrays)
    assert open_dataset(root, verify="full").read_episode(0).length == 4
    assert (root / "episodes" / entry.name).is_dir() and not (root / ".partial").exists()
