"""Training runs on a small learnable dataset: learning, determinism, resume, checkpoints."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import pytest
import torch

from causalnav.data.windows import WindowDataset
from causalnav.errors import ConfigError
from causalnav.models import MODEL_NAMES
from causalnav.models.inputs import frames_to_input
from causalnav.training import TrainConfig, cosine_terms, load_policy, load_run, train
from causalnav.training.checkpoints import read_checkpoint
from causalnav.training.module import flip_windows

LOSS_COLUMNS = ("epoch", "train_loss", "val_loss", "train_windows", "val_windows")


def metrics(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open() as f:
        return [{k: row[k] for k in LOSS_COLUMNS} for row in csv.DictReader(f)]


def assert_same_training_state(a: Path, b: Path) -> None:
    """Weights, optimizer state and loss curves of two run folders are exactly equal."""
    ca, cb = read_checkpoint(a / "last.ckpt"), read_checkpoint(b / "last.ckpt")
    assert ca["epoch"] == cb["epoch"] and ca["global_step"] == cb["global_step"]
    assert ca["state_dict"].keys() == cb["state_dict"].keys()
    for key, value in ca["state_dict"].items():
        assert torch.equal(value, cb["state_dict"][key]), key
    sa, sb = ca["optimizer_states"][0]["state"], cb["optimizer_states"][0]["state"]
    assert sa.keys() == sb.keys()
    for idx in sa:
        for name in ("exp_avg", "exp_avg_sq", "step"):
            assert torch.equal(sa[idx][name], sb[idx][name]), (idx, name)
    assert metrics(a) == metrics(b)


@pytest.fixture(scope="module")
def straight_run(blob_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The reference: 2 uninterrupted epochs (same settings as ``small_config()``)."""
    out = tmp_path_factory.mktemp("straight")
    config = TrainConfig(model="lstm", data=str(blob_dataset), seed=0, epochs=2, window=16,
                         stride=4, batch_size=4, limit_train_batches=4, out=str(out),
                         progress_bar=False, in_memory=True)
    return train(config)


def test_run_folder_layout_and_training_beats_the_untrained_model(straight_run: Path) -> None:
    assert straight_run.parts[-3:] == ("static-forest", "lstm", "seed0")
    for name in ("best.ckpt", "last.ckpt", "config.json", "metrics.csv", "summary.json",
                 "logs/version_0/metrics.csv"):
        assert (straight_run / name).is_file(), name
    assert list((straight_run / "tensorboard").glob("events.out.tfevents.*"))
    rows = metrics(straight_run)
    assert [int(r["epoch"]) for r in rows] == [-1, 0, 1]
    assert all(int(r["train_windows"]) == 16 for r in rows[1:])  # 4 batches of 4 windows
    summary = json.loads((straight_run / "summary.json").read_text())
    assert summary["finished"] and summary["last_epoch"] == 1
    assert summary["untrained_val_loss"] == pytest.approx(float(rows[0]["val_loss"]))
    assert summary["best_val_loss"] == min(float(r["val_loss"]) for r in rows[1:])
    assert summary["best_val_loss"] < summary["untrained_val_loss"] - 0.1
    assert summary["windows_per_s"] > 0 and summary["parameters"]["conv"] == 16168
    config = json.loads((straight_run / "config.json").read_text())
    assert config["train"]["model"] == "lstm" and config["model"]["image_size"] == 32
    assert config["dataset"]["dataset_id"] == summary["dataset_id"]


def test_same_seed_gives_the_same_curves(
    straight_run: Path, small_config: Callable[..., TrainConfig], tmp_path: Path
) -> None:
    # loading in a worker process instead of the main one changes nothing either
    again = train(small_config(out=str(tmp_path / "again"), num_workers=1))
    assert_same_training_state(straight_run, again)
    other = train(small_config(out=str(tmp_path / "other"), seed=1, epochs=1))
    assert metrics(other)[1]["val_loss"] != metrics(straight_run)[1]["val_loss"]


class Interrupt(pl.Callback):
    """Kills the run at the start of epoch ``at`` (after epoch ``at - 1`` was checkpointed)."""

    def __init__(self, at: int) -> None:
        self.at = at

    def on_train_epoch_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if trainer.current_epoch == self.at:
            raise RuntimeError("simulated crash")


def test_interrupted_run_resumes_to_the_same_weights(
    straight_run: Path, small_config: Callable[..., TrainConfig], tmp_path: Path
) -> None:
    config = small_config(out=str(tmp_path / "crash"))
    with pytest.raises(RuntimeError, match="simulated crash"):
        train(config, callbacks=[Interrupt(at=1)])
    run_dir = straight_run.relative_to(straight_run.parents[2])
    crashed = tmp_path / "crash" / run_dir
    assert read_checkpoint(crashed / "last.ckpt")["epoch"] == 0
    assert not json.loads((crashed / "summary.json").read_text())["finished"]
    assert train(config) == crashed  # the same command again resumes from last.ckpt
    assert_same_training_state(straight_run, crashed)
    train(config)  # a finished run: nothing more to do, nothing changes
    assert_same_training_state(straight_run, crashed)

    # stopping after 1 epoch and asking for 2 later continues the same way
    extended = train(small_config(out=str(tmp_path / "ext"), epochs=1))
    assert [int(r["epoch"]) for r in metrics(extended)] == [-1, 0]
    train(small_config(out=str(tmp_path / "ext"), epochs=2))
    assert_same_training_state(straight_run, extended)


