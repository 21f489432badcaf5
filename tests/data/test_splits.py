"""The held-out test split: counts, seeding, independence from the order episodes finish in,
datasets written before it, and the writer's "different config" refusal."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from causalnav.cli.main import app
from causalnav.data.collect import CollectConfig
from causalnav.data.manifest import SPLIT_STREAM, assign_splits, read_manifest, split_counts
from causalnav.data.reader import open_dataset
from causalnav.data.store import DatasetWriter
from causalnav.data.synthetic import make_synthetic_episode
from causalnav.data.windows import WindowDataset
from causalnav.errors import ConfigError, DataError

CONFIG = {"task": "static", "world": "forest", "image_size": 16, "seed": 0}


def legacy_assign_splits(n_slots: int, val_fraction: float, seed: int) -> list[str]:
    """The train/val rule of datasets written before test splits (copied from that code)."""
    n_val = round(n_slots * val_fraction)
    if val_fraction > 0 and n_slots >= 2:
        n_val = min(max(n_val, 1), n_slots - 1)
    order = np.random.default_rng([int(seed), SPLIT_STREAM]).permutation(n_slots)
    splits = ["train"] * n_slots
    for slot in order[:n_val]:
        splits[int(slot)] = "val"
    return splits


def test_counts_default_to_a_fifth_each_with_at_least_one_episode() -> None:
    assert split_counts(12, 0.2, 0.2) == (2, 2)  # the README's dataset: 8 train, 2 val, 2 test
    assert split_counts(100, 0.2, 0.2) == (20, 20)
    assert split_counts(3, 0.2, 0.2) == (1, 1)  # at least one each from 3 episodes on
    assert split_counts(2, 0.2, 0.2) == (1, 0)  # training keeps one episode
    assert split_counts(1, 0.2, 0.2) == (0, 0)
    assert split_counts(10, 0.2, 0.0) == (2, 0)
    for n in range(1, 40):
        n_val, n_test = split_counts(n, 0.3, 0.3)
        assert n - n_val - n_test >= 1


def test_without_a_test_fraction_the_split_is_the_one_older_datasets_have() -> None:
    for n in (1, 2, 3, 7, 12, 50):
        for seed in (0, 1, 5):
            for vf in (0.0, 0.2, 0.34):
                assert assign_splits(n, vf, seed) == legacy_assign_splits(n, vf, seed)
                assert assign_splits(n, vf, seed, 0.0) == legacy_assign_splits(n, vf, seed)


def test_test_split_is_seeded_and_stays_put_when_validation_is_resplit() -> None:
    a = assign_splits(20, 0.2, seed=3, test_fraction=0.2)
    assert a == assign_splits(20, 0.2, seed=3, test_fraction=0.2)
    assert (a.count("train"), a.count("val"), a.count("test")) == (12, 4, 4)
    assert a != assign_splits(20, 0.2, seed=4, test_fraction=0.2)
    test = {i for i, s in enumerate(a) if s == "test"}
    for vf in (0.1, 0.3, 0.5):
        other = assign_splits(20, vf, seed=3, test_fraction=0.2)
        assert {i for i, s in enumerate(other) if s == "test"} == test


@pytest.mark.parametrize(("vf", "tf", "words"), [
    (0.2, 1.0, r"test_fraction=1\.0"), (0.2, -0.1, "test_fraction=-0.1"),
    (0.5, 0.5, "leave no episode for training"), (0.2, True, "test_fraction=True"),
])
def test_bad_fractions_name_the_value(vf: float, tf: float, words: str) -> None:
    with pytest.raises(ConfigError, match=words):
        assign_splits(10, vf, 0, tf)
    with pytest.raises(ConfigError, match=words):
        CollectConfig(val_fraction=vf, test_fraction=tf, progress=False)


def test_collect_holds_out_a_test_split_by_default() -> None:
    config = CollectConfig(progress=False)
    assert (config.val_fraction, config.test_fraction) == (0.2, 0.2)
    result = CliRunner().invoke(app, ["collect", "--help"])
    assert "--test-fraction" in result.output


def _write(root: Path, order: list[int], test_fraction: float) -> None:
    writer = DatasetWriter(root, CONFIG, requested_episodes=6, val_fraction=0.2, split_seed=7,
                           test_fraction=test_fraction)
    for slot in order:
        writer.write(slot, make_synthetic_episode(length=20, image_size=16, seed=slot), seed=slot,
                     attempt=0)


def test_a_slots_split_does_not_depend_on_the_order_episodes_finish(tmp_path: Path) -> None:
    _write(tmp_path / "a", [0, 1, 2, 3, 4, 5], 0.2)
    _write(tmp_path / "b", [5, 3, 1, 0, 4, 2], 0.2)
    a, b = open_dataset(tmp_path / "a"), open_dataset(tmp_path / "b")
    assert [e.split for e in a.entries] == [e.split for e in b.entries]
    assert [e.split for e in a.entries] == assign_splits(6, 0.2, 7, 0.2)
    assert [len(a.split(s)) for s in ("train", "val", "test")] == [4, 1, 1]
    doc = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert doc["split"] == {"val_fraction": 0.2, "test_fraction": 0.2, "seed": 7}
    assert read_manifest(tmp_path / "a").has_test_split
    # the test split's windows: its own episodes, none of train's or val's
    splits = {s: WindowDataset(a, s, window=8).episodes for s in ("train", "val", "test")}
    assert len(splits["test"]) == 1
    assert sorted(splits["train"] + splits["val"] + splits["test"]) == list(range(6))


def test_a_manifest_from_before_test_splits_reads_with_no_test_split(tmp_path: Path) -> None:
    root = tmp_path / "old"
    _write(root, list(range(6)), 0.0)
    path = root / "manifest.json"
    doc = json.loads(path.read_text())
    del doc["split"]["test_fraction"]  # what older causalnav wrote
    path.write_text(json.dumps(doc))
    manifest = read_manifest(root)
    assert manifest.test_fraction == 0.0 and not manifest.has_test_split
    ds = open_dataset(root)
    assert ds.split("test") == [] and len(ds.split("val")) == 1
    with pytest.raises(DataError, match="holds no test split"):
        WindowDataset(ds, "test", window=8)
    # re-splitting at training time can hold out a test split of such a dataset
    assert len(WindowDataset(ds, "test", window=8, test_fraction=0.2).episodes) == 1
    # and the same collection (test_fraction 0) resumes into it
    DatasetWriter(root, CONFIG, requested_episodes=6, val_fraction=0.2, split_seed=7)


def test_another_test_fraction_is_a_different_config(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    _write(root, [0, 1], 0.2)
    with pytest.raises(ConfigError, match=r"different config .*split: stored .*'test_fraction': "
                                          r"0\.2.*given .*'test_fraction': 0\.0.*--test-fraction"):
        DatasetWriter(root, CONFIG, requested_episodes=6, val_fraction=0.2, split_seed=7)
    DatasetWriter(root, CONFIG, requested_episodes=6, val_fraction=0.2, split_seed=7,
                  test_fraction=0.2)  # the same settings resume
