"""Fused kernel for the recurrent part of the LTC (the ``ode_unfolds`` semi-implicit solver).

The LTC update (ncps' ``LTCCell._ode_solver``) per time step, with ``U`` unfolds, is::

    for u in range(U):
        a_s    = w_s * sigmoid(sigma_s * (v[src_s] - mu_s))          # one per synapse s
        num_j  = cm_t_j * v_j + gleak_j * vleak_j + numS_j + sum_{s -> j} a_s * erev_s
        den_j  = cm_t_j + gleak_j + denS_j + sum_{s -> j} a_s
        v_j    = num_j / (den_j + eps)

where ``numS``/``denS`` are the sensory synapse terms (they depend only on the inputs, so they
are computed once per step, not once per unfold) and ``cm_t = cm / (dt / U)``. Only the
wiring's synapses are visited (92 of 47x47 recurrent and 256 of 64x47 sensory ones for the
paper's NCP), instead of the dense ``(B, N, N)`` tensors ncps builds six times per step.

Two implementations with the same signature:

- :func:`ltc_recurrence_torch`: PyTorch ops (any device, autograd), the reference.
- a C++ kernel with a hand-written backward through the whole sequence, compiled with the
  system C++ compiler on first use (plain C++, no torch headers: about a second) into
  ``$CAUSALNAV_CACHE_DIR`` or ``~/.cache/causalnav`` and loaded with ``ctypes``. It runs on the
  host; tensors on a GPU make a round trip to the CPU.

:func:`ltc_recurrence` picks the kernel whenever it builds (``backend="auto"``).
"""

from __future__ import annotations

import ctypes
from typing import NamedTuple

import torch

from causalnav.errors import ConfigError
from causalnav.models.cells.ltc_source import SOURCE as _SOURCE
from causalnav.models.native import NativeLibrary

__all__ = [
    "LTCWeights",
    "LTCWiring",
    "kernel_available",
    "ltc_recurrence",
    "ltc_recurrence_kernel",
    "ltc_recurrence_torch",
]


def _configure(lib: ctypes.CDLL) -> None:
    for suffix in ("f32", "f64"):
        getattr(lib, f"ltc_forward_{suffix}").restype = None
        getattr(lib, f"ltc_backward_{suffix}").restype = None


_NATIVE = NativeLibrary("ltc", _SOURCE, _configure, directory="ltc_kernel", label="LTC kernel",
                        fallback="fast LTC kernel unavailable, using the PyTorch path", stacklevel=3)


_build = _NATIVE.build  # compile (unless cached) and load, without the per-process memo
_get_library = _NATIVE.get  # built once per process; None (after one warning) where it cannot be
#: True when the C++ kernel is (or can be) built and loaded on this machine.
kernel_available = _NATIVE.available


class LTCWeights(NamedTuple):
    """The LTC's parameters gathered at its synapses (positive where ncps makes them so).

    ``glv = gleak * vleak`` and ``gl = gleak`` are ``(N,)``; the sensory synapses (``K``,
    from input ``ssrc`` to neuron ``sdst``) carry ``sw, smu, ssigma, serev``; the recurrent
    synapses (``S``, from neuron ``src`` to ``dst``) carry ``w, mu, sigma, erev``.
    """

    glv: torch.Tensor
    gl: torch.Tensor
    sw: torch.Tensor
    smu: torch.Tensor
    ssigma: torch.Tensor
    serev: torch.Tensor
    w: torch.Tensor
    mu: torch.Tensor
    sigma: torch.Tensor
    erev: torch.Tensor


class LTCWiring(NamedTuple):
    """Synapse endpoints, int64: sensory ``ssrc, sdst`` ``(K,)``, recurrent ``src, dst`` ``(S,)``."""

    ssrc: torch.Tensor
    sdst: torch.Tensor
    src: torch.Tensor
    dst: torch.Tensor


