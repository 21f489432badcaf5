"""Cell-specific behaviour (models/cells): the ODE-RNN integrates its ODE, CT-GRU time scales, dt matters."""

from __future__ import annotations

import math

import pytest
import torch

from causalnav.models import build_model
from causalnav.models.cells.ctgru import CTGRUCell, CTGRUConfig
from causalnav.models.cells.ode_rnn import CTRNNCell, ODERNNConfig


@pytest.mark.parametrize("solver", ["dopri5", "rk4", "euler"])
def test_odernn_solves_the_linear_decay_exactly_enough(solver: str) -> None:
    # With W = U = b = 0 the field is dh/dt = -h, so h(dt) = h0 * exp(-dt).
    cell = CTRNNCell(ODERNNConfig(solver=solver, rtol=1e-7, atol=1e-9, unfolds=50), 8).double()
    with torch.no_grad():
        for p in (cell.input.weight, cell.input.bias, cell.recurrent.weight):
            p.zero_()
    h0 = torch.randn(3, 32, dtype=torch.float64)
    dt = torch.tensor([0.5, 1.0, 2.0], dtype=torch.float64)
    _, h = cell(torch.randn(3, 8, dtype=torch.float64), h0, dt)
    expected = h0 * torch.exp(-dt)[:, None]
    tol = {"dopri5": 1e-7, "rk4": 1e-7, "euler": 2e-2}[solver]
    assert (h - expected).abs().max() < tol


def test_odernn_fixed_step_converges_to_the_adaptive_solution() -> None:
    torch.manual_seed(0)
    adaptive = CTRNNCell(ODERNNConfig(rtol=1e-8, atol=1e-10), 8).double()
    fixed = CTRNNCell(ODERNNConfig(solver="rk4", unfolds=32), 8).double()
    fixed.load_state_dict(adaptive.state_dict())
    x, h0 = torch.randn(4, 8, dtype=torch.float64), torch.randn(4, 32, dtype=torch.float64)
    dt = torch.full((4,), 1.5, dtype=torch.float64)
    (_, h_a), (_, h_f) = adaptive(x, h0, dt), fixed(x, h0, dt)
    assert (h_a - h_f).abs().max() < 1e-6
    assert (h_a - h0).abs().max() > 1e-2  # the state did move


def test_ctgru_time_scales_and_decay() -> None:
    torch.manual_seed(1)
    cell = CTGRUCell(CTGRUConfig(), 8)
    expected = [10 ** (k / 2) for k in range(8)]
    assert cell.tau.tolist() == pytest.approx(expected)
    assert cell.tau[1].item() == pytest.approx(math.sqrt(10))
    h = torch.randn(2, 32 * 8)
    x = torch.zeros(2, 8)
    norms = [cell(x, h, torch.full((2,), gap))[1].norm().item() for gap in (0.5, 2.0, 20.0)]
    assert norms[0] > norms[1] > norms[2]


@pytest.mark.parametrize("name", ["ncp", "odernn", "ctgru", "cfc", "wired-cfc"])
def test_continuous_time_heads_use_dt(name: str) -> None:
    torch.manual_seed(2)
    policy = build_model(name, 64).eval()
    images = torch.rand(1, 4, 3, 64, 64)
    with torch.no_grad():
        a, _ = policy(images, None, 1.0)
        b, _ = policy(images, None, 3.0)
    assert (a - b).abs().max() > 1e-4


@pytest.mark.parametrize("name", ["lstm", "cnn"])
def test_discrete_heads_ignore_dt(name: str) -> None:
    policy = build_model(name, 64).eval()
    images = torch.rand(1, 4, 3, 64, 64)
    with torch.no_grad():
        a, _ = policy(images, None, 1.0)
        b, _ = policy(images, None, 3.0)
    assert torch.equal(a, b)


def test_ncp_outputs_are_the_three_motor_neurons() -> None:
    policy = build_model("ncp", 64).eval()
    cell = policy.cell
    assert cell.state_size == 47 and cell.output_size == 3
    x = torch.randn(2, 3, 64)
    y, h = cell.forward_sequence(x, torch.zeros(2, 47), torch.ones(2, 3))
    torch.testing.assert_close(y[:, -1], h[:, :3] * cell.output_w + cell.output_b)
    assert int(cell.sparsity_mask.sum()) == 92 and int(cell.sensory_sparsity_mask.sum()) == 256
