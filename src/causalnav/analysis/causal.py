"""Causal coefficients of the paper's Proposition 1 for a continuous-time cell.

A cell with a vector field ``dx/dt = F(x, I)`` (x: neuron state ``(N,)``, I: the cell's input
``(F,)``, i.e. the projected image features; time in control steps, 1.0 = 50 ms) is expanded to
second order around an operating point ``(x0, I0)`` as the bilinear dynamic causal model
(Friston et al. 2003) of the paper's Eq. (dcm)::

    dx/dt ~ F(x0, I0) + (A + sum_k dI_k B[:, :, k]) dx + C dI,    dx = x - x0, dI = I - I0

    A[i, j]    = dF_i / dx_j            (N, N)     internal coupling
    B[i, j, k] = d2F_i / dx_j dI_k      (N, N, F)  how input k changes the coupling j -> i
    C[i, k]    = dF_i / dI_k            (N, F)     external (input) drive

All three are taken at the same point, by automatic differentiation in float64
(``torch.func``); the default point ``x0 = 0, I0 = 0`` is the paper's ``A`` at ``I = 0`` and
``C`` at ``x = 0``. Units: 1/control step (A, B per unit input), state units per control step
per unit input (C).

Cells that qualify (:data:`CAUSAL_MODELS`): ``ncp`` (our LTC, ncps' conductance form, through
:meth:`LTCCell.ode_rhs`) and ``odernn`` (``dh/dt = s * tanh(W I + b + U h) - h``, computed
here from the cell's parameters), plus :class:`TanhLTC`, the paper's tanh form of the LTC,
whose closed form (:meth:`TanhLTC.closed_form`) checks the autograd path. Not qualifying:
``lstm`` and ``cnn`` are discrete-time; ``ctgru``'s traces jump at every step and only decay
(input-free) in between; ``cfc`` and ``wired-cfc`` are closed-form solutions in time, with no
vector field to differentiate.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from torch import nn

from causalnav.analysis.causal_plot import plot_causal
from causalnav.errors import ConfigError, DataError
from causalnav.models import Policy
from causalnav.models.cells.ltc import LTCCell
from causalnav.models.cells.ode_rnn import CTRNNCell

__all__ = [
    "CAUSAL_MODELS",
    "CausalCoefficients",
    "TanhLTC",
    "VectorField",
    "causal_coefficients",
    "operating_point",
    "plot_causal",
    "register_vector_field",
    "vector_field",
]

#: Registered model names whose cell has a continuous-time vector field.
CAUSAL_MODELS: tuple[str, ...] = ("ncp", "odernn")

#: Plot/ordering rank of the NCP layers (ncps numbers neurons motor, command, inter).
LAYER_ORDER: tuple[str, ...] = ("sensory", "inter", "command", "motor")


@dataclass(frozen=True, eq=False)
class CausalCoefficients:
    """The DCM matrices of one cell at one operating point (see the module docstring).

    Attributes:
        A: ``(N, N)``, ``A[i, j] = dF_i/dx_j``.
        B: ``(N, N, F)``, ``B[i, j, k] = d2F_i/(dx_j dI_k)`` (target, source neuron, input).
        C: ``(N, F)``, ``C[i, k] = dF_i/dI_k``.
        drift: ``(N,)``, ``F(x0, I0)``.
        x0: ``(N,)`` and i0: ``(F,)``: the operating point.
        model: the model name (``ncp``, ``odernn``) or the cell kind (``tanh-ltc``).
        neuron_layers: ``N`` labels, ``inter``/``command``/``motor`` on an NCP wiring, else
            ``hidden``.
        input_layer: label of the inputs (``sensory`` on an NCP wiring, else ``input``).
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    drift: NDArray[np.float64]
    x0: NDArray[np.float64]
    i0: NDArray[np.float64]
    model: str
    neuron_layers: tuple[str, ...]
    input_layer: str = "input"

    @property
    def state_size(self) -> int:
        """N, the number of neurons."""
        return self.A.shape[0]

    @property
    def input_size(self) -> int:
        """F, the number of inputs."""
        return self.C.shape[1]

    def layer_order(self) -> tuple[NDArray[np.int64], list[tuple[str, int, int]]]:
        """Neuron permutation sorted by layer (inter, command, motor, others), stable, and the
        ``(label, start, stop)`` span of each layer in that order."""
        labels = list(self.neuron_layers)
        rank = {name: r for r, name in enumerate(LAYER_ORDER)}
        order = np.array(
            sorted(range(len(labels)), key=lambda i: (rank.get(labels[i], len(rank)), i)),
            dtype=np.int64,
        )
        spans: list[tuple[str, int, int]] = []
        for pos, i in enumerate(order):
            if spans and spans[-1][0] == labels[i]:
                spans[-1] = (labels[i], spans[-1][1], pos + 1)
            else:
                spans.append((labels[i], pos, pos + 1))
        return order, spans

    def save_npz(self, path: str | Path) -> Path:
        """Write every field to ``path`` (``.npz``, no pickles); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(
            path,
            A=self.A, B=self.B, C=self.C, drift=self.drift, x0=self.x0, i0=self.i0,
            model=np.array(self.model), neuron_layers=np.array(self.neuron_layers, dtype=str),
            input_layer=np.array(self.input_layer),
        )  # fmt: skip
        return path

    @classmethod
    def load_npz(cls, path: str | Path) -> CausalCoefficients:
        """Read what :meth:`save_npz` wrote; DataError if a field is missing."""
        with np.load(Path(path), allow_pickle=False) as data:
            missing = sorted(
                {"A", "B", "C", "drift", "x0", "i0", "model", "neuron_layers", "input_layer"}
                - set(data.files)
            )
            if missing:
                raise DataError(f"{path} is not a causal-coefficients file: no {missing}")
            return cls(
                A=data["A"], B=data["B"], C=data["C"], drift=data["drift"], x0=data["x0"],
                i0=data["i0"], model=str(data["model"]),
                neuron_layers=tuple(str(s) for s in data["neuron_layers"]),
                input_layer=str(data["input_layer"]),
            )  # fmt: skip


# -- vector fields ----------------------------------------------------------------------------
@dataclass(frozen=True)
class VectorField:
    """``rhs(x (N,), I (F,)) -> dx/dt (N,)`` (float64, per control step) and its labels."""

    rhs: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
    state_size: int
    input_size: int
    kind: str
    neuron_layers: tuple[str, ...]
    input_layer: str


_FIELDS: dict[type, Callable[[Any], VectorField]] = {}


def register_vector_field(
    cell_type: type,
) -> Callable[[Callable[[Any], VectorField]], Callable[[Any], VectorField]]:
    """Decorator: ``build(cell) -> VectorField`` for cells of ``cell_type`` (and subclasses).

    ``build`` receives a float64 CPU copy of the cell in eval mode, whose parameters do not
    require grad; the caller's cell is not touched.
    """

    def decorate(build: Callable[[Any], VectorField]) -> Callable[[Any], VectorField]:
        _FIELDS[cell_type] = build
        return build

    return decorate


def _labels(cell: nn.Module, n: int) -> tuple[tuple[str, ...], str]:
    wiring = getattr(cell, "wiring", None)
    if wiring is None:
        return ("hidden",) * n, "input"
    return tuple(str(wiring.get_type_of_neuron(i)) for i in range(n)), "sensory"


@register_vector_field(LTCCell)
def _ltc_field(cell: LTCCell) -> VectorField:
    def rhs(x: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
        return cell.ode_rhs(inputs.unsqueeze(0), x.unsqueeze(0)).squeeze(0)  # inputs first

    layers, input_layer = _labels(cell, cell.state_size)
    return VectorField(rhs, cell.state_size, cell.input_size, "ltc", layers, input_layer)


@register_vector_field(CTRNNCell)
def _ctrnn_field(cell: CTRNNCell) -> VectorField:
    # The field CTRNNCell.forward integrates over one control step (input held).
    def rhs(x: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
        return cell.scale * torch.tanh(cell.input(inputs) + cell.recurrent(x)) - x

    layers, input_layer = _labels(cell, cell.state_size)
    return VectorField(rhs, cell.state_size, cell.input_size, "ctrnn", layers, input_layer)


def _cell_of(policy_or_cell: Policy | nn.Module) -> tuple[nn.Module, str | None]:
    if isinstance(policy_or_cell, Policy):
        return policy_or_cell.cell, policy_or_cell.config.name
    if isinstance(policy_or_cell, nn.Module):
        return policy_or_cell, None
    raise ConfigError(
        f"causal coefficients need a Policy or a cell module, got {type(policy_or_cell).__name__}"
    )


def vector_field(policy_or_cell: Policy | nn.Module) -> VectorField:
    """The float64 vector field of a policy's (or a bare) cell; ConfigError if it has none."""
    cell, name = _cell_of(policy_or_cell)
    build = next((_FIELDS[t] for t in type(cell).__mro__ if t in _FIELDS), None)
    if build is None:
        what = f"model {name!r}" if name else f"cell {type(cell).__name__}"
        raise ConfigError(
            f"{what} has no continuous-time right-hand side dx/dt = F(x, I); causal "
            f"coefficients are defined for the models {', '.join(CAUSAL_MODELS)} (and a "
            "TanhLTC cell). lstm and cnn are discrete-time, ctgru's traces jump at each step, "
            "cfc and wired-cfc are closed-form solutions without a vector field"
        )
    local = copy.deepcopy(cell).to(device="cpu", dtype=torch.float64).eval()
    for p in local.parameters():
        p.requires_grad_(False)
    field = build(local)
    if name is not None:
        field = VectorField(field.rhs, field.state_size, field.input_size, name,
                            field.neuron_layers, field.input_layer)  # fmt: skip
    return field


