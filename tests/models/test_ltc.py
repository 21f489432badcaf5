"""Our LTC against ncps' LTCCell: same parameters -> same outputs and gradients."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from ncps.torch import LTC
from ncps.torch import LTCCell as NcpsLTCCell
from ncps.wirings import NCP

from causalnav.errors import ConfigError
from causalnav.models.cells import ltc_kernel
from causalnav.models.cells.ltc import _PARAM_NAMES, LTCCell

F = 16  # input features (small, for speed)


def paper_wiring(seed: int = 22222) -> NCP:
    return NCP(12, 32, 3, 4, 4, 4, 6, seed=seed)


def make_pair(
    dtype: torch.dtype, backend: str, implicit: bool = True
) -> tuple[NcpsLTCCell, LTCCell]:
    torch.manual_seed(0)
    ref = NcpsLTCCell(paper_wiring(), F, implicit_param_constraints=implicit).to(dtype)
    with torch.no_grad():  # move away from the initial values so every parameter matters
        for name in _PARAM_NAMES:
            ref._params[name].add_(0.1 * torch.randn_like(ref._params[name]))
    ours = LTCCell(paper_wiring(), F, implicit_param_constraints=implicit, backend=backend)
    ours = ours.to(dtype)
    ours.load_ncps_state(ref)
    return ref, ours


def run_ncps(ref: NcpsLTCCell, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor):
    outs = []
    for t in range(x.shape[1]):
        y, h = ref(x[:, t], h, dt[:, t : t + 1])
        outs.append(y)
    return torch.stack(outs, 1), h


def backends() -> list[str]:
    return ["torch", "kernel"] if ltc_kernel.kernel_available() else ["torch"]


@pytest.mark.parametrize("backend", ["torch", "kernel"])
@pytest.mark.parametrize(("dtype", "tol"), [(torch.float32, 1e-5), (torch.float64, 1e-10)])
@pytest.mark.parametrize("implicit", [True, False])
def test_outputs_and_gradients_match_ncps(
    backend: str, dtype: torch.dtype, tol: float, implicit: bool
) -> None:
    assert backend in backends(), "the C++ kernel must build on this machine (needs g++)"
    ref, ours = make_pair(dtype, backend, implicit)
    torch.manual_seed(1)
    b, t = 4, 12
    x = torch.randn(b, t, F, dtype=dtype, requires_grad=True)
    h0 = (0.2 * torch.randn(b, 47, dtype=dtype)).requires_grad_()
    dt = (0.5 + torch.rand(b, t, dtype=dtype)).requires_grad_()
    weights_y = torch.randn(b, t, 3, dtype=dtype)
    weights_h = torch.randn(b, 47, dtype=dtype)

    y_ref, h_ref = run_ncps(ref, x, h0, dt)
    y, h = ours.forward_sequence(x, h0, dt)
    assert (y - y_ref).abs().max() <= tol
    assert (h - h_ref).abs().max() <= tol

    def grads(module_params, y, h):
        loss = (y * weights_y).mean() + (h * weights_h).mean()
        return torch.autograd.grad(loss, [*module_params, x, h0, dt])

    g_ref = grads([ref._params[n] for n in _PARAM_NAMES], y_ref, h_ref)
    g_ours = grads([getattr(ours, n) for n in _PARAM_NAMES], y, h)
    names = [*_PARAM_NAMES, "x", "h0", "dt"]
    for name, a, b_ in zip(names, g_ref, g_ours, strict=True):
        assert a.abs().max() > 0 or name in ("vleak",), f"{name} gradient is zero"
        assert (a - b_).abs().max() <= tol, f"{name}: max abs diff {(a - b_).abs().max():.3g}"
        # Off-synapse entries get exactly zero, as in ncps.
        if name in ("w", "mu", "sigma", "erev"):
            assert torch.all(b_[ours.sparsity_mask == 0] == 0)


def test_kernel_and_torch_backends_agree_on_the_paper_size() -> None:
    torch.manual_seed(2)
    kern = LTCCell(paper_wiring(), 64, backend="kernel")
    ref = LTCCell(paper_wiring(), 64, backend="torch")
    ref.load_state_dict(kern.state_dict())
    x = torch.randn(8, 64, 64)
    h0 = torch.zeros(8, 47)
    dt = torch.ones(8, 64)
    (y1, _), (y2, _) = kern.forward_sequence(x, h0, dt), ref.forward_sequence(x, h0, dt)
    assert (y1 - y2).abs().max() <= 1e-5


def test_seeded_build_draws_the_same_initial_values_as_ncps() -> None:
    torch.manual_seed(7)
    ref = LTC(F, paper_wiring(), batch_first=True).rnn_cell
    torch.manual_seed(7)
    ours = LTCCell(paper_wiring(), F)
    for name in _PARAM_NAMES:
        torch.testing.assert_close(getattr(ours, name), ref._params[name], rtol=0, atol=0)
    torch.testing.assert_close(ours.sparsity_mask, ref._params["sparsity_mask"])


def test_matches_the_ncps_LTC_sequence_module() -> None:
    torch.manual_seed(3)
    ref = LTC(F, paper_wiring(), batch_first=True)
    ours = LTCCell(paper_wiring(), F)
    ours.load_ncps_state(ref)  # a whole LTC, keys prefixed "rnn_cell."
    x = torch.randn(3, 9, F)
    y_ref, h_ref = ref(x)
    y, h = ours.forward_sequence(x, torch.zeros(3, 47), torch.ones(3, 9))
    assert (y - y_ref).abs().max() <= 1e-5 and (h - h_ref).abs().max() <= 1e-5


def test_sequence_equals_steps_exactly() -> None:
    torch.manual_seed(4)
    cell = LTCCell(paper_wiring(), F)
    x, dt = torch.randn(2, 7, F), 0.5 + torch.rand(2, 7)
    y, h_seq = cell.forward_sequence(x, torch.zeros(2, 47), dt)
    h = torch.zeros(2, 47)
    for t in range(7):
        y_t, h = cell(x[:, t], h, dt[:, t])
        assert (y_t - y[:, t]).abs().max() <= 1e-6
    assert (h - h_seq).abs().max() <= 1e-6


def test_load_ncps_state_rejects_another_wiring() -> None:
    ref = NcpsLTCCell(paper_wiring(seed=1), F)
    ours = LTCCell(paper_wiring(), F)
    with pytest.raises(ConfigError, match="sparsity_mask differs"):
        ours.load_ncps_state(ref)
    with pytest.raises(ConfigError, match="shape"):
        LTCCell(paper_wiring(), F + 1).load_ncps_state(NcpsLTCCell(paper_wiring(), F).state_dict())


def test_explicit_constraints_clip_after_a_step() -> None:
    cell = LTCCell(paper_wiring(), F, implicit_param_constraints=False)
    with torch.no_grad():
        cell.w.fill_(-1.0)
    cell.apply_weight_constraints()
    assert cell.w.min() == 0.0


def test_kernel_builds_into_the_cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAUSALNAV_CACHE_DIR", str(tmp_path))
    lib = ltc_kernel._build()
    built = list((tmp_path / "ltc_kernel").glob("libltc_*.so"))
    assert len(built) == 1 and hasattr(lib, "ltc_forward_f32")
    ltc_kernel._build()  # second call reuses the cached library
    assert list((tmp_path / "ltc_kernel").glob("*")) == built


def test_bad_backend_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="backend"):
        LTCCell(paper_wiring(), F, backend="cuda-magic")


def test_kernel_computes_low_precision_inputs_in_float32_and_returns_their_dtype() -> None:
    torch.manual_seed(5)
    cell = LTCCell(paper_wiring(), F, backend="kernel")
    x, h0, dt = torch.randn(2, 5, F), torch.zeros(2, 47), torch.ones(2, 5)
    y32, _ = cell.forward_sequence(x, h0, dt)
    low = cell.to(torch.bfloat16)
    x16 = x.to(torch.bfloat16).requires_grad_()
    y16, h16 = low.forward_sequence(x16, h0.to(torch.bfloat16), dt.to(torch.bfloat16))
    assert y16.dtype == h16.dtype == torch.bfloat16
    assert (y16.float() - y32).abs().max() < 5e-2
    y16.float().sum().backward()
    assert x16.grad is not None and x16.grad.dtype == torch.bfloat16 and x16.grad.abs().sum() > 0


def test_threaded_kernel_matches_one_thread() -> None:
    torch.manual_seed(6)
    cell = LTCCell(paper_wiring(), F, backend="kernel")
    x = torch.randn(8, 32, F, requires_grad=True)
    h0, dt = torch.zeros(8, 47), torch.ones(8, 32)
    assert ltc_kernel._threads(8, 8 * 32 * 6 * (92 + 47)) == min(8, torch.get_num_threads())
    before = torch.get_num_threads()
    results = []
    try:
        for threads in (1, 3):
            torch.set_num_threads(threads)
            y, _ = cell.forward_sequence(x, h0, dt)
            grads = torch.autograd.grad(y.mean(), [x, cell.w, cell.sensory_mu])
            results.append((y, grads))
    finally:
        torch.set_num_threads(before)
    (y1, g1), (y3, g3) = results
    assert torch.equal(y1, y3)  # each batch element runs the same code on one thread
    for a, b in zip(g1, g3, strict=True):
        assert (a - b).abs().max() <= 1e-6


@pytest.mark.parametrize("scale", [30.0, 1000.0])
def test_saturated_sigmoids_match_ncps_without_nans(scale: float) -> None:
    # Far-out inputs drive the sensory sigmoids to exactly 0 or 1 (the float32 exp clamps).
    ref, ours = make_pair(torch.float32, "kernel")
    torch.manual_seed(8)
    x = (scale * torch.randn(3, 6, F)).requires_grad_()
    h0, dt = torch.zeros(3, 47), torch.ones(3, 6)
    y_ref, _ = run_ncps(ref, x, h0, dt)
    y, _ = ours.forward_sequence(x, h0, dt)
    assert torch.isfinite(y).all()
    assert (y - y_ref).abs().max() <= 1e-5
    g_ref = torch.autograd.grad(y_ref.mean(), [ref._params["sensory_mu"], x])
    g = torch.autograd.grad(y.mean(), [ours.sensory_mu, x])
    for a, b in zip(g_ref, g, strict=True):
        assert torch.isfinite(b).all() and (a - b).abs().max() <= 1e-5


def test_ode_rhs_is_the_field_the_fused_solver_integrates() -> None:
    torch.manual_seed(9)
    cell = LTCCell(paper_wiring(), F, ode_unfolds=1).double()
    x = torch.randn(2, F, dtype=torch.float64)
    v = 0.3 * torch.randn(2, 47, dtype=torch.float64)
    rhs = cell.ode_rhs(x, v)
    for step in (1e-3, 1e-5):
        _, v1 = cell(x, v, torch.full((2,), step, dtype=torch.float64))
        # semi-implicit Euler: (v1 - v) / step = rhs + O(step)
        assert ((v1 - v) / step - rhs).abs().max() < 50 * step
    assert rhs.abs().max() > 0.1


def test_state_dict_of_another_wiring_is_refused() -> None:
    from causalnav.models import build_model

    other = build_model("ncp", 64, wiring_seed=1)
    policy = build_model("ncp", 64)
    with pytest.raises(ConfigError, match="wiring"):
        policy.load_state_dict(other.state_dict())
    policy.load_state_dict(build_model("ncp", 64).state_dict())  # same wiring loads


def test_auto_backend_keeps_tensors_off_the_cpu_on_their_device(monkeypatch: pytest.MonkeyPatch) -> None:
    """A device other than the CPU (here PyTorch's 'meta' device, as a stand-in for CUDA) takes
    the PyTorch path; the C++ kernel is never asked for, and asking for it is an error."""
    from causalnav.models.cells.ltc_kernel import LTCWeights, LTCWiring, ltc_recurrence

    calls: list[str] = []
    monkeypatch.setattr(ltc_kernel, "ltc_recurrence_torch", lambda *a: calls.append("torch"))
    monkeypatch.setattr(ltc_kernel, "ltc_recurrence_kernel", lambda *a: calls.append("kernel"))
    meta = torch.empty(2, 3, 4, device="meta")
    args = (meta, meta, meta, LTCWeights(*([meta] * 10)), LTCWiring(*([meta] * 4)), 6, 1e-8)
    ltc_recurrence(*args, backend="auto")
    assert calls == ["torch"]
    ltc_recurrence(*args, backend="torch")
    assert calls == ["torch", "torch"]
    with pytest.raises(ConfigError, match="runs on the CPU"):
        ltc_recurrence(*args, backend="kernel")
    cpu = torch.zeros(2, 3, 4)
    ltc_recurrence(cpu, *args[1:], backend="auto")
    assert calls[-1] == ("kernel" if ltc_kernel.kernel_available() else "torch")
