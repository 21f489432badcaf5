"""Fused kernel for the recurrent part of the LTC (the ``ode_unfolds`` semi-implicit solver).

The LTC update (ncps' ``LTCCell._ode_solver``) per time step, with ``U`` unfolds, is::

    for u in range(U):
        a_s    = w_s * sigmoid(sigma_s * (v[src_s] - mu_s))          # one per synapse s
        num_j  = cm_t_j * v_j + gleak_j * vleak_j + numS_j + sum_{s -> j} a_s * erev_s
        den_j  = cm_t_j + gleak_j + denS_j + sum_{s -> j} a_s
        v_j    = num_j / (den_j + eps)

where ``numS``/``denS`` are the sensory synapse terms (they depend only on the inputs, so the
caller computes them for the whole sequence at once) and ``cm_t = cm / (dt / U)``. Only the
wiring's synapses are visited (92 of 47x47 for the paper's NCP), instead of the dense
``(B, N, N)`` tensors ncps builds six times per step.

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
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import threading
import warnings
from pathlib import Path
from typing import NamedTuple

import torch

__all__ = [
    "LTCWeights",
    "LTCWiring",
    "kernel_available", "ltc_recurrence", "ltc_recurrence_kernel", "ltc_recurrence_torch"]

_SOURCE = r"""
#include <cmath>
#include <cstdint>
#include <cstring>
#include <thread>
#include <vector>

template <typename R>
static inline R sigm(R z) { return R(1) / (R(1) + std::exp(-z)); }

// Shapes (all contiguous): u (B,T,F) mapped inputs; cmt (B,T,N); glv, gl (N);
// sensory synapses ssrc, sdst, sw, smu, ssigma, serev (K); synapses src, dst, w, mu, sigma,
// erev (S); v0 (B,N); vs (B,T,U,N) = the state after every unfold (written by forward).
template <typename R>
struct Problem {
  int64_t B, T, F, N, U, K, S;
  const R *u, *cmt, *glv, *gl;
  const int64_t *ssrc, *sdst;
  const R *sw, *smu, *ssigma, *serev;
  const int64_t *src, *dst;
  const R *w, *mu, *sigma, *erev, *v0;
  R eps;
};

template <typename R>
static void sigmoids(int64_t n, const R* v, const int64_t* src, const R* mu, const R* sigma,
                     R* z, R* sig) {
  for (int64_t s = 0; s < n; ++s) z[s] = sigma[s] * (v[src[s]] - mu[s]);
#pragma omp simd
  for (int64_t s = 0; s < n; ++s) sig[s] = R(1) / (R(1) + std::exp(-z[s]));
}

// ssig (B,T,K) and sig (B,T,U,S) keep the sigmoids for the backward pass.
template <typename R>
static void forward_range(const Problem<R>& p, int64_t b0, int64_t b1, R* vs, R* ssig_all,
                          R* sig_all) {
  const int64_t N = p.N, U = p.U, K = p.K, S = p.S;
  std::vector<R> num(N), den(N), numS(N), denS(N), z(K > S ? K : S);
  for (int64_t b = b0; b < b1; ++b) {
    const R* v = p.v0 + b * N;
    for (int64_t t = 0; t < p.T; ++t) {
      const int64_t bt = b * p.T + t;
      R* ssig = ssig_all + bt * K;
      sigmoids(K, p.u + bt * p.F, p.ssrc, p.smu, p.ssigma, z.data(), ssig);
      std::fill(numS.begin(), numS.end(), R(0));
      std::fill(denS.begin(), denS.end(), R(0));
      for (int64_t k = 0; k < K; ++k) {
        const R a = p.sw[k] * ssig[k];
        numS[p.sdst[k]] += a * p.serev[k];
        denS[p.sdst[k]] += a;
      }
      const R* cmt = p.cmt + bt * N;
      for (int64_t u = 0; u < U; ++u) {
        R* sig = sig_all + (bt * U + u) * S;
        sigmoids(S, v, p.src, p.mu, p.sigma, z.data(), sig);
        for (int64_t j = 0; j < N; ++j) {
          num[j] = cmt[j] * v[j] + p.glv[j] + numS[j];
          den[j] = cmt[j] + p.gl[j] + denS[j];
        }
        for (int64_t s = 0; s < S; ++s) {
          const R a = p.w[s] * sig[s];
          num[p.dst[s]] += a * p.erev[s];
          den[p.dst[s]] += a;
        }
        R* out = vs + (bt * U + u) * N;
        for (int64_t j = 0; j < N; ++j) out[j] = num[j] / (den[j] + p.eps);
        v = out;
      }
    }
  }
}

