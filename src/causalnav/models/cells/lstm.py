"""``lstm`` cell: 32 LSTM units then a linear map to 3 (discrete time: ``dt`` is ignored)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from causalnav.errors import ConfigError
from causalnav.models.registry import register_model
from causalnav.models.runner import Cell

__all__ = ["LSTMConfig", "LSTMReadoutCell"]


@dataclass(frozen=True)
class LSTMConfig:
    """``units``: LSTM width (paper: 32); ``outputs``: direction size (3)."""

    units: int = 32
    outputs: int = 3

    def __post_init__(self) -> None:
        for key in ("units", "outputs"):
            if getattr(self, key) < 1:
                raise ConfigError(f"lstm {key} must be >= 1, got {getattr(self, key)}")


class LSTMReadoutCell(Cell):
    """State ``(B, 2*units)`` = ``[h, c]``. A sequence runs through fused ``nn.LSTM``; a step
    runs the same ``nn.LSTM`` on a length-1 sequence, so both paths share the weights."""

    def __init__(self, config: LSTMConfig, in_features: int) -> None:
        super().__init__()
        self.input_size, self.output_size = in_features, config.outputs
        self.units = config.units
        self.state_size = 2 * config.units
        self.lstm = nn.LSTM(in_features, config.units, batch_first=True)
        self.readout = nn.Linear(config.units, config.outputs)

    def forward_sequence(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, T, F)`` -> ``(y (B, T, 3), [h_T, c_T] (B, 2*units))``; ``dt`` unused."""
        h0, c0 = h.split(self.units, dim=1)
        seq, (hn, cn) = self.lstm(x, (h0.unsqueeze(0).contiguous(), c0.unsqueeze(0).contiguous()))
        return self.readout(seq), torch.cat([hn[0], cn[0]], dim=1)

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, F)`` -> ``(y (B, 3), h' (B, 2*units))``."""
        y, h = self.forward_sequence(x.unsqueeze(1), h, dt.unsqueeze(1))
        return y[:, 0], h


@register_model("lstm", config=LSTMConfig, description="LSTM, 32 units + linear to 3")
def build_lstm(config: LSTMConfig, in_features: int) -> Cell:
    return LSTMReadoutCell(config, in_features)
