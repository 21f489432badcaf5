"""``cnn`` cell: the memory-less baseline, dense 250/25/3 on the flattened conv features."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from causalnav.errors import ConfigError
from causalnav.models.registry import register_model
from causalnav.models.runner import Cell

__all__ = ["FeedForwardCell", "FeedForwardConfig"]


@dataclass(frozen=True)
class FeedForwardConfig:
    """Widths and dropouts of the paper's CNN baseline: 250 (0.5), 25 (0.3), 3."""

    hidden: tuple[int, ...] = (250, 25)
    dropout: tuple[float, ...] = (0.5, 0.3)
    outputs: int = 3

    def __post_init__(self) -> None:
        if len(self.hidden) != len(self.dropout):
            raise ConfigError(
                f"cnn hidden {self.hidden} and dropout {self.dropout} need the same length"
            )
        if any(h < 1 for h in self.hidden) or self.outputs < 1:
            raise ConfigError(f"cnn widths must be >= 1, got hidden={self.hidden}")
        if any(not 0.0 <= p < 1.0 for p in self.dropout):
            raise ConfigError(f"cnn dropouts must be in [0, 1), got {self.dropout}")


class FeedForwardCell(Cell):
    """No memory: state is ``(B, 0)``; ``dt`` is ignored. A sequence is one batched MLP call."""

    def __init__(self, config: FeedForwardConfig, in_features: int) -> None:
        super().__init__()
        self.input_size, self.output_size, self.state_size = in_features, config.outputs, 0
        layers: list[nn.Module] = []
        width = in_features
        for hidden, p in zip(config.hidden, config.dropout, strict=True):
            layers += [nn.Linear(width, hidden), nn.ReLU(), nn.Dropout(p)]
            width = hidden
        layers.append(nn.Linear(width, config.outputs))
        self.mlp = nn.Sequential(*layers)

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, F)`` -> ``(y (B, 3), h (B, 0))``."""
        return self.mlp(x), h

    def forward_sequence(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, T, F)`` -> ``(y (B, T, 3), h (B, 0))``."""
        return self.mlp(x), h


@register_model(
    "cnn",
    config=FeedForwardConfig,
    projected=False,
    description="feed-forward baseline: dense 250-25-3 on the conv features",
)
def build_cnn(config: FeedForwardConfig, in_features: int) -> Cell:
    return FeedForwardCell(config, in_features)
