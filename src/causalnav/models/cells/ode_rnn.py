"""``odernn`` cell: a continuous-time RNN ``dh/dt = s * tanh(W x + U h + b) - h``, then linear.

Each control step integrates the ODE over ``dt`` (control steps) with the input held, by
``torchdiffeq.odeint``: adaptive Dormand-Prince (``dopri5``, the paper's solver) by default, or
a fixed-step solver (``rk4``, ``midpoint``, ``euler``) with ``unfolds`` steps per control step.
Per-sample ``dt`` is handled by integrating over normalised time ``tau in [0, 1]`` with the
field scaled by ``dt``. The adaptive solver picks one step size for the whole batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torchdiffeq import odeint

from causalnav.errors import ConfigError
from causalnav.models.registry import register_model
from causalnav.models.runner import Cell

__all__ = ["SOLVERS", "CTRNNCell", "ODERNNConfig"]

#: Allowed ``solver`` values: adaptive first, then the fixed-step ones.
SOLVERS = ("dopri5", "bosh3", "rk4", "midpoint", "euler")
_ADAPTIVE = ("dopri5", "bosh3")


@dataclass(frozen=True)
class ODERNNConfig:
    """``units`` (paper: 32); ``solver`` (one of :data:`SOLVERS`); ``rtol``/``atol`` of the
    adaptive solvers; ``unfolds``: steps per control step of the fixed-step solvers."""

    units: int = 32
    solver: str = "dopri5"
    rtol: float = 1e-3
    atol: float = 1e-4
    unfolds: int = 4
    outputs: int = 3

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ConfigError(f"odernn solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.units < 1 or self.outputs < 1 or self.unfolds < 1:
            raise ConfigError(
                f"odernn units, outputs and unfolds must be >= 1, got {self.units}, "
                f"{self.outputs}, {self.unfolds}"
            )
        if not (self.rtol > 0 and self.atol > 0):
            raise ConfigError(f"odernn rtol and atol must be > 0, got {self.rtol}, {self.atol}")


class CTRNNCell(Cell):
    """State ``(B, units)``; output ``(B, 3)`` by a linear readout of the state."""

    def __init__(self, config: ODERNNConfig, in_features: int) -> None:
        super().__init__()
        self.config = config
        self.input_size, self.state_size, self.output_size = in_features, config.units, config.outputs
        self.input = nn.Linear(in_features, config.units)
        self.recurrent = nn.Linear(config.units, config.units, bias=False)
        self.scale = nn.Parameter(torch.ones(config.units))
        self.readout = nn.Linear(config.units, config.outputs)

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, F), h (B, units), dt (B,)`` -> ``(y (B, 3), h' (B, units))``."""
        c = self.config
        drive, scale_t = self.input(x), dt.unsqueeze(-1)

        def field(tau: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
            # dh/dtau = dt * (s * tanh(W x + b + U h) - h), input held over the step
            return scale_t * (self.scale * torch.tanh(drive + self.recurrent(state)) - state)

        span = torch.tensor([0.0, 1.0], dtype=h.dtype, device=h.device)
        if c.solver in _ADAPTIVE:
            path = odeint(field, h, span, method=c.solver, rtol=c.rtol, atol=c.atol)
        else:
            path = odeint(field, h, span, method=c.solver, options={"step_size": 1.0 / c.unfolds})
        h = path[-1]
        return self.readout(h), h


@register_model("odernn", config=ODERNNConfig, description="CT-RNN, 32 units, dopri5 per step")
def build_odernn(config: ODERNNConfig, in_features: int) -> Cell:
    return CTRNNCell(config, in_features)
