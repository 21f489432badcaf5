"""The paper's convolutional head, shared by every model family (16,168 parameters)."""

from __future__ import annotations

import torch
from torch import nn

from causalnav.errors import ConfigError

__all__ = ["CONV_LAYERS", "MIN_IMAGE_SIZE", "ConvHead", "conv_output_shape"]

#: (filters, kernel, stride) of the four conv layers (paper, "Network Architectures").
CONV_LAYERS: tuple[tuple[int, int, int], ...] = ((16, 5, 3), (32, 3, 2), (64, 2, 2), (8, 2, 2))


def _output_side(image_size: int) -> int:
    size = image_size
    for _, kernel, stride in CONV_LAYERS:
        size = (size - kernel) // stride + 1
        if size < 1:
            return 0
    return size


#: The smallest even image side the conv head takes, px (the camera renders even sizes).
MIN_IMAGE_SIZE = next(n for n in range(2, 1024, 2) if _output_side(n) >= 1)


def conv_output_shape(image_size: int) -> tuple[int, int, int]:
    """(channels, height, width) the head yields for a square ``image_size`` input (valid padding).

    256 -> (8, 10, 10) = 800 features; 128 -> (8, 5, 5); 64 -> (8, 2, 2). Raises ConfigError if
    the image is too small for the four layers.
    """
    size = _output_side(image_size)
    if size < 1:
        raise ConfigError(
            f"image_size {image_size} is too small for the models' conv head; use an image side "
            f"of at least {MIN_IMAGE_SIZE} px (e.g. 64, 128, 256)"
        )
    return CONV_LAYERS[-1][0], size, size


class ConvHead(nn.Module):
    """Four valid-padded conv layers with ReLU: (N, 3, H, W) in [0, 1] -> (N, 8, h, w).

    Applied frame-wise: the policy folds (B, T) into N = B*T.
    """

    def __init__(self, image_size: int) -> None:
        super().__init__()
        self.image_size = image_size
        self.output_shape = conv_output_shape(image_size)
        layers: list[nn.Module] = []
        in_ch = 3
        for filters, kernel, stride in CONV_LAYERS:
            layers += [nn.Conv2d(in_ch, filters, kernel, stride), nn.ReLU()]
            in_ch = filters
        self.layers = nn.Sequential(*layers)
        # Kept in a list so VisualBackProp can read each layer's activations.
        self.convs = [m for m in self.layers if isinstance(m, nn.Conv2d)]

    @property
    def num_features(self) -> int:
        """Flattened output size c*h*w (800 at 256 px)."""
        c, h, w = self.output_shape
        return c * h * w

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) -> (N, 8, h, w) (contiguous)."""
        return self.layers(_fast_layout(images)).contiguous()

    def feature_maps(self, images: torch.Tensor) -> list[torch.Tensor]:
        """Each layer's ReLU output, shallow to deep: [(N,16,..), (N,32,..), (N,64,..), (N,8,..)]."""
        maps = []
        x = _fast_layout(images)
        for module in self.layers:
            x = module(x)
            if isinstance(module, nn.ReLU):
                maps.append(x.contiguous())
        return maps


def _fast_layout(images: torch.Tensor) -> torch.Tensor:
    # On the CPU, oneDNN convolutions run ~1.3-1.5x faster (fwd+bwd, measured at 128 px) on
    # channels-last input; the values are the same up to summation order.
    if images.device.type == "cpu" and images.dim() == 4:
        return images.contiguous(memory_format=torch.channels_last)
    return images
