"""``cfc`` cell: ncps' closed-form continuous-time cell (beyond the paper), then linear to 3."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from ncps.torch import CfCCell
from torch import nn

from causalnav.errors import ConfigError
from causalnav.models.registry import register_model
from causalnav.models.runner import Cell

__all__ = ["CfCConfig", "CfCReadoutCell"]


@dataclass(frozen=True)
class CfCConfig:
    """``units`` CfC neurons, ncps' backbone (``backbone_units`` x ``backbone_layers``)."""

    units: int = 32
    mode: str = "default"
    backbone_units: int = 128
    backbone_layers: int = 1
    backbone_dropout: float = 0.0
    outputs: int = 3

    def __post_init__(self) -> None:
        if self.units < 1 or self.outputs < 1 or self.backbone_units < 1 or self.backbone_layers < 0:
            raise ConfigError(
                f"cfc sizes must be positive, got units={self.units}, "
                f"backbone_units={self.backbone_units}, backbone_layers={self.backbone_layers}"
            )
        if self.mode not in ("default", "pure", "no_gate"):
            raise ConfigError(f"cfc mode must be default, pure or no_gate, got {self.mode!r}")
        if not 0.0 <= self.backbone_dropout < 1.0:
            raise ConfigError(f"cfc backbone_dropout must be in [0, 1), got {self.backbone_dropout}")


class CfCReadoutCell(Cell):
    """State ``(B, units)``; ``dt`` (control steps) is the CfC's elapsed time."""

    def __init__(self, config: CfCConfig, in_features: int) -> None:
        super().__init__()
        self.cfc = CfCCell(
            in_features,
            config.units,
            mode=config.mode,
            backbone_units=config.backbone_units,
            backbone_layers=config.backbone_layers,
            backbone_dropout=config.backbone_dropout,
        )
        self.readout = nn.Linear(config.units, config.outputs)
        self.input_size, self.state_size, self.output_size = in_features, config.units, config.outputs

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, F), h (B, units), dt (B,)`` -> ``(y (B, 3), h' (B, units))``."""
        h, _ = self.cfc(x, h, dt.unsqueeze(-1))
        return self.readout(h), h


@register_model("cfc", config=CfCConfig, description="CfC, 32 units + linear to 3 (beyond the paper)")
def build_cfc(config: CfCConfig, in_features: int) -> Cell:
    return CfCReadoutCell(config, in_features)
