"""A preset whose ``[train] label`` is ``avoid``: the collect stage relabels every dataset it
collects (resumably), so that the train stage reads the avoid labels, and the DAgger stage's
rounds continue with them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from causalnav.data.reader import open_dataset
from causalnav.data.relabel import is_relabelled, read_relabelled, relabel_dir
from causalnav.reproduce import load_preset
from causalnav.reproduce.pipeline import LiveView, Plan, dagger_configs, stage_collect, stage_train

pytestmark = pytest.mark.filterwarnings("ignore::causalnav.pilots.policy.TaskMismatchWarning")


def _tiny(tmp_path: Path, label: str) -> Plan:
    text = load_preset("smoke").to_toml()
    for old, new in {'yaw = ["target", "velocity"]': 'yaw = ["velocity"]', "episodes = 4": "episodes = 2",
                     "workers = 2": "workers = 1", 'models = ["ncp", "cnn"]': 'models = ["cnn"]',
                     "window = 32": "window = 8", 'label = "displacement"': f'label = "{label}"',
                     "rounds = 0": "rounds = 1"}.items():
        assert old in text, old
        text = text.replace(old, new)
    (tmp_path / f"{label}.toml").write_text(text)
    return Plan.of(load_preset(tmp_path / f"{label}.toml"), tmp_path / label)


def test_an_avoid_preset_relabels_what_it_collects_and_trains_on_it(tmp_path: Path) -> None:
    plan = _tiny(tmp_path, "avoid")
    stage_collect(plan, LiveView(False), None)
    (dataset,) = plan.datasets
    ds = open_dataset(dataset.path)
    assert len(ds.entries) == 2 and all(is_relabelled(ds, e.slot) for e in ds.entries)
    labels = np.concatenate([read_relabelled(ds, e.slot)[0] for e in ds.entries])
    np.testing.assert_allclose(np.linalg.norm(labels, axis=1), 1.0, atol=1e-5)

    # a rerun of the stage keeps every episode and its labels
    groups = sorted(relabel_dir(dataset.path, "avoid").glob("*/zarr.json"))
    before = [g.stat().st_mtime_ns for g in groups]
    stage_collect(plan, LiveView(False), None)
    assert [g.stat().st_mtime_ns for g in groups] == before

    stage_train(plan, LiveView(False), devices=1, strategy=None)
    (run,) = plan.runs
    assert json.loads((run.path / "config.json").read_text())["train"]["label"] == "avoid"
    # the DAgger stage's rounds retrain on avoid: the run's label, which make_plan keeps
    from causalnav.dagger import make_plan

    (config,) = dagger_configs(plan)
    assert config.label is None and make_plan(config).label == "avoid"

def test_a_preset_of_another_label_relabels_nothing(tmp_path: Path) -> None:
    plan = _tiny(tmp_path, "target")
    stage_collect(plan, LiveView(False), None)
    (dataset,) = plan.datasets
    assert len(open_dataset(dataset.path).entries) == 2 and not (dataset.path / "relabel").exists()
