"""Causal coefficients of Proposition 1: autograd against the closed form, the NCP wiring's
sparsity, the models that qualify, saving and the figure."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import torch

from causalnav.analysis import (
    CAUSAL_MODELS,
    CausalCoefficients,
    TanhLTC,
    causal_coefficients,
    operating_point,
    plot_causal,
)
from causalnav.errors import ConfigError
from causalnav.models import MODEL_NAMES, build_model


def assert_same(a: CausalCoefficients, b: CausalCoefficients, tol: float) -> None:
    for field in ("A", "B", "C", "drift"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0.0, atol=tol)


@pytest.mark.parametrize("point", ["origin", "random"])
def test_autograd_agrees_with_the_closed_form(point: str) -> None:
    cell = TanhLTC(7, 5, generator=torch.Generator().manual_seed(0)).double()
    rng = np.random.default_rng(1)
    at = None if point == "origin" else (rng.normal(size=7), rng.normal(size=5))
    auto = causal_coefficients(cell, at)
    closed = cell.closed_form(at)
    assert auto.A.shape == (7, 7) and auto.B.shape == (7, 7, 5) and auto.C.shape == (7, 5)
    assert_same(auto, closed, 1e-6)
    assert np.abs(closed.B).max() > 0.01  # the check is not vacuous


def test_closed_form_matches_the_papers_expressions_at_the_origin() -> None:
    # Paper: C = W (1 - f^2) * A at x = 0, B = W (f^2 - 1) * [2 W_r f * (A - x) + 1].
    cell = TanhLTC(4, 3, generator=torch.Generator().manual_seed(2)).double()
    coeffs = cell.closed_form()
    with torch.no_grad():
        f = torch.tanh(cell.b).numpy()
        w, w_r, amp = cell.W.numpy(), cell.W_r.numpy(), cell.A.numpy()
    np.testing.assert_allclose(coeffs.C, ((1 - f**2) * amp)[:, None] * w, atol=1e-12)
    paper_b = (f**2 - 1)[:, None, None] * w[:, None, :] * (
        2 * (f * amp)[:, None, None] * w_r[:, :, None] + np.eye(4)[:, :, None]
    )
    np.testing.assert_allclose(coeffs.B, paper_b, atol=1e-12)


def test_bilinear_model_predicts_the_field_near_the_point() -> None:
    cell = TanhLTC(6, 4, generator=torch.Generator().manual_seed(3)).double()
    c = causal_coefficients(cell)
    rng = np.random.default_rng(4)
    ux, ui = rng.normal(size=6), rng.normal(size=4)

    def error(scale: float) -> float:
        dx, di = scale * ux, scale * ui
        with torch.no_grad():
            x, i = torch.from_numpy(dx)[None], torch.from_numpy(di)[None]
            truth = cell.ode_rhs(i, x)[0].numpy()
        approx = c.drift + (c.A + np.einsum("ijk,k->ij", c.B, di)) @ dx + c.C @ di
        return float(np.abs(truth - approx).max())

    # second order: what is left are the x-x and I-I terms, so 10x closer is ~100x better
    assert error(1e-2) < 1e-3
    assert error(1e-3) < error(1e-2) / 50


def test_ncp_coefficients_follow_the_wiring() -> None:
    policy = build_model("ncp", 64)
    cell = policy.cell
    n, f = cell.state_size, cell.input_size
    coeffs = causal_coefficients(policy)
    assert (n, f) == (47, 64)
    assert coeffs.A.shape == (n, n) and coeffs.B.shape == (n, n, f) and coeffs.C.shape == (n, f)
    assert coeffs.model == "ncp" and coeffs.input_layer == "sensory"
    assert coeffs.neuron_layers.count("inter") == 12
    assert coeffs.neuron_layers.count("command") == 32
    assert coeffs.neuron_layers[:3] == ("motor",) * 3
    synapse = np.abs(cell.wiring.adjacency_matrix).T != 0  # [target, source]
    allowed = synapse | np.eye(n, dtype=bool)
    assert not coeffs.A[~allowed].any()  # no coefficient without a synapse or a self term
    assert (coeffs.A[allowed] != 0).all()  # and one at every synapse
    sensory = np.abs(cell.wiring.sensory_adjacency_matrix).T != 0
    assert not coeffs.C[~sensory].any() and (coeffs.C[sensory] != 0).all()
    # inputs only modulate a neuron's own leak (conductance form): B is diagonal in (i, j)
    assert not coeffs.B[~np.eye(n, dtype=bool)].any()
    assert coeffs.B[np.eye(n, dtype=bool)].any()


def test_ncp_coefficients_match_finite_differences_of_the_cell() -> None:
    policy = build_model("ncp", 64)
    x0, i0 = operating_point(policy, torch.rand(2, 3, 64, 64))
    coeffs = causal_coefficients(policy, (x0, i0))
    # the policy's own cell is left as it was (float32, trainable)
    assert policy.cell.sigma.dtype == torch.float32 and policy.cell.sigma.requires_grad
    cell = copy.deepcopy(policy.cell).double()
    eps, j = 1e-6, int(np.nonzero(np.abs(cell.wiring.adjacency_matrix))[0][0])
    x, i = torch.from_numpy(x0)[None], torch.from_numpy(i0)[None]
    step = torch.zeros_like(x)
    step[0, j] = eps
    with torch.no_grad():
        column = (cell.ode_rhs(i, x + step) - cell.ode_rhs(i, x - step))[0].numpy() / (2 * eps)
    np.testing.assert_allclose(coeffs.A[:, j], column, atol=1e-6)


def test_odernn_qualifies_and_has_its_closed_form_A() -> None:
    policy = build_model("odernn", 64)
    coeffs = causal_coefficients(policy)
    cell = policy.cell
    with torch.no_grad():
        g = 1 - torch.tanh(cell.input.bias.double()) ** 2
        a = (cell.scale.double() * g)[:, None] * cell.recurrent.weight.double() - torch.eye(32)
    np.testing.assert_allclose(coeffs.A, a.numpy(), atol=1e-6)
    assert coeffs.model == "odernn" and coeffs.neuron_layers == ("hidden",) * 32


@pytest.mark.parametrize("name", sorted(set(MODEL_NAMES) - set(CAUSAL_MODELS)))
def test_models_without_a_vector_field_raise_naming_the_ones_that_have_one(name: str) -> None:
    with pytest.raises(ConfigError, match=rf"model '{name}'.*ncp, odernn"):
        causal_coefficients(build_model(name, 64))


def test_bad_operating_point() -> None:
    with pytest.raises(ConfigError, match=r"x0 must have shape \(47,\)"):
        causal_coefficients(build_model("ncp", 64), (np.zeros(3), None))


def test_save_load_and_plot(tmp_path: Path) -> None:
    coeffs = causal_coefficients(build_model("ncp", 64))
    path = coeffs.save_npz(tmp_path / "causal.npz")
    back = CausalCoefficients.load_npz(path)
    assert_same(back, coeffs, 0.0)
    assert back.neuron_layers == coeffs.neuron_layers and back.model == "ncp"
    order, spans = coeffs.layer_order()
    assert [s[0] for s in spans] == ["inter", "command", "motor"]
    assert sorted(order.tolist()) == list(range(47))
    figure = plot_causal(coeffs, tmp_path / "causal.png")
    assert figure.stat().st_size > 10_000