// Parameter gradients of one batch range, accumulated in double.
struct Accum {
  std::vector<double> glv, gl, sw, smu, ssigma, serev, w, mu, sigma, erev;
  Accum(int64_t N, int64_t K, int64_t S)
      : glv(N), gl(N), sw(K), smu(K), ssigma(K), serev(K), w(S), mu(S), sigma(S), erev(S) {}
};

// g_h (B,T,N): gradient w.r.t. the state after the last unfold of each step.
// Writes g_u (B,T,F), g_cmt (B,T,N), g_v0 (B,N); adds parameter gradients to acc.
template <typename R>
static void backward_range(const Problem<R>& p, int64_t b0, int64_t b1, const R* vs,
                           const R* ssig_all, const R* sig_all, const R* g_h, R* g_u, R* g_cmt,
                           R* g_v0, Accum& acc) {
  const int64_t N = p.N, U = p.U, K = p.K, S = p.S;
  std::vector<R> gv(N), gv_new(N), den(N), gnum(N), gden(N), denS(N), gnumS(N), gdenS(N);
  for (int64_t b = b0; b < b1; ++b) {
    std::fill(gv.begin(), gv.end(), R(0));
    for (int64_t t = p.T - 1; t >= 0; --t) {
      const int64_t bt = b * p.T + t;
      const R* u_bt = p.u + bt * p.F;
      const R* cmt = p.cmt + bt * N;
      const R* ssig = ssig_all + bt * K;
      R* gcmt = g_cmt + bt * N;
      std::fill(denS.begin(), denS.end(), R(0));
      for (int64_t k = 0; k < K; ++k) denS[p.sdst[k]] += p.sw[k] * ssig[k];
      std::fill(gnumS.begin(), gnumS.end(), R(0));
      std::fill(gdenS.begin(), gdenS.end(), R(0));
      for (int64_t j = 0; j < N; ++j) gv[j] += g_h[bt * N + j];
      for (int64_t u = U - 1; u >= 0; --u) {
        const R* vin;
        if (u > 0) vin = vs + (bt * U + u - 1) * N;
        else if (t > 0) vin = vs + ((bt - 1) * U + U - 1) * N;
        else vin = p.v0 + b * N;
        const R* vout = vs + (bt * U + u) * N;
        const R* sig = sig_all + (bt * U + u) * S;
        for (int64_t j = 0; j < N; ++j) den[j] = cmt[j] + p.gl[j] + denS[j];
        for (int64_t s = 0; s < S; ++s) den[p.dst[s]] += p.w[s] * sig[s];
        for (int64_t j = 0; j < N; ++j) {
          const R d = den[j] + p.eps;
          gnum[j] = gv[j] / d;
          gden[j] = -gv[j] * vout[j] / d;
          gcmt[j] += gnum[j] * vin[j] + gden[j];
          gnumS[j] += gnum[j];
          gdenS[j] += gden[j];
          acc.glv[j] += gnum[j];
          acc.gl[j] += gden[j];
          gv_new[j] = gnum[j] * cmt[j];
        }
        for (int64_t s = 0; s < S; ++s) {
          const int64_t i = p.src[s], j = p.dst[s];
          const R ga = gnum[j] * p.erev[s] + gden[j];
          acc.erev[s] += gnum[j] * p.w[s] * sig[s];
          acc.w[s] += ga * sig[s];
          const R gz = ga * p.w[s] * sig[s] * (R(1) - sig[s]);
          acc.sigma[s] += gz * (vin[i] - p.mu[s]);
          acc.mu[s] -= gz * p.sigma[s];
          gv_new[i] += gz * p.sigma[s];
        }
        std::swap(gv, gv_new);
      }
      R* gu = g_u + bt * p.F;
      for (int64_t k = 0; k < K; ++k) {
        const int64_t i = p.ssrc[k], j = p.sdst[k];
        const R ga = gnumS[j] * p.serev[k] + gdenS[j];
        acc.serev[k] += gnumS[j] * p.sw[k] * ssig[k];
        acc.sw[k] += ga * ssig[k];
        const R gz = ga * p.sw[k] * ssig[k] * (R(1) - ssig[k]);
        acc.ssigma[k] += gz * (u_bt[i] - p.smu[k]);
        acc.smu[k] -= gz * p.ssigma[k];
        gu[i] += gz * p.ssigma[k];
      }
    }
    std::memcpy(g_v0 + b * N, gv.data(), sizeof(R) * N);
  }
}