CHILD = """
import json, sys, time
import lightning.pytorch as pl
from causalnav.training import TrainConfig, train

class Hang(pl.Callback):
    def on_train_epoch_start(self, trainer, pl_module):
        if trainer.current_epoch == 1:
            print("EPOCH-1-STARTED", flush=True)
            time.sleep(600)

train(TrainConfig.from_dict(json.loads(sys.argv[1])), callbacks=[Hang()])
"""


@pytest.mark.slow
def test_sigkilled_run_resumes_to_the_same_weights(
    straight_run: Path, small_config: Callable[..., TrainConfig], tmp_path: Path
) -> None:
    config = small_config(out=str(tmp_path / "killed"))
    child = subprocess.Popen([sys.executable, "-c", CHILD, json.dumps(config.to_dict())],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert child.stdout is not None
        line = child.stdout.readline()  # blocks until epoch 0 is checkpointed and epoch 1 runs
        assert line.strip() == "EPOCH-1-STARTED"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=60)
    assert child.returncode == -signal.SIGKILL
    run_dir = train(config)
    assert_same_training_state(straight_run, run_dir)


def _val_loss(policy: torch.nn.Module, dataset: Path, window: int, stride: int) -> float:
    windows = WindowDataset(dataset, "val", window=window, stride=stride, transform=frames_to_input)
    total, count = torch.zeros(()), torch.zeros(())
    with torch.no_grad():
        for i in range(len(windows)):
            images, labels = windows[i]
            directions, _ = policy(images[None])
            t, c = cosine_terms(directions, labels[None])
            total, count = total + t, count + c
    return float(total / count)


def test_checkpoint_carries_its_config_and_load_policy_flies(
    straight_run: Path, blob_dataset: Path
) -> None:
    run = load_run(straight_run)
    meta = run.meta
    assert meta["model"] == "lstm" and meta["image_size"] == 32
    assert meta["model_config"]["name"] == "lstm"
    assert meta["train_config"]["lr"] == 5e-4 and meta["train_config"]["window"] == 16
    assert meta["dataset"]["task"] == "static" and meta["dataset"]["world"] == "forest"
    assert meta["code_version"].startswith("0.")
    assert meta["history"][0]["epoch"] == -1

    policy = load_policy(straight_run)
    assert not policy.training and policy.config.image_size == 32
    direction, state = policy.step(torch.rand(1, 3, 32, 32))
    assert direction.shape == (1, 3) and torch.isfinite(direction).all()
    direction2, _ = policy.step(torch.rand(1, 3, 32, 32), state)
    assert direction2.shape == (1, 3)
    # the loaded best checkpoint reproduces the best validation loss of the summary
    summary = json.loads((straight_run / "summary.json").read_text())
    stride = meta["train_config"]["val_stride"]  # validation windows overlap by default
    assert _val_loss(policy, blob_dataset, 16, stride) == pytest.approx(summary["best_val_loss"],
                                                                         abs=1e-5)
    # a checkpoint file works as well as the run folder
    last = load_policy(straight_run / "last.ckpt")
    assert all(torch.equal(a, b) for a, b in zip(last.state_dict().values(),
                                                   policy.state_dict().values(), strict=True)) \
        == (summary["best_epoch"] == summary["last_epoch"])


class PoisonWeights(pl.Callback):
    """Sets one weight to NaN before batch ``batch`` of epoch ``epoch``."""

    def __init__(self, epoch: int, batch: int) -> None:
        self.epoch, self.batch = epoch, batch

    def on_train_batch_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule,
                             batch: Any, batch_idx: int) -> None:
        if trainer.current_epoch == self.epoch and batch_idx == self.batch:
            with torch.no_grad():
                next(pl_module.parameters()).view(-1)[0] = float("nan")


