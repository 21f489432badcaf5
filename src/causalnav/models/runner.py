"""Single-step cells and the one sequence runner that drives all of them.

Time unit: ``dt`` is the elapsed time per step in *control steps* (1.0 = one 50 ms step at
20 Hz). 1.0 is the default everywhere, which is also ncps' default elapsed time, so our LTC and
ncps' LTC agree step for step. Continuous-time cells (ncp, odernn, ctgru, cfc) use ``dt``;
discrete cells (lstm, cnn) ignore it.

State: every cell keeps its state in one tensor ``(B, state_size)`` (an LSTM's ``(h, c)`` is
concatenated), so the trainer and the flight loop can carry, detach and reset it uniformly.
"""

from __future__ import annotations

import torch
from torch import nn

from causalnav.errors import ConfigError

__all__ = ["Cell", "SequenceRunner", "as_step_dt", "as_time_dt"]


class Cell(nn.Module):
    """A single-step cell: ``(x_t (B, F), h (B, S), dt (B,)) -> (y_t (B, out), h' (B, S))``.

    Subclasses set ``input_size``, ``output_size`` and ``state_size`` and implement
    :meth:`forward`. A cell may override :meth:`forward_sequence` with a fused path for a whole
    sequence; it must give the same numbers as calling :meth:`forward` step by step.
    """

    input_size: int
    output_size: int
    state_size: int

    def initial_state(
        self, batch_size: int, device: torch.device | None = None, dtype: torch.dtype | None = None
    ) -> torch.Tensor:
        """Zeros ``(batch_size, state_size)``."""
        return torch.zeros(batch_size, self.state_size, device=device, dtype=dtype)

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:  # pragma: no cover - abstract
        raise NotImplementedError

    def forward_sequence(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, T, F), h (B, S), dt (B, T) -> (y (B, T, out), h_T (B, S))`` by stepping."""
        outputs = []
        for t in range(x.shape[1]):
            y, h = self(x[:, t], h, dt[:, t])
            outputs.append(y)
        return torch.stack(outputs, dim=1), h


def as_time_dt(
    dt: float | torch.Tensor | None, batch: int, steps: int, like: torch.Tensor
) -> torch.Tensor:
    """Normalise ``dt`` (None, a float, a 0-d or a ``(B, T)`` tensor) to ``(B, T)``."""
    if dt is None:
        dt = 1.0
    if isinstance(dt, (int, float)):
        if dt <= 0:
            raise ConfigError(f"dt must be > 0 control steps, got {dt}")
        return torch.full((batch, steps), float(dt), device=like.device, dtype=like.dtype)
    if not isinstance(dt, torch.Tensor):
        raise ConfigError(f"dt must be None, a float or a tensor of shape (B, T), got {type(dt).__name__}")
    if dt.dim() == 0:
        return dt.to(like).expand(batch, steps)
    if tuple(dt.shape) != (batch, steps):
        raise ConfigError(f"dt must have shape (B, T) = ({batch}, {steps}), got {tuple(dt.shape)}")
    return dt.to(like)


def as_step_dt(dt: float | torch.Tensor | None, batch: int, like: torch.Tensor) -> torch.Tensor:
    """Normalise ``dt`` (None, a float, a 0-d or ``(B,)`` tensor) to ``(B,)``."""
    if isinstance(dt, torch.Tensor) and dt.dim() == 1:
        if dt.shape[0] != batch:
            raise ConfigError(f"dt must have shape (B,) = ({batch},), got {tuple(dt.shape)}")
        return dt.to(like)
    return as_time_dt(dt, batch, 1, like)[:, 0]


class SequenceRunner(nn.Module):
    """Runs a :class:`Cell` batch-first over time, with timespans and state carry.

    The same object runs whole sequences in training (:meth:`forward`) and one step at a time in
    flight (:meth:`step`); both give the same numbers.
    """

    def __init__(self, cell: Cell) -> None:
        super().__init__()
        self.cell = cell

    def initial_state(
        self, batch_size: int, device: torch.device | None = None, dtype: torch.dtype | None = None
    ) -> torch.Tensor:
        """Zeros ``(batch_size, state_size)``."""
        return self.cell.initial_state(batch_size, device, dtype)

    def _state(self, h: torch.Tensor | None, x: torch.Tensor) -> torch.Tensor:
        batch = x.shape[0]
        if h is None:
            return self.cell.initial_state(batch, x.device, x.dtype)
        if not isinstance(h, torch.Tensor) or tuple(h.shape) != (batch, self.cell.state_size):
            got = tuple(h.shape) if isinstance(h, torch.Tensor) else type(h).__name__
            raise ConfigError(
                f"state must be a tensor of shape (B, state_size) = ({batch}, "
                f"{self.cell.state_size}), got {got}; pass None to start from zeros"
            )
        return h

    def forward(
        self,
        x: torch.Tensor,
        h: torch.Tensor | None = None,
        dt: float | torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, T, F)`` -> ``(y (B, T, out), h_T (B, S))``; ``dt`` in control steps."""
        if x.dim() != 3:
            raise ConfigError(f"sequence input must be (B, T, F), got shape {tuple(x.shape)}")
        h = self._state(h, x)
        dt_bt = as_time_dt(dt, x.shape[0], x.shape[1], x)
        return self.cell.forward_sequence(x, h, dt_bt)

    def step(
        self,
        x: torch.Tensor,
        h: torch.Tensor | None = None,
        dt: float | torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, F)`` -> ``(y (B, out), h' (B, S))``; ``dt`` in control steps."""
        if x.dim() != 2:
            raise ConfigError(f"step input must be (B, F), got shape {tuple(x.shape)}")
        h = self._state(h, x)
        return self.cell(x, h, as_step_dt(dt, x.shape[0], x))
