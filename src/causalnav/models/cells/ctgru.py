"""``ctgru`` cell: the continuous-time GRU of Mozer, Kazakov & Lindsey (2017), then linear.

Each unit ``i`` keeps traces ``h[i, k]`` at ``M`` time scales ``tau_k = 10**(k/2)`` (1,
sqrt(10), 10, ... in control steps). With ``h_i = sum_k h[i, k]`` and inputs ``x``::

    r[i, :] = softmax_k(-(W_r [x, h] - ln tau_k)^2)      # retrieval scales
    q_i     = tanh(W_q [x, sum_k r[i, k] h[i, k]])         # event value
    s[i, :] = softmax_k(-(W_s [x, h] - ln tau_k)^2)      # storage scales
    h[i, k] <- ((1 - s[i, k]) h[i, k] + s[i, k] q_i) * exp(-dt / tau_k)

The output is a linear readout of ``h_i`` (``(B, units)``); the state is ``h`` flattened to
``(B, units * M)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from causalnav.errors import ConfigError
from causalnav.models.registry import register_model
from causalnav.models.runner import Cell

__all__ = ["CTGRUCell", "CTGRUConfig"]


@dataclass(frozen=True)
class CTGRUConfig:
    """``units`` (paper: 32) and ``time_scales`` M (paper: 8, tau = 10**(k/2))."""

    units: int = 32
    time_scales: int = 8
    outputs: int = 3

    def __post_init__(self) -> None:
        if self.units < 1 or self.time_scales < 1 or self.outputs < 1:
            raise ConfigError(
                f"ctgru units, time_scales and outputs must be >= 1, got {self.units}, "
                f"{self.time_scales}, {self.outputs}"
            )


class CTGRUCell(Cell):
    """State ``(B, units * M)``; ``dt`` in control steps decays the traces."""

    def __init__(self, config: CTGRUConfig, in_features: int) -> None:
        super().__init__()
        u, m = config.units, config.time_scales
        self.units, self.scales = u, m
        self.input_size, self.state_size, self.output_size = in_features, u * m, config.outputs
        tau = torch.tensor([10.0 ** (k / 2) for k in range(m)])
        self.register_buffer("tau", tau)
        self.register_buffer("ln_tau", torch.log(tau))
        self.retrieve = nn.Linear(in_features + u, u * m)
        self.store = nn.Linear(in_features + u, u * m)
        self.event = nn.Linear(in_features + u, u)
        self.readout = nn.Linear(u, config.outputs)

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, F), h (B, units*M), dt (B,)`` -> ``(y (B, 3), h' (B, units*M))``."""
        b = x.shape[0]
        traces = h.view(b, self.units, self.scales)
        total = traces.sum(-1)
        fused = torch.cat([x, total], dim=1)
        ln_r = self.retrieve(fused).view(b, self.units, self.scales)
        r = torch.softmax(-((ln_r - self.ln_tau) ** 2), dim=-1)
        q = torch.tanh(self.event(torch.cat([x, (r * traces).sum(-1)], dim=1))).unsqueeze(-1)
        ln_s = self.store(fused).view(b, self.units, self.scales)
        s = torch.softmax(-((ln_s - self.ln_tau) ** 2), dim=-1)
        decay = torch.exp(-dt.view(b, 1, 1) / self.tau)
        traces = ((1.0 - s) * traces + s * q) * decay
        return self.readout(traces.sum(-1)), traces.reshape(b, -1)


@register_model("ctgru", config=CTGRUConfig, description="CT-GRU, 32 units, 8 time scales")
def build_ctgru(config: CTGRUConfig, in_features: int) -> Cell:
    return CTGRUCell(config, in_features)
