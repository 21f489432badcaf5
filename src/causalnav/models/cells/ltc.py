"""Our LTC cell: ncps' ``LTCCell`` equations and parameters, with a fused fast path.

Same parameter names, shapes and initial ranges as ``ncps.torch.LTCCell`` (``gleak, vleak, cm,
sigma, mu, w, erev, sensory_*, input_w/b, output_w/b`` and the two sparsity masks), so
:meth:`LTCCell.load_ncps_state` copies an ncps LTC's weights and both give the same outputs and
gradients. What makes it fast:

- softplus / masking of the weights once per forward, not once per unfold;
- the sensory synapse term (it depends only on the inputs) for all ``T`` steps at once, and only
  over the wiring's sensory synapses;
- the recurrent unfolds in one C++ kernel over the wiring's synapses, with a hand-written
  backward over the whole sequence (:mod:`causalnav.models.cells.ltc_kernel`).

Time: ``dt`` is the elapsed time per step (control steps, ncps' default 1.0); each step runs
``ode_unfolds`` semi-implicit Euler sub-steps of ``dt / ode_unfolds``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from causalnav.errors import ConfigError
from causalnav.models.cells.ltc_kernel import LTCWeights, LTCWiring, ltc_recurrence
from causalnav.models.runner import Cell

__all__ = ["BACKENDS", "LTCCell"]

#: ``auto``: the C++ kernel when a compiler is available, else PyTorch ops; ``kernel``/``torch``
#: force one (see :func:`causalnav.models.cells.ltc_kernel.ltc_recurrence`).
BACKENDS = ("auto", "kernel", "torch")

_INIT_RANGES = {
    "gleak": (0.001, 1.0),
    "vleak": (-0.2, 0.2),
    "cm": (0.4, 0.6),
    "w": (0.001, 1.0),
    "sigma": (3.0, 8.0),
    "mu": (0.3, 0.8),
    "sensory_w": (0.001, 1.0),
    "sensory_sigma": (3.0, 8.0),
    "sensory_mu": (0.3, 0.8),
}
_PARAM_NAMES = (
    "gleak", "vleak", "cm", "sigma", "mu", "w", "erev",
    "sensory_sigma", "sensory_mu", "sensory_w", "sensory_erev",
    "input_w", "input_b", "output_w", "output_b",
)  # fmt: skip


class LTCCell(Cell):
    """Liquid time-constant neurons on an ncps wiring.

    Args:
        wiring: an ``ncps.wirings.Wiring`` (built here for ``in_features`` inputs).
        in_features: input width F.
        ode_unfolds: solver sub-steps per time step (ncps: 6).
        epsilon: added to the denominator (ncps: 1e-8).
        implicit_param_constraints: softplus on w, sensory_w, cm, gleak (ncps ``LTC``'s
            default, True); with False the raw values are used and
            :meth:`apply_weight_constraints` clips them after each optimiser step.
        backend: one of :data:`BACKENDS`.

    Shapes: x ``(B, F)``, state ``(B, N)`` (N = wiring.units), output ``(B, motor)``: the first
    ``motor`` neurons after the affine output mapping.
    """

    def __init__(
        self,
        wiring: Any,
        in_features: int,
        ode_unfolds: int = 6,
        epsilon: float = 1e-8,
        implicit_param_constraints: bool = True,
        backend: str = "auto",
    ) -> None:
        super().__init__()
        if backend not in BACKENDS:
            raise ConfigError(f"LTC backend must be one of {BACKENDS}, got {backend!r}")
        if ode_unfolds < 1:
            raise ConfigError(f"ode_unfolds must be >= 1, got {ode_unfolds}")
        wiring.build(in_features)
        self.wiring = wiring
        self.input_size = in_features
        self.state_size = wiring.units
        self.output_size = wiring.output_dim
        self.ode_unfolds = ode_unfolds
        self.epsilon = epsilon
        self.implicit_param_constraints = implicit_param_constraints
        self.backend = backend
        n, f = wiring.units, in_features
        shapes = {
            "gleak": (n,), "vleak": (n,), "cm": (n,), "sigma": (n, n), "mu": (n, n), "w": (n, n),
            "sensory_sigma": (f, n), "sensory_mu": (f, n), "sensory_w": (f, n),
        }  # fmt: skip
        # Same creation order and ranges as ncps, so a seeded build draws the same values.
        for name in _PARAM_NAMES:
            if name in _INIT_RANGES:
                lo, hi = _INIT_RANGES[name]
                value = torch.rand(*shapes[name]) * (hi - lo) + lo
            elif name == "erev":
                value = torch.tensor(np.asarray(wiring.erev_initializer()), dtype=torch.float32)
            elif name == "sensory_erev":
                value = torch.tensor(
                    np.asarray(wiring.sensory_erev_initializer()), dtype=torch.float32
                )
            elif name in ("input_w", "input_b"):
                value = (torch.ones if name == "input_w" else torch.zeros)(f)
            else:
                value = (torch.ones if name == "output_w" else torch.zeros)(self.output_size)
            self.register_parameter(name, nn.Parameter(value))
        adjacency = torch.tensor(np.abs(wiring.adjacency_matrix), dtype=torch.float32)
        sensory = torch.tensor(np.abs(wiring.sensory_adjacency_matrix), dtype=torch.float32)
        self.register_buffer("sparsity_mask", adjacency)
        self.register_buffer("sensory_sparsity_mask", sensory)
        src, dst = np.nonzero(np.abs(wiring.adjacency_matrix))
        ssrc, sdst = np.nonzero(np.abs(wiring.sensory_adjacency_matrix))
        self.register_buffer("syn_src", torch.as_tensor(src, dtype=torch.int64), persistent=False)
        self.register_buffer("syn_dst", torch.as_tensor(dst, dtype=torch.int64), persistent=False)
        self.register_buffer("sen_src", torch.as_tensor(ssrc, dtype=torch.int64), persistent=False)
        self.register_buffer("sen_dst", torch.as_tensor(sdst, dtype=torch.int64), persistent=False)

    def _load_from_state_dict(self, state_dict: dict[str, Any], prefix: str, *args: Any) -> None:
        # The synapse index lists come from the wiring, not from the state dict: refuse a state
        # dict whose masks (another wiring seed or shape) would disagree with them.
        for mask in ("sensory_sparsity_mask", "sparsity_mask"):
            theirs = state_dict.get(prefix + mask)
            mine = getattr(self, mask)
            if theirs is not None and (
                theirs.shape != mine.shape or not torch.equal(theirs.to(mine), mine)
            ):
                raise ConfigError(
                    f"the state dict's {mask} differs from this LTC's wiring; build the model "
                    f"with the wiring settings (seed, neuron counts, fan-outs) it was saved with"
                )
        super()._load_from_state_dict(state_dict, prefix, *args)

    # -- parameters ---------------------------------------------------------------------------
    def _positive(self, p: torch.Tensor) -> torch.Tensor:
        return nn.functional.softplus(p) if self.implicit_param_constraints else p

    def apply_weight_constraints(self) -> None:
        """Clip w, sensory_w, cm, gleak at 0 (only needed with implicit_param_constraints=False)."""
        if not self.implicit_param_constraints:
            with torch.no_grad():
                for name in ("w", "sensory_w", "cm", "gleak"):
                    getattr(self, name).clamp_(min=0.0)

    def load_ncps_state(self, source: nn.Module | dict[str, torch.Tensor]) -> None:
        """Copy the parameters of an ``ncps.torch.LTCCell`` / ``LTC`` (or their state dict).

        Raises ConfigError when the shapes or the wiring masks differ.
        """
        state = source.state_dict() if isinstance(source, nn.Module) else dict(source)
        state = {k.removeprefix("rnn_cell."): v for k, v in state.items()}
        masks = [m for m in ("sensory_sparsity_mask", "sparsity_mask") if m in state]
        for mask in masks:
            theirs, mine = state[mask], getattr(self, mask)
            if tuple(theirs.shape) != tuple(mine.shape):
                raise ConfigError(
                    f"ncps {mask} has shape {tuple(theirs.shape)}, this cell expects "
                    f"{tuple(mine.shape)}; build it with the same in_features and wiring"
                )
        for mask in masks:
            if not torch.equal(state[mask].to(getattr(self, mask)), getattr(self, mask)):
                raise ConfigError(f"the ncps cell's {mask} differs from this cell's wiring")
        with torch.no_grad():
            for name in _PARAM_NAMES:
                if name not in state:
                    raise ConfigError(f"ncps state has no {name!r}; got keys {sorted(state)}")
                mine = getattr(self, name)
                if tuple(state[name].shape) != tuple(mine.shape):
                    raise ConfigError(
                        f"ncps {name} has shape {tuple(state[name].shape)}, "
                        f"this cell expects {tuple(mine.shape)}"
                    )
                mine.copy_(state[name])

    # -- dynamics -----------------------------------------------------------------------------
    def synapse_weights(self) -> LTCWeights:
        """Parameters gathered at the wiring's synapses, made positive (once per forward)."""
        n = self.state_size
        s_idx = self.sen_src * n + self.sen_dst
        r_idx = self.syn_src * n + self.syn_dst

        def at(p: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
            return p.reshape(-1).index_select(0, idx)

        gleak = self._positive(self.gleak)
        return LTCWeights(
            glv=gleak * self.vleak,
            gl=gleak,
            sw=self._positive(at(self.sensory_w, s_idx)),
            smu=at(self.sensory_mu, s_idx),
            ssigma=at(self.sensory_sigma, s_idx),
            serev=at(self.sensory_erev, s_idx),
            w=self._positive(at(self.w, r_idx)),
            mu=at(self.mu, r_idx),
            sigma=at(self.sigma, r_idx),
            erev=at(self.erev, r_idx),
        )

    def ode_rhs(self, x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """The LTC's vector field ``dv/dt (B, N)`` (per control step) at inputs ``x (B, F)``.

        ``cm dv/dt = gleak (vleak - v) + sum_syn w sigmoid(v_pre) (erev - v)`` over recurrent
        and sensory synapses: the ODE the fused solver integrates, differentiable in ``x`` and
        ``v`` (for the dynamic-causal-model coefficients of the paper's Proposition 1).
        """
        p = self.synapse_weights()
        u = x * self.input_w + self.input_b
        act_s = p.sw * torch.sigmoid(p.ssigma * (u[:, self.sen_src] - p.smu))
        act = p.w * torch.sigmoid(p.sigma * (v[:, self.syn_src] - p.mu))
        num = (p.glv + v.new_zeros(v.shape)).index_add(1, self.sen_dst, act_s * p.serev)
        num = num.index_add(1, self.syn_dst, act * p.erev)
        den = (p.gl + v.new_zeros(v.shape)).index_add(1, self.sen_dst, act_s)
        den = den.index_add(1, self.syn_dst, act)
        return (num - den * v) / self._positive(self.cm)

    def forward_sequence(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, T, F), h (B, N), dt (B, T)`` -> ``(y (B, T, motor), h_T (B, N))``."""
        u = x * self.input_w + self.input_b
        cm_t = self._positive(self.cm) / (dt.unsqueeze(-1) / self.ode_unfolds)
        wiring = LTCWiring(self.sen_src, self.sen_dst, self.syn_src, self.syn_dst)
        states = ltc_recurrence(
            u, cm_t, h, self.synapse_weights(), wiring, self.ode_unfolds, self.epsilon, self.backend
        )
        y = states[..., : self.output_size] * self.output_w + self.output_b
        return y, states[:, -1]

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One step: ``x (B, F), h (B, N), dt (B,)`` -> ``(y (B, motor), h' (B, N))``."""
        y, h = self.forward_sequence(x.unsqueeze(1), h, dt.unsqueeze(1))
        return y[:, 0], h
