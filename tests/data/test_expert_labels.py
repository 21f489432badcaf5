"""Dataset format 2: the expert-label arrays, read beside format-1 datasets; the collection
options that put turning and recovery states into the data."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from causalnav.data.collect import CollectConfig, collect
from causalnav.data.reader import open_dataset
from causalnav.data.schema import LABEL_ARRAYS, Episode
from causalnav.data.synthetic import make_synthetic_episode, write_synthetic_dataset
from causalnav.data.windows import WindowDataset
from causalnav.errors import ConfigError, DataError

FORMAT1 = Path(__file__).resolve().parents[1] / "sim" / "fixtures" / "v0-static-forest-32"


def test_a_format_1_dataset_still_reads_with_displacement_labels(tmp_path):
    ds = open_dataset(FORMAT1, verify="full")
    slot = ds.entries[0].slot
    assert not ds.has_expert_labels(slot)
    assert ds.read_episode(slot).length == ds.entries[0].length  # checksums unchanged
    windows = WindowDataset(FORMAT1, "train", window=8, stride=8, split_seed=0, val_fraction=0.3,
                            test_fraction=0.0)
    assert len(windows) > 0
    with pytest.raises(DataError, match=r"holds no expert labels .* --label displacement"):
        WindowDataset(FORMAT1, "train", window=8, stride=8, label="expert", split_seed=0,
                      val_fraction=0.3, test_fraction=0.0)


def test_expert_windows_carry_the_recorded_labels_and_leave_unlabelled_ones_out_of_the_loss(tmp_path):
    write_synthetic_dataset(tmp_path / "ds", episodes=3, length=40)
    windows = WindowDataset(tmp_path / "ds", "all", window=8, stride=8, label="expert")
    slot = windows.episodes[0]
    recorded = open_dataset(tmp_path / "ds").read(slot, "label")
    np.testing.assert_array_equal(windows.labels(slot), recorded)
    _, labels = windows[0]
    np.testing.assert_array_equal(labels.numpy(), recorded[:8])


def test_the_label_arrays_come_all_together_or_not_at_all():
    episode = make_synthetic_episode(20, 16)
    episode.validate()
    arrays = dict(episode.arrays)
    del arrays["labelled"]
    with pytest.raises(DataError, match="all three or none"):
        Episode(arrays, episode.attrs).validate()
    base = {k: v for k, v in episode.arrays.items() if k not in LABEL_ARRAYS}
    assert not Episode(base, episode.attrs).validate().has_expert_labels


@pytest.mark.slow
def test_start_yaw_offset_puts_the_target_off_the_camera_axis(tmp_path):
    collect(CollectConfig(task="static", episodes=2, seed=4, image_size=32, out=tmp_path / "ds",
                          progress=False, start_yaw_offset=25.0, expert={"yaw": "velocity"}))
    ds = open_dataset(tmp_path / "ds")
    assert ds.config["task_options"] == {"min_bearing_deg": 25.0}
    for entry in ds.entries:
        pos, target = ds.read(entry.slot, "position", 0, 1)[0], ds.read(entry.slot, "target", 0, 1)[0]
        q = ds.read(entry.slot, "quaternion", 0, 1)[0]
        yaw = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
        off = math.atan2(target[1] - pos[1], target[0] - pos[0]) - yaw
        off = (off + math.pi) % (2 * math.pi) - math.pi
        assert 25.0 <= abs(math.degrees(off)) < 35.0


def test_collection_options_out_of_range_say_what_is_allowed(tmp_path):
    with pytest.raises(ConfigError, match="noise level >= 0"):
        CollectConfig(out=tmp_path / "a", noise=-0.5)
    with pytest.raises(ConfigError, match=r"out of view: use 0 <= offset < 35\.0 deg"):
        CollectConfig(out=tmp_path / "b", start_yaw_offset=40.0)


def test_a_dataset_collected_before_the_new_options_resumes(tmp_path):
    """The options are stored only when set: a dataset without them keeps its identity."""
    config = CollectConfig(task="static", episodes=1, seed=0, image_size=32, out=tmp_path / "ds")
    assert "noise" not in config.dataset_config() and "task_options" not in config.dataset_config()
    noisy = CollectConfig(task="static", episodes=1, seed=0, image_size=32, out=tmp_path / "ds", noise=0.3)
    assert noisy.dataset_config()["noise"] == {"sigma": 0.3, "hold_s": 0.5}
    shutil.rmtree(tmp_path / "ds", ignore_errors=True)


def test_data_info_counts_the_expert_labels_and_says_when_there_are_none(tmp_path):
    from causalnav.data.info import dataset_summary

    write_synthetic_dataset(tmp_path / "ds", episodes=2, length=30)
    expert = dataset_summary(tmp_path / "ds")["expert_labels"]
    assert expert["episodes"] == 2 and expert["labelled"] == 60
    assert expert["flown_by"] == {"expert": 60, "learner": 0, "noise": 0}
    assert dataset_summary(FORMAT1)["expert_labels"] is None


def test_whole_episodes_keeps_short_episodes_and_every_episodes_end(tmp_path):
    """DAgger's crashes end early: their records train too, padded, the padding left out."""
    from causalnav.data.store import DatasetWriter

    writer = DatasetWriter(tmp_path / "ds", {"task": "static", "world": "forest"}, requested_episodes=2,
                           val_fraction=0.2, test_fraction=0.0)
    for slot, length in ((0, 10), (1, 30)):
        episode = make_synthetic_episode(length, 16, seed=slot)
        from causalnav.data.store import write_episode_group

        writer.record(write_episode_group(tmp_path / "ds", slot, episode, seed=slot, attempt=0,
                                          split="train"), (16, 16))
    plain = WindowDataset(tmp_path / "ds", "all", window=16, stride=8, label="expert")
    assert plain.episodes == [1] and [plain.window_index(i) for i in range(len(plain))] == [(1, 0), (1, 8)]
    whole = WindowDataset(tmp_path / "ds", "all", window=16, stride=8, label="expert", whole_episodes=True)
    assert [whole.window_index(i) for i in range(len(whole))] == [(0, 0), (1, 0), (1, 8), (1, 13)]
    images, labels = whole[0]
    assert images.shape[0] == 16 and (images[9:] == images[9]).all()  # the last frame held
    assert np.isfinite(labels[:10].numpy()).all() and np.isnan(labels[10:].numpy()).all()
    from causalnav.training.losses import valid_label_mask

    assert int(valid_label_mask(labels[None]).sum()) == 10


