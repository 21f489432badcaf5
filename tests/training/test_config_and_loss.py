"""TrainConfig validation and the cosine loss."""

from __future__ import annotations

import math

import pytest
import torch

from causalnav.errors import ConfigError
from causalnav.training import TrainConfig, cosine_loss, cosine_terms


def test_defaults_follow_the_paper() -> None:
    c = TrainConfig(data="d")
    assert (c.epochs, c.batch_size, c.lr, c.betas, c.window) == (30, 8, 5e-4, (0.9, 0.999), 64)
    assert c.device == "auto" and c.num_workers == 0


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"epochs": 31}, "epochs=31"),
        ({"epochs": 0}, "epochs=0"),
        ({"lr": 0.0}, "lr=0.0"),
        ({"lr": float("nan")}, "lr=nan"),
        ({"betas": (0.9, 1.0)}, "betas"),
        ({"batch_size": 0}, "batch_size=0"),
        ({"val_fraction": 1.0}, "val_fraction=1.0"),
        ({"device": "tpu"}, "allowed devices"),
        ({"precision": "8"}, "allowed precisions"),
        ({"seed": -1}, "seed=-1"),
        ({"data": ""}, "data is empty"),
        ({"model_overrides": {"x": object()}}, "model_overrides"),
        ({"deterministic": "yes"}, "deterministic"),
    ],
)
def test_bad_settings_name_the_value(changes: dict, words: str) -> None:
    with pytest.raises(ConfigError, match=words.replace("(", r"\(")):
        TrainConfig(**{"data": "d", **changes})


def test_round_trip_and_unknown_keys() -> None:
    c = TrainConfig(data="d", model="cnn", stride=3, model_overrides={"units": 8})
    assert TrainConfig.from_dict(c.to_dict()) == c
    with pytest.raises(ConfigError, match=r"unknown TrainConfig field\(s\)"):
        TrainConfig.from_dict({**c.to_dict(), "epochz": 3})
    assert "epochs" not in c.resume_key() and "lr" in c.resume_key()


def test_cosine_loss_values() -> None:
    labels = torch.nn.functional.normalize(torch.randn(2, 5, 3), dim=-1)
    assert cosine_loss(labels * 3.0, labels).item() == pytest.approx(-1.0, abs=1e-6)
    assert cosine_loss(-labels, labels).item() == pytest.approx(1.0, abs=1e-6)
    ortho = torch.linalg.cross(labels, torch.randn(2, 5, 3))
    assert cosine_loss(ortho, labels).item() == pytest.approx(0.0, abs=1e-5)


def test_zero_labels_are_masked_and_nan_propagates() -> None:
    labels = torch.zeros(1, 4, 3)
    labels[0, :2, 0] = 1.0  # two valid steps, two "no motion" steps
    pred = torch.zeros(1, 4, 3)
    pred[0, :, 0] = 1.0
    pred[0, 2:, 0] = -1.0  # wrong only where labels are zero: must not count
    total, count = cosine_terms(pred, labels)
    assert count.item() == 2 and total.item() == pytest.approx(-2.0)
    assert cosine_loss(pred, labels).item() == pytest.approx(-1.0)
    assert cosine_loss(pred, torch.zeros(1, 4, 3)).item() == 0.0
    pred[0, 0, 0] = float("nan")
    assert math.isnan(cosine_loss(pred, labels).item())
    with pytest.raises(ValueError, match=r"\(B, T, 3\)"):
        cosine_loss(torch.zeros(1, 4, 2), torch.zeros(1, 4, 2))
