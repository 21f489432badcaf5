"""VisualBackProp and integrated gradients on a hand-built conv head whose only path starts in
one known image region, plus shapes, input layouts and bad inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causalnav.analysis import (
    SALIENCY_METHODS,
    as_image_batch,
    integrated_gradients,
    normalize_maps,
    overlay_saliency,
    saliency,
    saliency_agreement,
    visual_backprop,
)
from causalnav.errors import ConfigError
from causalnav.models import MODEL_NAMES, Policy, build_model

SIZE = 64
ROWS, COLS = (6, 30), (26, 52)  # an off-centre, non-square patch: catches flipped/transposed axes


def red_detector(name: str = "ncp", size: int = SIZE) -> Policy:
    """A policy whose conv head only responds to red-minus-green over a whole 5x5 patch.

    Layer 1, filter 0: +1 on red, -1 on green at all 25 taps, bias -20.5, so a unit fires only
    when (nearly) its whole receptive field is red; the other filters are zero. Layers 2-4 pass
    channel 0 on with positive weights (filter 0 only, no bias). On grey frames (R = G) with one
    red patch, every non-zero activation therefore comes from inside the patch.
    """
    torch.manual_seed(0)
    policy = build_model(name, size).eval()
    convs = policy.conv.convs
    with torch.no_grad():
        for conv in convs:
            conv.weight.zero_()
            conv.bias.zero_()
        convs[0].weight[0, 0] = 1.0
        convs[0].weight[0, 1] = -1.0
        convs[0].bias[0] = -20.5
        for conv in convs[1:]:
            conv.weight[0, 0] = 1.0
    return policy


def grey_frames_with_patch(
    rows: tuple[int, int], cols: tuple[int, int], n: int = 2, size: int = SIZE
) -> torch.Tensor:
    """``(n, 3, size, size)`` grey noise (R = G = B) with a pure red patch."""
    rng = np.random.default_rng(1)
    grey = rng.uniform(0.2, 0.9, size=(n, 1, size, size)).astype(np.float32)
    frames = np.repeat(grey, 3, axis=1)
    frames[:, 0, rows[0] : rows[1], cols[0] : cols[1]] = 1.0
    frames[:, 1:, rows[0] : rows[1], cols[0] : cols[1]] = 0.0
    return torch.from_numpy(frames)


def region(rows: tuple[int, int], cols: tuple[int, int], size: int = SIZE) -> np.ndarray:
    mask = np.zeros((size, size), dtype=bool)
    mask[rows[0] : rows[1], cols[0] : cols[1]] = True
    return mask


def test_visual_backprop_highlights_the_only_region_with_a_path() -> None:
    policy = red_detector()
    maps = visual_backprop(policy, grey_frames_with_patch(ROWS, COLS))
    inside = region(ROWS, COLS)
    assert maps.shape == (2, SIZE, SIZE) and maps.dtype == np.float32
    assert maps.min() == 0.0 and maps.max() == pytest.approx(1.0)
    for m in maps:
        assert m[inside].sum() / m.sum() > 0.95
        assert inside[np.unravel_index(m.argmax(), m.shape)]
        assert m[inside].mean() > 0.1  # not a single hot pixel: the patch is lit


def test_visual_backprop_maps_one_unit_to_exactly_its_receptive_field() -> None:
    # A 5x5 red block on layer 1's stride grid (unit (4, 7): pixels rows 12..16, cols 21..25)
    # fires that one unit; the transposed convolutions must put the map exactly there.
    policy = red_detector()
    frames = grey_frames_with_patch((12, 17), (21, 26), n=1)
    layer1 = policy.conv.feature_maps(frames)[0][0, 0]
    assert torch.nonzero(layer1).tolist() == [[4, 7]]
    m = visual_backprop(policy, frames)[0]
    np.testing.assert_array_equal(m > 0, region((12, 17), (21, 26)))


def test_integrated_gradients_is_highest_in_the_informative_region() -> None:
    policy = red_detector()
    frames = grey_frames_with_patch(ROWS, COLS)
    maps = integrated_gradients(policy, frames, steps=16)
    inside = region(ROWS, COLS)
    assert maps.shape == (2, SIZE, SIZE) and maps.dtype == np.float32
    assert 0.0 <= maps.min() and maps.max() == pytest.approx(1.0)
    for m in maps:
        assert m[inside].sum() / m.sum() > 0.95
        assert inside[np.unravel_index(m.argmax(), m.shape)]
    # the two methods agree on where this net looks
    agreement = saliency_agreement(visual_backprop(policy, frames), maps)
    assert agreement.summary()["spearman_mean"] > 0.5
    assert policy.training is False


def test_integrated_gradients_restores_train_mode() -> None:
    policy = red_detector().train()
    integrated_gradients(policy, grey_frames_with_patch(ROWS, COLS, n=1), steps=4)
    assert policy.training


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_every_family_gets_maps_in_unit_range(name: str) -> None:
    torch.manual_seed(0)
    policy = build_model(name, SIZE)
    frames = torch.rand(2, 3, SIZE, SIZE)
    for method in SALIENCY_METHODS:
        options = {"steps": 4} if method == "integrated-gradients" else {}
        maps = saliency(policy, frames, method, **options)
        assert maps.shape == (2, SIZE, SIZE) and maps.dtype == np.float32
        assert np.isfinite(maps).all() and maps.min() >= 0.0 and maps.max() <= 1.0


def test_uint8_hwc_and_float_chw_numpy_frames_give_the_tensor_result() -> None:
    policy = red_detector()
    frames = grey_frames_with_patch(ROWS, COLS)
    as_uint8 = (frames.permute(0, 2, 3, 1).numpy() * 255.0).round().astype(np.uint8)
    reference = visual_backprop(policy, torch.from_numpy(as_uint8).permute(0, 3, 1, 2) / 255.0)
    np.testing.assert_allclose(visual_backprop(policy, as_uint8), reference, atol=1e-6)
    np.testing.assert_allclose(
        visual_backprop(policy, frames.numpy()), visual_backprop(policy, frames), atol=1e-6
    )


def test_wrong_size_names_both_sizes() -> None:
    policy = build_model("cnn", SIZE)
    with pytest.raises(ConfigError, match=r"takes 64x64 frames, got 96x96.*image_size=96"):
        visual_backprop(policy, torch.rand(1, 3, 96, 96))
    with pytest.raises(ConfigError, match=r"64x64.*80x80"):
        integrated_gradients(policy, np.zeros((1, 80, 80, 3), dtype=np.uint8))


@pytest.mark.parametrize(
    ("frames", "message"),
    [
        (torch.rand(3, SIZE, SIZE), r"\(N, 3, H, W\).*images\[None\]"),
        (np.zeros((2, SIZE, SIZE, 3), dtype=np.float32), "channels first"),
        (np.zeros((2, 3, SIZE, SIZE), dtype=np.uint8), r"\(N, H, W, 3\)"),
        (torch.zeros(1, 3, SIZE, SIZE, dtype=torch.uint8), "float"),
        (torch.full((1, 3, SIZE, SIZE), 255.0), "divide"),
        (np.zeros((1, 3, SIZE, SIZE), dtype=np.int32), "dtype"),
        ([[0.0]], "torch tensor or a numpy array"),
    ],
)
def test_bad_frames_are_config_errors(frames: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        as_image_batch(build_model("cnn", SIZE), frames)  # type: ignore[arg-type]


def test_unknown_method_and_bad_steps() -> None:
    policy = build_model("cnn", SIZE)
    with pytest.raises(ConfigError, match="visual-backprop"):
        saliency(policy, torch.rand(1, 3, SIZE, SIZE), "gradcam")
    with pytest.raises(ConfigError, match="steps"):
        integrated_gradients(policy, torch.rand(1, 3, SIZE, SIZE), steps=1)


def test_normalize_maps_per_image() -> None:
    maps = torch.stack([torch.arange(4.0).reshape(2, 2), torch.full((2, 2), 3.0), torch.zeros(2, 2)])
    out = normalize_maps(maps)
    torch.testing.assert_close(out[0], torch.tensor([[0.0, 1 / 3], [2 / 3, 1.0]]))
    torch.testing.assert_close(out[1], torch.ones(2, 2))  # constant and active
    torch.testing.assert_close(out[2], torch.zeros(2, 2))  # silent


def test_agreement_of_identical_opposite_and_constant_maps() -> None:
    rng = np.random.default_rng(0)
    a = rng.random((3, 8, 8))
    b = a.copy()
    b[1] = 1.0 - a[1]
    b[2] = 0.5
    agreement = saliency_agreement(a, b)
    assert agreement.pearson[0] == pytest.approx(1.0) and agreement.spearman[0] == pytest.approx(1.0)
    assert agreement.pearson[1] == pytest.approx(-1.0) and agreement.spearman[1] == pytest.approx(-1.0)
    assert np.isnan(agreement.pearson[2]) and np.isnan(agreement.spearman[2])
    assert agreement.summary()["frames"] == 2
    with pytest.raises(ConfigError):
        saliency_agreement(a, b[:2])


def test_overlay_keeps_unseen_pixels() -> None:
    images = np.full((1, 4, 4, 3), 100, dtype=np.uint8)
    maps = np.zeros((1, 4, 4), dtype=np.float32)
    maps[0, 0, 0] = 1.0
    out = overlay_saliency(images, maps)
    assert out.shape == images.shape and out.dtype == np.uint8
    assert (out[0, 1:] == 100).all() and (out[0, 0, 0] != 100).any()