def _point(value: ArrayLike | torch.Tensor | None, size: int, what: str) -> torch.Tensor:
    if value is None:
        return torch.zeros(size, dtype=torch.float64)
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (size,):
        raise ConfigError(f"operating point {what} must have shape ({size},), got {arr.shape}")
    return torch.from_numpy(arr.copy())


def causal_coefficients(
    policy_or_cell: Policy | nn.Module,
    at: tuple[ArrayLike | torch.Tensor | None, ArrayLike | torch.Tensor | None] | None = None,
) -> CausalCoefficients:
    """A, B, C (and the drift) of the cell's vector field at ``at = (x0, I0)``.

    ``at`` None, or either entry None, means zeros (the paper's expansion point); ``x0`` has
    shape ``(N,)``, ``I0`` ``(F,)`` (see :func:`operating_point` for one taken from frames).
    Exact derivatives by ``torch.func`` (reverse mode; reverse over reverse for B)
    in float64 on the CPU. A model without a vector field raises ConfigError naming the
    models that have one.
    """
    from torch.func import jacrev

    field = vector_field(policy_or_cell)
    x0_in, i0_in = (None, None) if at is None else at
    x0 = _point(x0_in, field.state_size, "x0")
    i0 = _point(i0_in, field.input_size, "I0")
    with torch.no_grad():
        drift = field.rhs(x0, i0)
    a = jacrev(field.rhs, argnums=0)(x0, i0)
    c = jacrev(field.rhs, argnums=1)(x0, i0)
    b = jacrev(jacrev(field.rhs, argnums=0), argnums=1)(x0, i0)
    return CausalCoefficients(
        A=a.detach().numpy(), B=b.detach().numpy(), C=c.detach().numpy(),
        drift=drift.numpy(), x0=x0.numpy(), i0=i0.numpy(), model=field.kind,
        neuron_layers=field.neuron_layers, input_layer=field.input_layer,
    )  # fmt: skip


