"""The keypoint readout: a full-resolution conv and a spatial softmax that says where in the
frame each channel responds, as a model option beside the paper's flattened conv head."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causalnav.analysis.saliency import visual_backprop
from causalnav.errors import ConfigError
from causalnav.models import ModelConfig, build_model
from causalnav.models.conv_head import KEYPOINT_CHANNELS, ConvHead, KeypointHead, make_conv_head

SIZE = 64


def _red_detector(head: KeypointHead) -> None:
    """Channel 0 responds to red only (R - G - B at the centre tap); the others are silent."""
    with torch.no_grad():
        head.conv.weight.zero_()
        head.conv.bias.fill_(-1.0)
        head.conv.weight[0, :, 1, 1] = torch.tensor([1.0, -1.0, -1.0])
        head.conv.bias[0] = 0.0
        head.log_temperature.fill_(np.log(50.0))


@pytest.mark.parametrize(("row", "col"), [(10, 50), (40, 5), (32, 32)])
def test_a_channel_reads_where_a_small_red_target_is(row: int, col: int) -> None:
    head = KeypointHead(SIZE)
    _red_detector(head)
    image = torch.full((1, 3, SIZE, SIZE), 0.3)
    image[0, :, row:row + 2, col:col + 2] = torch.tensor([1.0, 0.0, 0.0])[:, None, None]
    keypoints = head(image)
    assert keypoints.shape == (1, KEYPOINT_CHANNELS, 2)
    side = torch.linspace(-1, 1, SIZE)
    x, y = keypoints[0, 0].tolist()
    # the 2 x 2 px target's centre, to within a pixel
    assert abs(x - (side[col] + side[col + 1]) / 2) < 2 / SIZE
    assert abs(y - (side[row] + side[row + 1]) / 2) < 2 / SIZE
    # a silent channel spreads evenly: its keypoint is the image centre
    assert torch.allclose(keypoints[0, 1], torch.zeros(2), atol=1e-6)


def test_the_keypoints_follow_the_image_not_the_scene_layout() -> None:
    """No weight is tied to a position: shifting the frame shifts every keypoint (away from the
    borders), which is what lets the head read a target's place on scenes it never saw."""
    torch.manual_seed(0)
    head = KeypointHead(SIZE)
    with torch.no_grad():
        head.log_temperature.fill_(np.log(200.0))
    image = torch.zeros(1, 3, SIZE, SIZE)
    image[0, :, 20:24, 20:24] = torch.rand(3, 4, 4)
    shifted = torch.roll(image, shifts=(6, 10), dims=(2, 3))
    moved = head(shifted) - head(image)
    responding = head.feature_maps(image)[0].amax(dim=(2, 3))[0] > head.feature_maps(torch.zeros_like(image))[0].amax(dim=(2, 3))[0] + 0.05
    assert responding.any()
    step = 2 / (SIZE - 1)
    assert torch.allclose(moved[0, responding], torch.tensor([10 * step, 6 * step]).expand(int(responding.sum()), 2), atol=0.05)


@pytest.mark.parametrize("name", ["ncp", "lstm", "cnn"])
def test_a_keypoint_model_flies_a_sequence_and_round_trips_its_config(name: str) -> None:
    policy = build_model(name, SIZE, readout="keypoints")
    assert isinstance(policy.conv, KeypointHead) and policy.config.readout == "keypoints"
    directions, _ = policy(torch.rand(2, 3, 3, SIZE, SIZE))
    assert directions.shape == (2, 3, 3)
    assert ModelConfig.from_dict(policy.config.to_dict()) == policy.config
    # the paper's head stays the default
    assert isinstance(build_model(name, SIZE).conv, ConvHead)
    assert policy.num_parameters()["conv"] == 3 * 9 * KEYPOINT_CHANNELS + KEYPOINT_CHANNELS + 1


def test_visual_backprop_maps_a_keypoint_models_frames() -> None:
    policy = build_model("ncp", SIZE, readout="keypoints").eval()
    frames = np.random.default_rng(0).integers(0, 256, (2, SIZE, SIZE, 3), dtype=np.uint8)
    maps = visual_backprop(policy, frames)
    assert maps.shape == (2, SIZE, SIZE) and 0 <= maps.min() and maps.max() <= 1


def test_an_unknown_readout_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"unknown readout 'pool'.*flatten, keypoints"):
        build_model("ncp", SIZE, readout="pool")
    with pytest.raises(ConfigError, match="unknown readout"):
        make_conv_head(SIZE, "pool")
    with pytest.raises(ConfigError, match="too small"):
        KeypointHead(16)