def test_nan_loss_stops_with_the_step_and_keeps_the_last_good_checkpoint(
    small_config: Callable[..., TrainConfig],
) -> None:
    from causalnav.training import NonFiniteLossError

    config = small_config()
    with pytest.raises(NonFiniteLossError, match=r"epoch 1, batch 2 \(global step 6\)") as err:
        train(config, callbacks=[PoisonWeights(epoch=1, batch=2)])
    assert "last.ckpt (after epoch 0)" in str(err.value)
    run_dir = Path(config.out) / "static-forest" / "lstm" / "seed0"
    ckpt = read_checkpoint(run_dir / "last.ckpt")
    assert ckpt["epoch"] == 0
    assert all(torch.isfinite(v).all() for v in ckpt["state_dict"].values())
    assert json.loads((run_dir / "summary.json").read_text())["last_epoch"] == 0


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_every_registered_model_trains_and_flies(
    model: str, small_config: Callable[..., TrainConfig]
) -> None:
    run_dir = train(small_config(model=model, epochs=1, limit_train_batches=2))
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["model"] == model and summary["finished"]
    policy = load_policy(run_dir, model=model)
    # the recorded best validation loss is what the loaded best checkpoint scores (to float32
    # batching noise, ~1e-5 for the ODE solvers; other weights score far off)
    config = small_config(model=model)
    assert config.val_stride is not None
    assert _val_loss(policy, Path(config.data), config.window, config.val_stride) == pytest.approx(
        summary["best_val_loss"], abs=1e-4)
    direction, _ = policy.step(torch.rand(2, 3, 32, 32))
    assert direction.shape == (2, 3) and torch.isfinite(direction).all()


def test_explicit_ltc_constraints_hold_after_every_optimiser_step(
        small_config: Callable[..., TrainConfig]) -> None:
    """With implicit_param_constraints=False the raw w, sensory_w, cm, gleak are clipped at 0
    after each step: a large learning rate pushes some below 0 without the clipping."""
    from causalnav.models import build_model

    config = small_config(model="ncp", epochs=1, lr=0.5, limit_train_batches=3,
                          model_overrides={"implicit_param_constraints": False})
    run = load_run(train(config))
    cell = run.policy.cell
    for name in ("w", "sensory_w", "cm", "gleak"):
        assert float(getattr(cell, name).detach().min()) >= 0.0, name
    # the same step without the projection leaves negative values (the test can fail)
    policy = build_model("ncp", 32, implicit_param_constraints=False)
    opt = torch.optim.Adam(policy.parameters(), lr=0.5)
    images = torch.rand(2, 4, 3, 32, 32)
    for _ in range(3):
        out, _ = policy(images)
        loss = -out.sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert min(float(getattr(policy.cell, n).detach().min()) for n in ("w", "sensory_w", "cm", "gleak")) < 0


# -- augmentation: augment=("flip",) mirrors half the training windows, lateral labels negated

def test_flip_mirrors_the_chosen_windows_and_their_lateral_labels() -> None:
    images = torch.rand(3, 4, 3, 8, 8)
    labels = torch.rand(3, 4, 3)
    which = torch.tensor([True, False, True])
    flipped, mirrored = flip_windows(images, labels, which)
    assert torch.equal(flipped[0, :, :, :, 0], images[0, :, :, :, 7])  # column 0 <- column 7
    assert torch.equal(flipped[1], images[1]) and torch.equal(mirrored[1], labels[1])
    assert torch.equal(mirrored[2, :, 1], -labels[2, :, 1]) and torch.equal(mirrored[2, :, ::2], labels[2, :, ::2])
    twice = flip_windows(*flip_windows(images, labels, which), which)
    assert torch.equal(twice[0], images) and torch.equal(twice[1], labels)


def test_bad_augmentations_are_named(small_config: Callable[..., TrainConfig]) -> None:
    with pytest.raises(ConfigError, match=r"augment=\['rotate'\].*flip"):
        small_config(augment=("rotate",))
    with pytest.raises(ConfigError, match="at most once"):
        small_config(augment=("flip", "flip"))


def test_flip_trains_reproducibly_and_resumes_to_the_same_weights(
    small_config: Callable[..., TrainConfig], tmp_path: Path
) -> None:
    """The blob data's image column encodes the lateral motion (left blob: moving left), so the
    mirror with negated labels is still true data and the run still learns."""
    whole = train(small_config(augment=("flip",), out=str(tmp_path / "a")))
    again = train(small_config(augment=("flip",), out=str(tmp_path / "b")))
    assert_same_training_state(whole, again)
    plain = train(small_config(out=str(tmp_path / "plain")))
    a = torch.load(whole / "last.ckpt", weights_only=False)["state_dict"]
    b = torch.load(plain / "last.ckpt", weights_only=False)["state_dict"]
    assert any(not torch.equal(a[k], b[k]) for k in a)  # the flips changed what was trained
    assert json.loads((whole / "config.json").read_text())["train"]["augment"] == ["flip"]
    with pytest.raises(RuntimeError, match="simulated crash"):
        train(small_config(augment=("flip",), out=str(tmp_path / "crash")), callbacks=[Interrupt(at=1)])
    resumed = train(small_config(augment=("flip",), out=str(tmp_path / "crash")))
    assert_same_training_state(whole, resumed)
    with pytest.raises(ConfigError, match="augment"):  # the flipped run is not a plain one's
        train(small_config(out=str(tmp_path / "crash"), epochs=3))
    summary = json.loads((whole / "summary.json").read_text())
    assert summary["best_val_loss"] < summary["untrained_val_loss"]