def operating_point(
    policy: Policy, images: Any, state: torch.Tensor | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(x0 (N,), I0 (F,))`` from frames: the mean cell input ``policy.encode(frames)`` and the
    mean state after one :meth:`Policy.step` from ``state`` (zeros if None). Frames as in
    :func:`causalnav.analysis.saliency.as_image_batch`; dropout off."""
    from causalnav.analysis.saliency import _eval_mode, as_image_batch

    frames = as_image_batch(policy, images)
    with _eval_mode(policy), torch.no_grad():
        inputs = policy.encode(frames)
        _, after = policy.step(frames, state)
    return (
        after.mean(dim=0).to(torch.float64).cpu().numpy(),
        inputs.mean(dim=0).to(torch.float64).cpu().numpy(),
    )


# -- the paper's tanh LTC ---------------------------------------------------------------------
class TanhLTC(nn.Module):
    """The LTC of the paper's Eq. (ltc_1) with ``f = tanh(W_r x + W I + b)``::

        dx/dt = -(1/tau + f) * x + f * A

    Parameters ``tau (N,)`` (> 0, kept as given), ``A (N,)``, ``W_r (N, N)``, ``W (N, F)``,
    ``b (N,)``; drawn from ``generator`` (or the global torch RNG).
    """

    def __init__(
        self, state_size: int, input_size: int, generator: torch.Generator | None = None
    ) -> None:
        super().__init__()
        if state_size < 1 or input_size < 1:
            raise ConfigError(f"TanhLTC sizes must be >= 1, got {state_size}, {input_size}")
        n, f, g = state_size, input_size, generator
        self.state_size, self.input_size = n, f
        self.tau = nn.Parameter(torch.rand(n, generator=g) * 1.5 + 0.5)
        self.A = nn.Parameter(torch.rand(n, generator=g) * 2.0 - 1.0)
        self.W_r = nn.Parameter(torch.randn(n, n, generator=g) / n**0.5)
        self.W = nn.Parameter(torch.randn(n, f, generator=g) / f**0.5)
        self.b = nn.Parameter(torch.randn(n, generator=g) * 0.5)

    def ode_rhs(self, inputs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """``dx/dt (B, N)`` at inputs ``(B, F)`` and state ``(B, N)`` (LTCCell's argument order)."""
        f = torch.tanh(state @ self.W_r.T + inputs @ self.W.T + self.b)
        return -(1.0 / self.tau + f) * state + f * self.A

    def closed_form(
        self,
        at: tuple[ArrayLike | torch.Tensor | None, ArrayLike | torch.Tensor | None] | None = None,
    ) -> CausalCoefficients:
        """Proposition 1's A, B, C in closed form (float64), at ``at = (x0, I0)`` as in
        :func:`causal_coefficients`. With ``f = tanh(z)``, ``z = W_r x0 + W I0 + b``,
        ``g = 1 - f^2``, ``d = A - x0``::

            A[i, j]    = -(1/tau_i + f_i) delta_ij + g_i d_i W_r[i, j]
            C[i, k]    = g_i d_i W[i, k]
            B[i, j, k] = -g_i W[i, k] (delta_ij + 2 f_i d_i W_r[i, j])

        (the paper's ``W (f^2 - 1) [2 W_r f (A - x) + 1]`` written out index by index).
        """
        x0_in, i0_in = (None, None) if at is None else at
        x0 = _point(x0_in, self.state_size, "x0")
        i0 = _point(i0_in, self.input_size, "I0")
        with torch.no_grad():
            tau, amp, w_r, w, b = (p.detach().cpu().to(torch.float64) for p in
                                   (self.tau, self.A, self.W_r, self.W, self.b))  # fmt: skip
            f = torch.tanh(w_r @ x0 + w @ i0 + b)
            g, d = 1.0 - f * f, amp - x0
            eye = torch.eye(self.state_size, dtype=torch.float64)
            a = -torch.diag(1.0 / tau + f) + (g * d)[:, None] * w_r
            c = (g * d)[:, None] * w
            coupling = eye + 2.0 * (f * d)[:, None] * w_r  # (N, N)
            bb = -(g[:, None, None] * coupling[:, :, None] * w[:, None, :])
            drift = -(1.0 / tau + f) * x0 + f * amp
        return CausalCoefficients(
            A=a.numpy(), B=bb.numpy(), C=c.numpy(), drift=drift.numpy(), x0=x0.numpy(),
            i0=i0.numpy(), model="tanh-ltc", neuron_layers=("hidden",) * self.state_size,
        )  # fmt: skip


@register_vector_field(TanhLTC)
def _tanh_ltc_field(cell: TanhLTC) -> VectorField:
    def rhs(x: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
        return cell.ode_rhs(inputs.unsqueeze(0), x.unsqueeze(0)).squeeze(0)

    return VectorField(rhs, cell.state_size, cell.input_size, "tanh-ltc",
                       ("hidden",) * cell.state_size, "input")  # fmt: skip
