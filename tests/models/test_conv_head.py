"""The shared conv head: the paper's parameter count and output sizes."""

from __future__ import annotations

import pytest
import torch

from causalnav.errors import ConfigError
from causalnav.models import ConvHead, conv_output_shape


def test_conv_head_has_the_papers_16168_parameters() -> None:
    head = ConvHead(256)
    assert sum(p.numel() for p in head.parameters()) == 16_168
    assert [c.out_channels for c in head.convs] == [16, 32, 64, 8]
    assert [c.kernel_size for c in head.convs] == [(5, 5), (3, 3), (2, 2), (2, 2)]
    assert [c.stride for c in head.convs] == [(3, 3), (2, 2), (2, 2), (2, 2)]
    assert all(c.padding == (0, 0) for c in head.convs)


@pytest.mark.parametrize(("size", "expected"), [(256, (8, 10, 10)), (128, (8, 5, 5)), (64, (8, 2, 2))])
def test_conv_head_output_shape(size: int, expected: tuple[int, int, int]) -> None:
    head = ConvHead(size)
    out = head(torch.rand(2, 3, size, size))
    assert tuple(out.shape[1:]) == expected == conv_output_shape(size)
    assert (out >= 0).all()  # ReLU after the last layer
    assert ConvHead(256).num_features == 800


def test_feature_maps_are_the_four_relu_outputs() -> None:
    head = ConvHead(64)
    x = torch.rand(1, 3, 64, 64)
    maps = head.feature_maps(x)
    assert [m.shape[1] for m in maps] == [16, 32, 64, 8]
    torch.testing.assert_close(maps[-1], head(x))


def test_too_small_image_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="too small"):
        conv_output_shape(16)
