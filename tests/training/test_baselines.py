"""The best constant direction: the proof's claim checked numerically, the fit on training
windows, and the settings that decide what validation measures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from causalnav.data.windows import WindowDataset
from causalnav.errors import ConfigError
from causalnav.training import TrainConfig, cosine_terms
from causalnav.training.baselines import STRAIGHT_AHEAD, best_constant, fit_constant
from causalnav.training.config import DEFAULT_VAL_STRIDE


def mean_cosine(direction: np.ndarray, labels: np.ndarray) -> float:
    unit = labels / np.linalg.norm(labels, axis=1, keepdims=True)
    return float((unit @ direction).mean() / np.linalg.norm(direction))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_normalised_label_sum_maximises_the_mean_cosine(seed: int) -> None:
    rng = np.random.default_rng(seed)
    # labels around "ahead" like a flight's, plus a few far off; not all unit length
    labels = rng.normal([1.0, 0.2, -0.1], 0.6, size=(500, 3)) * rng.uniform(0.5, 2, (500, 1))
    unit = labels / np.linalg.norm(labels, axis=1, keepdims=True)
    c = best_constant(unit.sum(axis=0))
    assert np.linalg.norm(c) == pytest.approx(1.0)
    best = mean_cosine(c, labels)
    # its score is |S| / n ...
    assert best == pytest.approx(np.linalg.norm(unit.sum(axis=0)) / len(labels))
    # ... and no other direction does better: random ones, small perturbations, straight ahead
    others = rng.normal(size=(2000, 3))
    others = np.concatenate([others, c + 1e-3 * rng.normal(size=(200, 3)), [STRAIGHT_AHEAD]])
    assert max(mean_cosine(o, labels) for o in others) <= best + 1e-12
    # the loss the trainer computes agrees
    total, count = cosine_terms(torch.tensor(c).expand(1, len(labels), 3).float(),
                                torch.tensor(labels[None]).float())
    assert float(-total / count) == pytest.approx(best, abs=1e-5)


def test_labels_summing_to_zero_fall_back_to_straight_ahead() -> None:
    assert best_constant(np.zeros(3)).tolist() == list(STRAIGHT_AHEAD)


def test_fit_constant_weights_each_training_window(blob_dataset: Path) -> None:
    train = WindowDataset(blob_dataset, "train", window=16, stride=4)
    fit = fit_constant(train)
    # brute force over the items the loader yields
    labels = torch.stack([train[i][1] for i in range(len(train))]).double().numpy().reshape(-1, 3)
    unit = labels / np.linalg.norm(labels, axis=1, keepdims=True)
    expected = unit.sum(axis=0) / np.linalg.norm(unit.sum(axis=0))
    np.testing.assert_allclose(fit["direction"], expected, atol=1e-9)
    assert fit["train_labels"] == len(train) * 16 and fit["train_windows"] == len(train)
    assert fit["train_cosine"] == pytest.approx(mean_cosine(expected, labels))
    # the blob drone flies ahead with a symmetric sideways swing: the best constant is ahead
    assert fit["direction"][0] > 0.99


def test_validation_windows_overlap_by_default_and_the_new_settings_are_checked() -> None:
    assert TrainConfig(data="d").val_stride == DEFAULT_VAL_STRIDE == 8
    assert TrainConfig(data="d", window=4).val_stride == 4  # never skips records
    assert TrainConfig(data="d", val_stride=64).val_stride == 64
    c = TrainConfig(data="d", test_fraction=0.2, strategy="ddp", devices=2)
    assert TrainConfig.from_dict(c.to_dict()) == c and c.distributed
    assert "strategy" not in c.resume_key() and "test_fraction" in c.resume_key()
    with pytest.raises(ConfigError, match=r"strategy='fsdp'; allowed strategies: auto, ddp"):
        TrainConfig(data="d", strategy="fsdp")
    with pytest.raises(ConfigError, match=r"batch_size=8 windows cannot be shared equally by "
                                          r"devices=3"):
        TrainConfig(data="d", devices=3)
    with pytest.raises(ConfigError, match=r"test_fraction=1\.0"):
        TrainConfig(data="d", test_fraction=1.0)
    with pytest.raises(ConfigError, match="leave no episode for training"):
        TrainConfig(data="d", val_fraction=0.5, test_fraction=0.5)