template <typename F>
static void parallel(int64_t B, int64_t threads, F fn) {
  if (threads > B) threads = B;
  if (threads <= 1) { fn(0, 0, B); return; }
  std::vector<std::thread> pool;
  for (int64_t k = 0; k < threads; ++k)
    pool.emplace_back(fn, k, B * k / threads, B * (k + 1) / threads);
  for (auto& th : pool) th.join();
}

template <typename R>
static Problem<R> make(const int64_t* dims, const void* const* ptr, double eps) {
  Problem<R> p{dims[0], dims[1], dims[2], dims[3], dims[4], dims[5], dims[6],
               (const R*)ptr[0], (const R*)ptr[1], (const R*)ptr[2], (const R*)ptr[3],
               (const int64_t*)ptr[4], (const int64_t*)ptr[5],
               (const R*)ptr[6], (const R*)ptr[7], (const R*)ptr[8], (const R*)ptr[9],
               (const int64_t*)ptr[10], (const int64_t*)ptr[11],
               (const R*)ptr[12], (const R*)ptr[13], (const R*)ptr[14], (const R*)ptr[15],
               (const R*)ptr[16], R(eps)};
  return p;
}

template <typename R>
static void forward(const int64_t* dims, const void* const* ptr, double eps, int64_t threads,
                    R* vs, R* ssig, R* sig) {
  const Problem<R> p = make<R>(dims, ptr, eps);
  parallel(p.B, threads,
           [&](int64_t, int64_t b0, int64_t b1) { forward_range(p, b0, b1, vs, ssig, sig); });
}

// grads: g_u, g_cmt, g_v0, then g_glv, g_gl (N), g_sw, g_smu, g_ssigma, g_serev (K),
// g_w, g_mu, g_sigma, g_erev (S); all zero-filled by the caller.
template <typename R>
static void backward(const int64_t* dims, const void* const* ptr, double eps, int64_t threads,
                     const R* vs, const R* ssig, const R* sig, const R* g_h, R* const* g) {
  const Problem<R> p = make<R>(dims, ptr, eps);
  const int64_t n = threads < 1 ? 1 : (threads > p.B ? p.B : threads);
  std::vector<Accum> acc(n, Accum(p.N, p.K, p.S));
  parallel(p.B, n, [&](int64_t k, int64_t b0, int64_t b1) {
    backward_range(p, b0, b1, vs, ssig, sig, g_h, g[0], g[1], g[2], acc[k]);
  });
  const std::vector<double> Accum::*fields[] = {&Accum::glv, &Accum::gl, &Accum::sw, &Accum::smu,
      &Accum::ssigma, &Accum::serev, &Accum::w, &Accum::mu, &Accum::sigma, &Accum::erev};
  for (int f = 0; f < 10; ++f) {
    const std::vector<double>& first = acc[0].*fields[f];
    for (size_t i = 0; i < first.size(); ++i) {
      double total = 0.0;
      for (int64_t k = 0; k < n; ++k) total += (acc[k].*fields[f])[i];
      g[3 + f][i] = R(total);
    }
  }
}

#define EXPORT(R, NAME)                                                                       \
  extern "C" void ltc_forward_##NAME(const int64_t* d, const void* const* p, double e,        \
                                     int64_t n, R* vs, R* ssig, R* sig) {                       \
    forward<R>(d, p, e, n, vs, ssig, sig);                                                      \
  }                                                                                             \
  extern "C" void ltc_backward_##NAME(const int64_t* d, const void* const* p, double e,       \
                                      int64_t n, const R* vs, const R* ssig, const R* sig,      \
                                      const R* gh, R* const* g) {                               \
    backward<R>(d, p, e, n, vs, ssig, sig, gh, g);                                              \
  }
