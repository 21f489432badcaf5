"""``read_dataset_info`` on datasets whose manifests differ only by a renamed key: the same data
has the same dataset id (runs and their resume checks store it) and the same flight settings."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from causalnav.data.collect import CollectConfig, collect
from causalnav.training.datamodule import read_dataset_info


def test_a_manifest_written_before_the_flight_fn_rename_has_the_same_dataset_id(tmp_path: Path) -> None:
    new = collect(CollectConfig(episodes=3, image_size=32, seed=1, out=tmp_path / "new", progress=False,
                                flight_fn="causalnav.data.synthetic:fly_synthetic_episode"))
    old = tmp_path / "old"
    shutil.copytree(new, old)
    manifest = json.loads((old / "manifest.json").read_text())
    manifest["config"]["pilot"] = manifest["config"].pop("flight_fn")
    (old / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    a, b = read_dataset_info(new), read_dataset_info(old)
    assert a.dataset_id == b.dataset_id and a.dataset_id.startswith("sha256:")
    assert (a.speed, a.yaw, a.yaw_rate) == (b.speed, b.yaw, b.yaw_rate)
    manifest["config"]["seed"] = 2  # another config is another dataset
    (old / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    assert read_dataset_info(old).dataset_id != a.dataset_id