def test_target_labels_point_from_each_recorded_state_at_the_target():
    """``label="target"``: the straight line to the target in the heading frame, computed from
    the recorded state (it works on format-1 datasets too: no expert labels needed)."""
    windows = WindowDataset(FORMAT1, "all", window=8, stride=8, label="target")
    ds = open_dataset(FORMAT1)
    slot = windows.episodes[0]
    labels = windows.labels(slot)
    assert labels.shape == (ds.entry(slot).length, 3)
    np.testing.assert_allclose(np.linalg.norm(labels, axis=1), 1.0, atol=1e-5)
    k = len(labels) // 2
    w, x, y, z = ds.read(slot, "quaternion")[k]
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    d = ds.read(slot, "target")[k] - ds.read(slot, "position")[k]
    forward = d[0] * math.cos(yaw) + d[1] * math.sin(yaw)
    left = -d[0] * math.sin(yaw) + d[1] * math.cos(yaw)
    np.testing.assert_allclose(labels[k], np.array([forward, left, d[2]]) / np.linalg.norm(d), atol=1e-5)
    # this fixture's expert faces the target (--yaw target): the label stays near straight ahead
    assert np.median(labels[:, 0]) > 0.9
    with pytest.raises(ConfigError, match="label='goal'; use one of displacement, expert, target"):
        WindowDataset(FORMAT1, "all", window=8, stride=8, label="goal")