def ltc_recurrence_torch(
    u: torch.Tensor,
    cm_t: torch.Tensor,
    v0: torch.Tensor,
    weights: LTCWeights,
    wiring: LTCWiring,
    unfolds: int,
    eps: float,
) -> torch.Tensor:
    """Reference LTC sequence in PyTorch ops (any device, autograd).

    Args:
        u: mapped inputs ``(B, T, F)`` (after ``input_w``/``input_b``).
        cm_t: ``cm / (dt / unfolds)`` per step and neuron ``(B, T, N)``.
        v0: initial state ``(B, N)``.
    Returns:
        the state after each step ``(B, T, N)``.
    """
    p, g = weights, wiring
    n = v0.shape[1]
    act_s = p.sw * torch.sigmoid(p.ssigma * (u[..., g.ssrc] - p.smu))
    zeros = u.new_zeros((*u.shape[:-1], n))
    num_s = zeros.index_add(-1, g.sdst, act_s * p.serev)
    den_s = zeros.index_add(-1, g.sdst, act_s)
    v = v0
    states = []
    for t in range(u.shape[1]):
        base_num = p.glv + num_s[:, t]
        base_den = cm_t[:, t] + p.gl + den_s[:, t]
        for _ in range(unfolds):
            act = p.w * torch.sigmoid(p.sigma * (v[:, g.src] - p.mu))
            num = (cm_t[:, t] * v + base_num).index_add(1, g.dst, act * p.erev)
            den = base_den.index_add(1, g.dst, act)
            v = num / (den + eps)
        states.append(v)
    return torch.stack(states, dim=1)


def _pointers(tensors: list[torch.Tensor]) -> ctypes.Array[ctypes.c_void_p]:
    return (ctypes.c_void_p * len(tensors))(*[t.data_ptr() for t in tensors])


def _threads(batch: int, work: int) -> int:
    # Threads only pay off for training-sized calls; a flight step stays on one thread.
    return max(1, min(torch.get_num_threads(), batch)) if work >= 200_000 else 1