EXPORT(float, f32)
EXPORT(double, f64)
"""

_FLAGS = ("-O3", "-std=c++17", "-shared", "-fPIC", "-pthread", "-fno-math-errno", "-fopenmp-simd")
_lock = threading.Lock()
_library: ctypes.CDLL | None = None
_load_error: str | None = None


def _cache_dir() -> Path:
    root = os.environ.get("CAUSALNAV_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "causalnav"
    )
    return Path(root)


def _build() -> ctypes.CDLL:
    compiler = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if compiler is None:
        raise RuntimeError("no C++ compiler found (set CXX, or install g++)")
    key = hashlib.sha256(
        "\n".join([_SOURCE, compiler, *_FLAGS, platform.machine(), platform.system()]).encode()
    ).hexdigest()[:16]
    target = _cache_dir() / "ltc_kernel" / f"libltc_{key}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
            source = Path(tmp) / "ltc.cpp"
            source.write_text(_SOURCE)
            built = Path(tmp) / target.name
            result = subprocess.run(
                [compiler, *_FLAGS, str(source), "-o", str(built)],
                capture_output=True,
                text=True,
                check=False,
            )
            if result.returncode != 0:
                raise RuntimeError(f"compiling the LTC kernel failed:\n{result.stderr[-2000:]}")
            os.replace(built, target)  # atomic: concurrent builders never see a partial file
    lib = ctypes.CDLL(str(target))
    for suffix in ("f32", "f64"):
        getattr(lib, f"ltc_forward_{suffix}").restype = None
        getattr(lib, f"ltc_backward_{suffix}").restype = None
    return lib


def _get_library() -> ctypes.CDLL | None:
    global _library, _load_error
    if _library is None and _load_error is None:
        with _lock:
            if _library is None and _load_error is None:
                try:
                    _library = _build()
                except (RuntimeError, OSError) as error:
                    _load_error = str(error)
                    warnings.warn(
                        f"fast LTC kernel unavailable, using the PyTorch path: {error}",
                        RuntimeWarning,
                        stacklevel=3,
                    )
    return _library


def kernel_available() -> bool:
    """True when the C++ kernel is (or can be) built and loaded on this machine."""
    return _get_library() is not None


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


def _addresses(tensors: list[torch.Tensor]) -> list[ctypes.c_void_p]:
    return [ctypes.c_void_p(t.data_ptr()) for t in tensors]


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
        vs = u.new_empty((b, t, unfolds, n))
        ssig = u.new_empty((b, t, g.ssrc.shape[0]))
        sig = u.new_empty((b, t, unfolds, g.src.shape[0]))
        suffix = "f64" if work == torch.float64 else "f32"
        getattr(lib, f"ltc_forward_{suffix}")(
            dims, _pointers(ordered), ctypes.c_double(eps), ctypes.c_int64(threads),
            *_addresses([vs, ssig, sig]),
        )  # fmt: skip
        ctx.save_for_backward(*ordered, vs, ssig, sig)
        ctx.meta = (dims, eps, threads, suffix, device, dtype)  # type: ignore[attr-defined]
        return vs[:, :, -1].to(device, dtype)

    @staticmethod
    def backward(  # type: ignore[override]
        ctx: torch.autograd.function.FunctionCtx, g_h: torch.Tensor
    ) -> tuple[torch.Tensor | None, ...]:
        lib = _get_library()
        assert lib is not None
        *ordered, vs, ssig, sig = ctx.saved_tensors  # type: ignore[attr-defined]
        dims, eps, threads, suffix, device, dtype = ctx.meta  # type: ignore[attr-defined]
        g_h = g_h.to("cpu", vs.dtype)
        u, cm_t, glv, gl, _, _, sw, smu, ssigma, serev, _, _, w, mu, sigma, erev, v0 = ordered
        grads = [torch.zeros_like(x) for x in
                 (u, cm_t, v0, glv, gl, sw, smu, ssigma, serev, w, mu, sigma, erev)]  # fmt: skip
        getattr(lib, f"ltc_backward_{suffix}")(
            dims, _pointers(ordered), ctypes.c_double(eps), ctypes.c_int64(threads),
            *_addresses([vs, ssig, sig, g_h.contiguous()]), _pointers(grads),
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
    """Dispatch: ``backend`` ``"kernel"``, ``"torch"`` or ``"auto"`` (the kernel when it builds).

    The kernel runs on the host: tensors on another device (a GPU) are copied to the CPU and
    the results back (for the paper's sizes a few hundred kB per call), which for this small,
    strictly sequential recurrence is faster than thousands of tiny GPU kernel launches.
    Half-precision inputs are computed in float32 and returned in their own dtype.
    """
    use_kernel = backend == "kernel" or (backend == "auto" and kernel_available())
    if use_kernel:
        if _get_library() is None:
            raise RuntimeError(f"the fast LTC kernel is unavailable: {_load_error}")
        return ltc_recurrence_kernel(u, cm_t, v0, weights, wiring, unfolds, eps)
    return ltc_recurrence_torch(u, cm_t, v0, weights, wiring, unfolds, eps)
