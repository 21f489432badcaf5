"""The photometric augmentation (``augment=("photometric",)``): seeded per epoch, one draw per
window, each effect measurable on a textured image, refused names, and a real training run."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from causalnav.errors import ConfigError
from causalnav.reproduce import load_preset
from causalnav.training import TrainConfig, train
from causalnav.training.augment import (
    READ_NOISE,
    SHOT_NOISE,
    apply_photometric,
    draw_photometric,
    photometric,
)
from causalnav.training.checkpoints import read_checkpoint
from causalnav.training.module import AUGMENT_STREAM, epoch_seed


def generator(seed: int, epoch: int) -> torch.Generator:
    """The generator a training epoch of ``seed`` draws its augmentations from."""
    return torch.Generator().manual_seed(epoch_seed(seed, epoch, AUGMENT_STREAM))


def textured(windows: int = 1, steps: int = 1, size: int = 32) -> torch.Tensor:
    """Windows ``(B, T, 3, H, W)`` of one textured frame: a 4 px checkerboard (0.2 / 0.7) over
    a left-to-right ramp, slightly tinted per channel."""
    ys, xs = torch.meshgrid(torch.arange(size), torch.arange(size), indexing="ij")
    checker = ((ys // 4 + xs // 4) % 2).float() * 0.5 + 0.2
    ramp = xs.float() / (size - 1) * 0.2 - 0.1
    frame = torch.stack([checker + ramp, checker + ramp * 0.5, checker]).clamp(0.0, 1.0)
    return frame.expand(windows, steps, 3, size, size).clone()


def plain(windows: int, **changes: float) -> dict[str, torch.Tensor]:
    """Parameters that leave every window unchanged, with ``changes`` (one value for all)."""
    params = {"haze": 0.0, "airlight": 0.7, "contrast": 1.0, "gain": 1.0, "blur": 0.0, "noise": 0.0}
    params.update(changes)
    out = {k: torch.full((windows,), float(v)) for k, v in params.items()}
    out["noise_seed"] = torch.tensor([7])
    return out


def test_the_same_seed_and_epoch_give_the_same_batch_and_another_epoch_another() -> None:
    images = torch.rand(4, 3, 3, 16, 16)
    first = photometric(images, generator(0, 2))
    assert torch.equal(first, photometric(images, generator(0, 2)))
    assert not torch.equal(first, photometric(images, generator(0, 3)))
    assert not torch.equal(first, photometric(images, generator(1, 2)))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_shape_dtype_and_range_are_kept_and_the_input_is_not_changed(dtype: torch.dtype) -> None:
    images = torch.rand(6, 4, 3, 20, 24, dtype=dtype)
    before = images.clone()
    out = photometric(images, generator(0, 0))
    assert out.shape == images.shape and out.dtype == dtype
    assert float(out.min()) >= 0.0 and float(out.max()) <= 1.0
    assert torch.equal(images, before)
    assert not torch.equal(out, images)


def test_every_frame_of_a_window_gets_the_same_draw() -> None:
    """A window of identical frames stays a window of identical frames (all but the noise, which
    a sensor draws anew in every frame, at the window's level), and windows draw apart."""
    images = textured(windows=16, steps=5)
    params = draw_photometric(16, generator(0, 0))
    params["noise"] = torch.zeros(16)
    out = apply_photometric(images, params)
    assert torch.equal(out, out[:, :1].expand_as(out))
    assert len({round(float(w.std()), 6) for w in out[:, 0]}) == 16  # each window its own look
    noisy = apply_photometric(images, plain(16, noise=1.0))
    residual = (noisy - images).std(dim=(2, 3, 4))  # (B, T)
    assert not torch.equal(noisy[:, 0], noisy[:, 1])
    assert torch.allclose(residual, residual[:, :1].expand_as(residual), rtol=0.1)


def test_each_effect_changes_the_contrast_as_its_weather_does() -> None:
    images = textured()
    std = float(images.std())
    hazed = apply_photometric(images, plain(1, haze=0.5, airlight=0.8))
    assert float(hazed.std()) == pytest.approx(0.5 * std, rel=1e-5)  # fog: half the contrast left
    assert float(hazed.mean()) == pytest.approx(0.5 * float(images.mean()) + 0.4, rel=1e-5)
    flatter = apply_photometric(images, plain(1, contrast=0.8))
    assert float(flatter.std()) == pytest.approx(0.8 * std, rel=0.02)
    assert float(flatter.mean()) == pytest.approx(float(images.mean()), abs=0.01)
    darker = apply_photometric(images, plain(1, gain=0.6))
    assert float(darker.mean()) == pytest.approx(0.6 * float(images.mean()), rel=1e-5)
    blurred = apply_photometric(images, plain(1, blur=1.0 / 32))  # 1 px at 32 px
    assert 0.5 * std < float(blurred.std()) < 0.9 * std
    assert float(blurred.mean()) == pytest.approx(float(images.mean()), abs=0.01)
    flat = torch.full((1, 1, 3, 64, 64), 0.5)
    noisy = apply_photometric(flat, plain(1, noise=1.0))
    expected = (READ_NOISE**2 + SHOT_NOISE * 0.5) ** 0.5
    assert float(noisy.std()) == pytest.approx(expected, rel=0.05)


def test_the_drawn_windows_lose_and_gain_contrast_over_a_range() -> None:
    """Over many windows the contrast spreads from fog-like (under half) to sharper than clear."""
    images = textured(windows=200)
    ratio = photometric(images, generator(0, 0)).std(dim=(1, 2, 3, 4)) / float(images.std())
    assert float(ratio.min()) < 0.5 and float(ratio.max()) > 1.05
    assert 0.6 < float(ratio.median()) < 1.0


def test_unknown_augmentations_are_refused_with_the_known_names(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"augment=\['fog'\].*flip, photometric"):
        TrainConfig(data="d", augment=("fog",))
    with pytest.raises(ConfigError, match="at most once"):
        TrainConfig(data="d", augment=("photometric", "photometric"))
    assert TrainConfig(data="d", augment=("flip", "photometric")).augment == ("flip", "photometric")
    text = load_preset("smoke").to_toml()
    assert "augment = []" in text
    mine = tmp_path / "mine.toml"
    mine.write_text(text.replace("augment = []", 'augment = ["fog"]'))
    with pytest.raises(ConfigError, match=r"\[train\] augment = \['fog'\].*flip, photometric"):
        load_preset(mine)
    mine.write_text(text.replace("augment = []", 'augment = "photometric"'))
    with pytest.raises(ConfigError, match=r"\[train\] augment .*list of strings"):
        load_preset(mine)
    mine.write_text(text.replace("augment = []", 'augment = ["photometric"]'))
    preset = load_preset(mine)
    assert preset.train.augment == ("photometric",)
    mine.write_text(preset.to_toml())
    assert load_preset(mine) == preset
    mine.write_text(text.replace("augment = []\n", ""))  # a preset written before the key
    assert load_preset(mine).train.augment == ()


def test_a_photometric_run_trains_reproducibly_on_unchanged_validation_windows(
    small_config: Callable[..., TrainConfig], tmp_path: Path
) -> None:
    augmented = train(small_config(augment=("photometric",), out=str(tmp_path / "a")))
    again = train(small_config(augment=("photometric",), out=str(tmp_path / "b")))
    without = train(small_config(out=str(tmp_path / "plain")))
    a, b, c = (read_checkpoint(r / "last.ckpt")["state_dict"] for r in (augmented, again, without))
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert any(not torch.equal(a[k], c[k]) for k in a)  # the augmentation changed what was trained
    summary, plain_summary = (json.loads((r / "summary.json").read_text()) for r in (augmented, without))
    assert summary["finished"]
    assert summary["untrained_val_loss"] == plain_summary["untrained_val_loss"]  # same val windows
    assert json.loads((augmented / "config.json").read_text())["train"]["augment"] == ["photometric"]