class _Recurrence(torch.autograd.Function):
    """The C++ kernel as an autograd Function with a hand-written backward."""

    @staticmethod
    def forward(  # type: ignore[override]
        ctx: torch.autograd.function.FunctionCtx,
        unfolds: int,
        eps: float,
        wiring: LTCWiring,
        u: torch.Tensor,
        cm_t: torch.Tensor,
        v0: torch.Tensor,
        *weights: torch.Tensor,
    ) -> torch.Tensor:
        lib = _get_library()
        assert lib is not None
        b, t, f = u.shape
        n = v0.shape[1]
        device, dtype = u.device, u.dtype
        work = torch.float64 if dtype == torch.float64 else torch.float32

        def host(x: torch.Tensor, to: torch.dtype | None = work) -> torch.Tensor:
            return x.detach().to("cpu", to).contiguous()

        p = LTCWeights(*(host(w) for w in weights))
        g = LTCWiring(*(host(x, None) for x in wiring))
        u, cm_t, v0 = host(u), host(cm_t), host(v0)
        ordered = [u, cm_t, p.glv, p.gl, g.ssrc, g.sdst, p.sw, p.smu, p.ssigma, p.serev,
                   g.src, g.dst, p.w, p.mu, p.sigma, p.erev, v0]  # fmt: skip
        dims = (ctypes.c_int64 * 7)(b, t, f, n, unfolds, g.ssrc.shape[0], g.src.shape[0])
        threads = _threads(b, b * t * unfolds * (g.src.shape[0] + n))
        k, syn = g.ssrc.shape[0], g.src.shape[0]
        tape = [
            u.new_empty((t, unfolds, n, b)),  # state after every unfold
            u.new_empty((t, unfolds, n, b)),  # its denominator
            u.new_empty((t, k, b)),  # sensory sigmoids
            u.new_empty((t, unfolds, syn, b)),  # recurrent sigmoids
        ]
        h_out = u.new_empty((b, t, n))
        suffix = "f64" if work == torch.float64 else "f32"
        getattr(lib, f"ltc_forward_{suffix}")(
            dims, _pointers(ordered), ctypes.c_double(eps), ctypes.c_int64(threads),
            _pointers(tape), ctypes.c_void_p(h_out.data_ptr()),
        )  # fmt: skip
        ctx.save_for_backward(*ordered, *tape)
        ctx.meta = (dims, eps, threads, suffix, device, dtype)  # type: ignore[attr-defined]
        return h_out.to(device, dtype)

    @staticmethod
    def backward(  # type: ignore[override]
        ctx: torch.autograd.function.FunctionCtx, g_h: torch.Tensor
    ) -> tuple[torch.Tensor | None, ...]:
        lib = _get_library()
        assert lib is not None
        *ordered, vs, den, ssig, sig = ctx.saved_tensors  # type: ignore[attr-defined]
        dims, eps, threads, suffix, device, dtype = ctx.meta  # type: ignore[attr-defined]
        g_h = g_h.to("cpu", vs.dtype).contiguous()
        u, cm_t, glv, gl, _, _, sw, smu, ssigma, serev, _, _, w, mu, sigma, erev, v0 = ordered
        # Every entry of every gradient is written by the kernel.
        grads = [torch.empty_like(x) for x in
                 (u, cm_t, v0, glv, gl, sw, smu, ssigma, serev, w, mu, sigma, erev)]  # fmt: skip
        getattr(lib, f"ltc_backward_{suffix}")(
            dims, _pointers(ordered), ctypes.c_double(eps), ctypes.c_int64(threads),
            _pointers([vs, den, ssig, sig]), ctypes.c_void_p(g_h.data_ptr()), _pointers(grads),
        )  # fmt: skip
        g_u, g_cmt, g_v0, *g_weights = (x.to(device, dtype) for x in grads)
        return (None, None, None, g_u, g_cmt, g_v0, *g_weights)


def ltc_recurrence_kernel(
    u: torch.Tensor,
    cm_t: torch.Tensor,
    v0: torch.Tensor,
    weights: LTCWeights,
    wiring: LTCWiring,
    unfolds: int,
    eps: float,
) -> torch.Tensor:
    """Same as :func:`ltc_recurrence_torch`, by the fused C++ kernel (CPU, float32/float64)."""
    return _Recurrence.apply(unfolds, eps, wiring, u, cm_t, v0, *weights)


def ltc_recurrence(
    u: torch.Tensor,
    cm_t: torch.Tensor,
    v0: torch.Tensor,
    weights: LTCWeights,
    wiring: LTCWiring,
    unfolds: int,
    eps: float,
    backend: str = "auto",
) -> torch.Tensor:
    """Dispatch: ``backend`` ``"kernel"``, ``"torch"`` or ``"auto"``.

    The C++ kernel is a CPU kernel: ``"auto"`` uses it for CPU tensors when it builds, and the
    PyTorch ops for tensors on any other device (a GPU), so nothing is copied to the host and
    back on every call; ``"kernel"`` with tensors off the CPU is an error. Half-precision inputs
    are computed in float32 by the kernel and returned in their own dtype.
    """
    on_cpu = u.device.type == "cpu"
    if backend == "kernel" and not on_cpu:
        raise ConfigError(f"the fast LTC kernel runs on the CPU, these tensors are on {u.device}; "
                          "use backend='auto' or 'torch' there")
    use_kernel = backend == "kernel" or (backend == "auto" and on_cpu and kernel_available())
    if use_kernel:
        if _get_library() is None:
            raise RuntimeError(f"the fast LTC kernel is unavailable: {_NATIVE.error}")
        return ltc_recurrence_kernel(u, cm_t, v0, weights, wiring, unfolds, eps)
    return ltc_recurrence_torch(u, cm_t, v0, weights, wiring, unfolds, eps)
