"""The image encoders in front of every model's cell.

- ``flatten`` (the paper's): :class:`ConvHead`, four strided conv layers (16,168 parameters)
  whose last map is flattened: 800 features at 256 px, 200 at 128 px, 32 at 64 px.
- ``keypoints``: :class:`KeypointHead`, one full-resolution conv layer and a spatial softmax that
  reads, per channel, *where* in the frame it responds: 2 coordinates per channel. A small target
  a pixel or two wide keeps its place (a strided head's last map is 2 x 2 at 64 px), and the
  head has no weight tied to a position, so it cannot memorise a scene by its layout.

Chosen by ``ModelConfig.readout`` (``train --set readout=keypoints``); :func:`make_conv_head`.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from causalnav.errors import ConfigError
from causalnav.models.keypoint_kernel import fused_keypoints, keypoints_eager

__all__ = ["CONV_LAYERS", "KEYPOINT_CHANNELS", "MIN_IMAGE_SIZE", "READOUTS", "ConvHead", "KeypointHead",
           "check_readout", "conv_output_shape", "make_conv_head"]

#: (filters, kernel, stride) of the four conv layers (paper, "Network Architectures").
CONV_LAYERS: tuple[tuple[int, int, int], ...] = ((16, 5, 3), (32, 3, 2), (64, 2, 2), (8, 2, 2))


#: The image encoders a model may use (``ModelConfig.readout``); the first is the paper's.
READOUTS: tuple[str, ...] = ("flatten", "keypoints")
#: Channels of :class:`KeypointHead` (each gives one (x, y) keypoint).
KEYPOINT_CHANNELS = 16


def check_readout(readout: object) -> str:
    """``readout`` if it is one of :data:`READOUTS`, else ``ConfigError`` naming them."""
    if readout not in READOUTS:
        raise ConfigError(f"unknown readout {readout!r}; choose one of {', '.join(READOUTS)}")
    return str(readout)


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


class KeypointHead(nn.Module):
    """One 3 x 3 conv (16 filters, stride 1, padded) with ReLU, then a spatial softmax per channel.

    ``(N, 3, H, W)`` in [0, 1] -> ``(N, 16, 2)``: for each channel the expected (x, y) of its
    softmax-normalised activation over the image, both in [-1, 1] (x left to right, y top to
    bottom). The softmax's sharpness is learnt (one temperature, starting at 10). The spatial
    softmax is the "deep spatial autoencoder" readout of Finn et al. (2016) and Levine et al.
    (2016); here it sits on the first layer, at full resolution, where a target a pixel wide is
    still resolved. ``feature_maps`` and ``convs`` serve VisualBackProp as :class:`ConvHead`'s do.

    The ReLU, softmax and sums run as one fused kernel with its own backward on float32 CPU
    tensors (:mod:`causalnav.models.keypoint_kernel`; the same results to float rounding, ~3x
    faster forward + backward), else, or with ``fused = False``, as PyTorch ops.
    """

    def __init__(self, image_size: int) -> None:
        super().__init__()
        conv_output_shape(image_size)  # the same smallest image as the paper's head
        self.image_size = image_size
        self.conv = nn.Conv2d(3, KEYPOINT_CHANNELS, 3, 1, 1)
        self.log_temperature = nn.Parameter(torch.tensor([math.log(10.0)]))
        self.convs = [self.conv]
        side = torch.linspace(-1.0, 1.0, image_size)
        self.register_buffer("grid", side, persistent=False)
        #: Use the fused kernel where it applies (a switch for benchmarks and tests; not saved).
        self.fused = True

    @property
    def num_features(self) -> int:
        """2 coordinates per channel: 32."""
        return 2 * KEYPOINT_CHANNELS

    def feature_maps(self, images: torch.Tensor) -> list[torch.Tensor]:
        """The one conv layer's ReLU output ``[(N, 16, H, W)]``."""
        return [torch.relu(self.conv(_fast_layout(images))).contiguous()]

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) -> (N, 16, 2) keypoints (x, y) in [-1, 1]."""
        z = self.conv(_fast_layout(images))
        h, w = z.shape[-2:]
        if (h, w) != (self.image_size, self.image_size):
            raise ConfigError(f"KeypointHead built for {self.image_size} px got a {h} x {w} image")
        if self.fused:
            return fused_keypoints(z, self.log_temperature, self.grid)
        return keypoints_eager(z, self.log_temperature, self.grid)


def make_conv_head(image_size: int, readout: str = "flatten") -> ConvHead | KeypointHead:
    """The image encoder ``readout`` names (one of :data:`READOUTS`) for ``image_size`` px."""
    return {"flatten": ConvHead, "keypoints": KeypointHead}[check_readout(readout)](image_size)
