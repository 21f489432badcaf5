"""DAgger with ``--label avoid``: the rounds' flights carry the avoid label of the learner's own
states (relabelled from their stored states, with the settings the expert dataset was relabelled
with), the retrained run learns it, and a run that learned it continues with it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from causalnav.dagger import DaggerConfig, make_plan
from causalnav.dagger.loop import fly_round, train_round
from causalnav.data.labels import target_labels
from causalnav.data.reader import open_dataset
from causalnav.data.relabel import is_relabelled, read_relabelled, relabel, relabel_dir
from causalnav.errors import DataError
from causalnav.expert.avoid import CLEAR, KINDS, NONE, UNSEEN, AvoidConfig
from causalnav.training import TrainConfig, train

pytestmark = [pytest.mark.filterwarnings("ignore::causalnav.pilots.policy.TaskMismatchWarning"),
              pytest.mark.filterwarnings("ignore::causalnav.pilots.policy.ProtocolMismatchWarning")]

#: not the default margin: the rounds must be relabelled with the expert dataset's settings
AVOID = AvoidConfig(margin_m=0.3)


def _config(run: Path, out: Path, **changes) -> DaggerConfig:
    settings = dict(run=str(run), out=out, rounds=1, episodes=1, world="forest", epochs=1,
                    eval_trials=1, time_limit_s=4.0, progress=False)
    settings.update(changes)
    return DaggerConfig(**settings)


def _train(data: Path, out: Path, label: str) -> Path:
    return train(TrainConfig(model="cnn", data=str(data), epochs=1, window=8, stride=8, out=str(out),
                             progress_bar=False, limit_train_batches=2, label=label))


def test_avoid_on_an_expert_dataset_not_relabelled_names_the_command(collected_static_forest: Path,
                                                                      tmp_path: Path) -> None:
    run = _train(collected_static_forest, tmp_path / "runs", "target")
    with pytest.raises(DataError, match=r"--label avoid: 2 of the 2 episodes of the expert dataset .* hold no "
                                        rf"avoid labels .*`causalnav data relabel {collected_static_forest} "
                                        r"--label avoid`"):
        make_plan(_config(run, tmp_path / "dagger", label="avoid"))
    assert not (tmp_path / "dagger").exists()  # refused before anything was written


def test_a_round_with_label_avoid_carries_the_avoid_labels_of_the_learners_states(
        collected_static_forest: Path, tmp_path: Path) -> None:
    data = Path(shutil.copytree(collected_static_forest, tmp_path / "expert"))
    relabel(data, "avoid", AVOID)
    learner = _train(data, tmp_path / "runs", "avoid")
    plan = make_plan(_config(learner, tmp_path / "dagger"))
    assert plan.label == "avoid" and plan.avoid == AVOID.to_dict()  # the run's label, by default

    root = fly_round(plan, 1, str(learner))
    ds = open_dataset(root)
    assert len(ds.entries) == 1
    stored = json.loads((relabel_dir(root, "avoid") / "config.json").read_text())
    assert stored["config"] == AVOID.to_dict()
    (entry,) = ds.entries
    assert is_relabelled(ds, entry.slot)
    labels, kinds = read_relabelled(ds, entry.slot)
    assert labels.shape == (entry.length, 3) and set(np.unique(kinds)) <= set(range(len(KINDS)))
    some = kinds != NONE
    assert some.all()  # the static task has a target at every record
    np.testing.assert_allclose(np.linalg.norm(labels[some], axis=1), 1.0, atol=1e-5)
    straight = target_labels(ds.read(entry.slot, "position"), ds.read(entry.slot, "target"),
                             ds.read(entry.slot, "quaternion"))
    same = np.isin(kinds, [CLEAR, UNSEEN])
    assert same.any()
    np.testing.assert_allclose(labels[same], straight[same], atol=1e-6)
    # the labels are what `data relabel` computes on that dataset from scratch
    fresh = Path(shutil.copytree(root, tmp_path / "fresh", ignore=shutil.ignore_patterns("relabel")))
    relabel(fresh, "avoid", AVOID)
    again = read_relabelled(open_dataset(fresh), entry.slot)
    np.testing.assert_array_equal(again[0], labels)
    np.testing.assert_array_equal(again[1], kinds)

    # a rerun of the round flies nothing and keeps the labels
    group = relabel_dir(root, "avoid") / entry.name / "zarr.json"
    written = group.stat().st_mtime_ns
    assert fly_round(plan, 1, str(learner)) == root and group.stat().st_mtime_ns == written

    run = train_round(plan, 1, str(learner), [root])
    config = json.loads((run / "config.json").read_text())["train"]
    assert config["label"] == "avoid" and config["extra_data"] == [str(root)]
    # a DAgger run from the retrained run continues with avoid without being told
    assert make_plan(_config(run, tmp_path / "second")).label == "avoid"
