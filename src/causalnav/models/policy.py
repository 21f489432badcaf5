"""``Policy``: image encoder + (dropout, linear projection) + one registered cell, run by the runner.

The encoder is the paper's conv head or the keypoint head (``ModelConfig.readout``).

Images are ``float`` in ``[0, 1]``, channels first. Directions are the cell's raw 3-vectors in
the drone's heading frame (not normalised: the cosine loss and the flight loop normalise them).
``dt`` is in control steps (1.0 = 50 ms), see :mod:`causalnav.models.runner`.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from causalnav.errors import ConfigError
from causalnav.models.config import ModelConfig
from causalnav.models.conv_head import make_conv_head
from causalnav.models.registry import get_model_spec
from causalnav.models.runner import SequenceRunner

__all__ = ["Policy", "build_model"]


class Policy(nn.Module):
    """An image-to-direction policy built from a :class:`ModelConfig`."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        spec = get_model_spec(config.name)
        self.conv = make_conv_head(config.image_size, config.readout)
        if spec.projected:
            self.features: nn.Module = nn.Sequential(
                nn.Flatten(),
                nn.Dropout(config.feature_dropout),
                nn.Linear(self.conv.num_features, config.feature_dim),
            )
            in_features = config.feature_dim
        else:
            self.features = nn.Flatten()
            in_features = self.conv.num_features
        self.runner = SequenceRunner(spec.build(config.cell, in_features))

    @property
    def cell(self) -> nn.Module:
        """The model's single-step cell (everything after the conv head and the projection)."""
        return self.runner.cell

    @property
    def state_size(self) -> int:
        """Width of the state tensor ``(B, state_size)`` (0 for the memory-less ``cnn``)."""
        return self.runner.cell.state_size

    def initial_state(
        self, batch_size: int, device: torch.device | None = None, dtype: torch.dtype | None = None
    ) -> torch.Tensor:
        """Zeros ``(batch_size, state_size)`` on the policy's device/dtype unless given."""
        p = next(self.parameters())
        return self.runner.initial_state(batch_size, device or p.device, dtype or p.dtype)

    def _check_images(self, images: torch.Tensor, rank: int, layout: str) -> None:
        if not isinstance(images, torch.Tensor) or images.dim() != rank:
            got = tuple(images.shape) if isinstance(images, torch.Tensor) else type(images).__name__
            raise ConfigError(f"images must be a {rank}-D tensor {layout}, got {got}")
        c, h, w = images.shape[-3:]
        size = self.config.image_size
        if (c, h, w) != (3, size, size):
            raise ConfigError(
                f"this {self.config.name!r} policy was built for (3, {size}, {size}) images, "
                f"got (C, H, W) = ({c}, {h}, {w}); resize the images or build the model with "
                f"image_size={h}"
            )
        if not images.is_floating_point():
            raise ConfigError(f"images must be float in [0, 1], got dtype {images.dtype}")

    def encode(self, images: torch.Tensor) -> torch.Tensor:
        """Frame-wise features: ``(N, 3, H, W)`` -> ``(N, F)`` (F = feature_dim, or conv size)."""
        return self.features(self.conv(images))

    def forward(
        self,
        images: torch.Tensor,
        state: torch.Tensor | None = None,
        dt: float | torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``images (B, T, 3, H, W)`` in [0, 1] -> ``(directions (B, T, 3), state (B, S))``.

        ``state`` None starts from zeros; ``dt`` None/float/``(B, T)`` in control steps.
        """
        self._check_images(images, 5, "(B, T, 3, H, W)")
        b, t = images.shape[:2]
        feats = self.encode(images.reshape(b * t, *images.shape[2:])).reshape(b, t, -1)
        return self.runner(feats, state, dt)

    def step(
        self,
        image: torch.Tensor,
        state: torch.Tensor | None = None,
        dt: float | torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One control step: ``image (B, 3, H, W)`` -> ``(direction (B, 3), state (B, S))``."""
        self._check_images(image, 4, "(B, 3, H, W)")
        return self.runner.step(self.encode(image), state, dt)

    def apply_constraints(self) -> None:
        """Project the weights back into their allowed range after an optimiser step (cells
        with explicit constraints define ``apply_weight_constraints``; the others need none)."""
        for module in self.modules():
            if module is not self and hasattr(module, "apply_weight_constraints"):
                module.apply_weight_constraints()

    def num_parameters(self) -> dict[str, int]:
        """Trainable parameter counts: conv head, projection, cell, total."""

        def count(m: nn.Module) -> int:
            return sum(p.numel() for p in m.parameters() if p.requires_grad)

        parts = {"conv": count(self.conv), "features": count(self.features), "cell": count(self.cell)}
        parts["total"] = sum(parts.values())
        return parts


def build_model(name: str, image_size: int = 128, **overrides: Any) -> Policy:
    """Build a registered model; ``overrides`` set ModelConfig fields or the cell's settings.

    Example: ``build_model("odernn", 64, solver="rk4")``. Unknown names/keys raise ConfigError.
    """
    return Policy(ModelConfig.create(name, image_size, **overrides))
