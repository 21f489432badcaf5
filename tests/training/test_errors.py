"""Bad input gives errors that name the bad value and say what is allowed."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from causalnav.errors import ConfigError, DataError
from causalnav.training import TrainConfig, load_policy, read_dataset_info, train
from causalnav.training.checkpoints import read_checkpoint


def test_unknown_model_lists_the_known_ones(small_config: Callable[..., TrainConfig]) -> None:
    with pytest.raises(ConfigError, match=r"unknown model 'transformer'.*lstm"):
        train(small_config(model="transformer"))


def test_a_path_that_is_not_a_dataset(small_config: Callable[..., TrainConfig],
                                      tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        train(small_config(data=str(tmp_path / "missing")))
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder" / "notes.txt").write_text("hello")
    with pytest.raises(DataError, match="not a causalnav dataset"):
        train(small_config(data=str(tmp_path / "folder")))


def test_episodes_shorter_than_a_window(small_config: Callable[..., TrainConfig],
                                        make_dataset: Callable[..., Path], tmp_path: Path) -> None:
    short = make_dataset(tmp_path / "short", episodes=3, length=64)
    with pytest.raises(DataError, match=r"65 records a 64-step window needs.*\[64, 64\]"):
        train(small_config(data=str(short), window=64))
    read_dataset_info(short).check_window(63)  # 64 records are enough for 63 steps


def test_resume_refuses_a_checkpoint_of_another_run(
    small_config: Callable[..., TrainConfig], make_dataset: Callable[..., Path], tmp_path: Path
) -> None:
    run_dir = train(small_config(epochs=1))
    # same task-world folder, but 48-pixel images: another image size and another dataset
    bigger = make_dataset(tmp_path / "static-forest-48", episodes=4, image_size=48)
    with pytest.raises(ConfigError, match=r"cannot resume .*image size: checkpoint has 32, asked for 48"):
        train(small_config(data=str(bigger), epochs=2))
    with pytest.raises(ConfigError, match=r"setting lr: checkpoint has 0.0005, asked for 0.001"):
        train(small_config(epochs=2, lr=1e-3))
    with pytest.raises(ConfigError, match=r"model config"):
        train(small_config(epochs=2, model_overrides={"units": 8}))
    assert read_checkpoint(run_dir / "last.ckpt")["epoch"] == 0  # untouched by the refusals


def test_loading_checks_model_and_image_size(small_config: Callable[..., TrainConfig],
                                             tmp_path: Path) -> None:
    run_dir = train(small_config(epochs=1))
    assert load_policy(run_dir, model="lstm", image_size=32).config.name == "lstm"
    with pytest.raises(ConfigError, match="holds a 'lstm' model, not 'ncp'"):
        load_policy(run_dir, model="ncp")
    with pytest.raises(ConfigError, match="trained on 32-pixel images, not 64"):
        load_policy(run_dir, image_size=64)
    with pytest.raises(DataError, match="neither a run folder nor a checkpoint"):
        load_policy(tmp_path / "nowhere")
    with pytest.raises(DataError, match=r"has no best\.ckpt"):
        load_policy(tmp_path)
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(DataError, match="cannot be read as a checkpoint"):
        load_policy(junk)
    foreign = tmp_path / "foreign.ckpt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(DataError, match="not a causalnav training checkpoint"):
        load_policy(foreign)


def test_training_skips_a_corrupt_episode_before_the_first_epoch(
        make_dataset: Callable[..., Path], tmp_path: Path) -> None:
    """A damaged chunk is found by the full check before the first epoch: the episode is left
    out with a warning, and training runs to the end instead of dying in the middle of an epoch."""
    from causalnav.data.reader import open_dataset
    from causalnav.data.store import CorruptEpisodeWarning
    from causalnav.training import load_run

    root = make_dataset(tmp_path / "blob", episodes=5)
    train_slots = [e.slot for e in open_dataset(root).split("train")]
    group = f"{train_slots[0]:06d}"
    chunk = sorted(p for p in (root / "episodes" / group / "image" / "c").rglob("*") if p.is_file())[0]
    raw = bytearray(chunk.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    chunk.write_bytes(bytes(raw))
    config = TrainConfig(model="lstm", data=str(root), seed=0, epochs=1, window=16, stride=8,
                         batch_size=4, out=str(tmp_path / "runs"), progress_bar=False)
    with pytest.warns(CorruptEpisodeWarning, match=group):
        run = load_run(train(config))
    assert len(run.meta["dataset"]["train_lengths"]) == len(train_slots) - 1
    assert run.meta["history"][-1]["epoch"] == 0


def test_a_run_from_before_overlapping_validation_windows_names_its_stride() -> None:
    """Old runs stored val_stride None, which meant stride = window; resuming one with the new
    default (8) would change the validation windows in the middle of the run."""
    from causalnav.training.checkpoints import check_resume

    old = TrainConfig(data="d", window=16, val_stride=16).to_dict()
    old["val_stride"] = None
    meta = {"model": "lstm", "image_size": 32, "model_config": {}, "dataset": {"dataset_id": "x"},
            "train_config": old}
    expected = {"model": "lstm", "image_size": 32, "model_config": {}, "dataset_id": "x"}
    new = TrainConfig(data="d", window=16)
    with pytest.raises(ConfigError, match="setting val_stride: checkpoint has 16, asked for 8"):
        check_resume(meta, {**expected, "resume_key": new.resume_key()}, Path("last.ckpt"))
    check_resume(meta, {**expected, "resume_key": new.replace(val_stride=16).resume_key()},
                 Path("last.ckpt"))


def test_a_run_from_before_the_cell_rename_resumes() -> None:
    """Old runs store the model's cell settings under "head"; the same model resumes."""
    from causalnav.models import build_model
    from causalnav.training.checkpoints import check_resume

    config = build_model("lstm", 32).config.to_dict()
    old = dict(config)
    old["head"] = old.pop("cell")
    train = TrainConfig(data="d", window=16)
    meta = {"model": "lstm", "image_size": 32, "model_config": old, "dataset": {"dataset_id": "x"},
            "train_config": train.to_dict()}
    expected = {"model": "lstm", "image_size": 32, "model_config": config, "dataset_id": "x",
                "resume_key": train.resume_key()}
    check_resume(meta, expected, Path("last.ckpt"))  # no "another run" refusal
    other = dict(config, cell=dict(config["cell"], units=8))
    with pytest.raises(ConfigError, match="model config"):
        check_resume(meta, {**expected, "model_config": other}, Path("last.ckpt"))
