"""The keypoint head's ReLU, temperature, spatial softmax and coordinate sums in one fused kernel.

:class:`~causalnav.models.conv_head.KeypointHead` reads, per channel of its conv's
``(N, 16, H, W)`` output ``z``, the expected ``(x, y)`` under ``p = softmax(T * relu(z))`` over
the image. In PyTorch ops that is about ten passes over a tensor of ``N * 16 * H * W`` floats
(134 MB for a training batch of 8 x 64 frames at 64 px) forward and as many backward: ReLU, a
layout copy, the scaling, the softmax's max, exp and sum, two weighted sums, then the same
backward. The head is memory-bound; the conv itself is a small part of its time.

Here the forward reads ``z`` twice (the per-channel max, then the exp, the sum and the two
weighted sums in one pass) and writes ``(N, 16, 2)`` keypoints plus two numbers per channel; the
backward reads ``z`` once and writes ``dL/dz`` once, with the ReLU's mask, the softmax's Jacobian
and the temperature's gradient folded in::

    p_hw   = exp(T (r_hw - m)) / S,   r = relu(z), m = max_hw r, S = sum_hw exp(T (r_hw - m))
    x      = sum_hw p_hw gx_w,        y = sum_hw p_hw gy_h
    dL/ds  = p_hw (gox (gx_w - x) + goy (gy_h - y)),     s = T r
    dL/dz  = T dL/ds [z > 0],         dL/dlog T = sum dL/ds * s

``z`` is read in the conv's channels-last layout (``(N, H, W, C)`` in memory: what oneDNN writes
on the CPU), so no layout copy is made and the 16 channels are the contiguous, vectorised lanes.
Frames are split across threads (``torch.get_num_threads()``); each frame's sums are made by one
thread in a fixed order and the temperature's gradient is summed per frame, then over frames in
order, so the results do not depend on the thread count.

Plain C++17 compiled with the system compiler at first use (about a second; cached beside the
LTC kernel in ``$CAUSALNAV_CACHE_DIR`` or ``~/.cache/causalnav``) and loaded with ``ctypes``.
Where it cannot be built (no compiler, a failed build) :func:`kernel_available` is False, one
``RuntimeWarning`` says why, and the head runs its PyTorch ops: training goes on. float32 CPU
tensors only; any other input takes the PyTorch path.
"""

from __future__ import annotations

import ctypes

import torch
from torch.autograd.function import once_differentiable

from causalnav.models.native import PRELUDE, NativeLibrary

__all__ = ["SOURCE", "fused_keypoints", "kernel_available", "keypoints_eager"]

SOURCE = r"""
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <thread>
#include <vector>

// The per-frame loops are also compiled for AVX2 (8 lanes) and picked at load time where the CPU
// has it (GCC/Clang function multi-versioning on x86-64 Linux); elsewhere the default build.
#if defined(__x86_64__) && defined(__linux__) && (defined(__GNUC__) || defined(__clang__))
#define VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define VECTOR_CLONES
#endif

""" + PRELUDE + r"""
template <typename F>
static void run_frames(int64_t N, int threads, F&& frame) {
  threads = int(std::max<int64_t>(1, std::min<int64_t>(threads, N)));
  if (threads == 1) {
    for (int64_t n = 0; n < N; ++n) frame(n);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      for (int64_t n = N * t / threads; n < N * (t + 1) / threads; ++n) frame(n);
    });
  }
  for (auto& th : pool) th.join();
}

// z (N, H, W, C) in memory (channels-last), gx (W,), gy (H,); writes out (N, C, 2) keypoints,
// mx (N, C) = max_hw relu(z), inv (N, C) = 1 / sum_hw exp(T (relu(z) - mx)).
// One frame, C channels (a compile-time constant: the lanes stay in registers). One pass over
// the frame's rows in memory: each row's max first (from L1), the running sums rescaled when the
// max grows (online softmax), then the row's exp, sum and weighted sums.
template <int C>
VECTOR_CLONES static void forward_frame(const float* z, const float* gx, const float* gy, float T,
                                        int64_t n, int64_t H, int64_t W, float* out, float* mx,
                                        float* inv) {
  const float* zn = z + n * H * W * C;
  float m[C], rm[C], s[C], sx[C], scale[C];
  double S[C], SX[C], SY[C];
  for (int c = 0; c < C; ++c) { m[c] = 0.0f; S[c] = SX[c] = SY[c] = 0.0; }
  for (int64_t h = 0; h < H; ++h) {
    const float* zr = zn + h * W * C;
#pragma omp simd
    for (int c = 0; c < C; ++c) rm[c] = m[c];
    for (int64_t w = 0; w < W; ++w) {
#pragma omp simd
      for (int c = 0; c < C; ++c) rm[c] = zr[w * C + c] > rm[c] ? zr[w * C + c] : rm[c];
    }
#pragma omp simd
    for (int c = 0; c < C; ++c) {
      scale[c] = exp_f32(T * (m[c] - rm[c]));
      m[c] = rm[c];
    }
    for (int c = 0; c < C; ++c) {
      S[c] *= scale[c];
      SX[c] *= scale[c];
      SY[c] *= scale[c];
      s[c] = 0.0f;
      sx[c] = 0.0f;
    }
    for (int64_t w = 0; w < W; ++w) {
      const float g = gx[w];
#pragma omp simd
      for (int c = 0; c < C; ++c) {
        const float v = zr[w * C + c];
        const float r = v > 0.0f ? v : 0.0f;
        const float e = exp_f32(T * (r - m[c]));
        s[c] += e;
        sx[c] += e * g;
      }
    }
    for (int c = 0; c < C; ++c) {
      S[c] += s[c];
      SX[c] += sx[c];
      SY[c] += double(s[c]) * gy[h];
    }
  }
  for (int c = 0; c < C; ++c) {
    const double k = 1.0 / S[c];
    out[(n * C + c) * 2] = float(SX[c] * k);
    out[(n * C + c) * 2 + 1] = float(SY[c] * k);
    mx[n * C + c] = m[c];
    inv[n * C + c] = float(k);
  }
}

extern "C" void keypoints_forward_f32(const float* z, const float* gx, const float* gy, float T,
                                      int64_t N, int64_t H, int64_t W, int64_t C, float* out,
                                      float* mx, float* inv, int threads) {
  if (C != 16) return;  // the caller checks C == 16
  run_frames(N, threads, [&](int64_t n) { forward_frame<16>(z, gx, gy, T, n, H, W, out, mx, inv); });
}

// gout (N, C, 2) = dL/d keypoints; writes gz (N, H, W, C) in memory = dL/dz and glogt (N,) =
// each frame's part of dL/dlog T (summed by the caller in order).
template <int C>
VECTOR_CLONES static void backward_frame(const float* z, const float* gx, const float* gy, float T,
                                         int64_t n, int64_t H, int64_t W, const float* out,
                                         const float* mx, const float* inv, const float* gout,
                                         float* gz, double* glogt) {
  const float* zn = z + n * H * W * C;
  float* gn = gz + n * H * W * C;
  float a[C], b[C], x[C], y[C], m[C], k[C], acc[C];
  for (int c = 0; c < C; ++c) {
    a[c] = gout[(n * C + c) * 2];
    b[c] = gout[(n * C + c) * 2 + 1];
    x[c] = out[(n * C + c) * 2];
    y[c] = out[(n * C + c) * 2 + 1];
    m[c] = mx[n * C + c];
    k[c] = inv[n * C + c];
  }
  double total = 0.0;
  for (int64_t h = 0; h < H; ++h) {
    for (int c = 0; c < C; ++c) acc[c] = 0.0f;
    const float gyh = gy[h];
    for (int64_t w = 0; w < W; ++w) {
      const float* row = zn + (h * W + w) * C;
      float* grow = gn + (h * W + w) * C;
      const float g = gx[w];
#pragma omp simd
      for (int c = 0; c < C; ++c) {
        const float zz = row[c];
        const float r = zz > 0.0f ? zz : 0.0f;
        const float p = exp_f32(T * (r - m[c])) * k[c];
        const float ds = p * (a[c] * (g - x[c]) + b[c] * (gyh - y[c]));
        grow[c] = zz > 0.0f ? ds * T : 0.0f;
        acc[c] += ds * r;
      }
    }
    for (int c = 0; c < C; ++c) total += double(acc[c]);
  }
  glogt[n] = total * T;
}

extern "C" void keypoints_backward_f32(const float* z, const float* gx, const float* gy, float T,
                                       int64_t N, int64_t H, int64_t W, int64_t C,
                                       const float* out, const float* mx, const float* inv,
                                       const float* gout, float* gz, double* glogt, int threads) {
  if (C != 16) return;  // the caller checks C == 16
  run_frames(N, threads, [&](int64_t n) {
    backward_frame<16>(z, gx, gy, T, n, H, W, out, mx, inv, gout, gz, glogt);
  });
}
"""

_f32p, _i64 = ctypes.c_void_p, ctypes.c_int64
#: The channel count the kernel is compiled for (the head's 16); other counts take PyTorch ops.
FUSED_CHANNELS = 16


def _configure(lib: ctypes.CDLL) -> None:
    lib.keypoints_forward_f32.restype = None
    lib.keypoints_forward_f32.argtypes = [_f32p, _f32p, _f32p, ctypes.c_float, _i64, _i64, _i64, _i64,
                                          _f32p, _f32p, _f32p, ctypes.c_int]
    lib.keypoints_backward_f32.restype = None
    lib.keypoints_backward_f32.argtypes = [_f32p, _f32p, _f32p, ctypes.c_float, _i64, _i64, _i64, _i64,
                                           _f32p, _f32p, _f32p, _f32p, _f32p, _f32p, ctypes.c_int]


_NATIVE = NativeLibrary("keypoints", SOURCE, _configure, directory="keypoint_kernel",
                        label="keypoint kernel", stacklevel=4,
                        fallback="fused keypoint kernel unavailable, the keypoint head uses PyTorch "
                                 "ops (same results, slower)")


_build = _NATIVE.build  # compile (unless cached) and load, without the per-process memo
_get_library = _NATIVE.get  # built once per process; None (after one warning) where it cannot be
#: True when the fused kernel is (or can be) built and loaded on this machine.
kernel_available = _NATIVE.available


def keypoints_eager(z: torch.Tensor, log_temperature: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """The reference in PyTorch ops: conv output ``z`` ``(N, C, H, W)`` -> keypoints ``(N, C, 2)``
    (x, y) = the expectation of ``grid`` (``(W,)`` = ``(H,)``, e.g. ``linspace(-1, 1)``) under
    ``softmax(exp(log_temperature) * relu(z))`` over each channel's ``H * W`` pixels."""
    maps = torch.relu(z).contiguous()
    n, c, h, w = maps.shape
    p = torch.softmax(maps.reshape(n, c, h * w) * log_temperature.exp(), dim=-1).reshape(n, c, h, w)
    x = (p.sum(dim=2) * grid).sum(dim=-1)
    y = (p.sum(dim=3) * grid).sum(dim=-1)
    return torch.stack([x, y], dim=-1)


def _threads(n: int) -> int:
    return max(1, min(torch.get_num_threads(), n)) if n >= 4 else 1


class _FusedKeypoints(torch.autograd.Function):
    @staticmethod
    def forward(ctx, z: torch.Tensor, log_temperature: torch.Tensor,  # type: ignore[override]
                grid: torch.Tensor) -> torch.Tensor:
        lib = _NATIVE.loaded()
        assert lib is not None
        n, c, h, w = z.shape
        zc = z.contiguous(memory_format=torch.channels_last)  # the conv's own layout: no copy
        g = grid.detach().contiguous()
        temperature = float(log_temperature.detach().exp())
        out = z.new_empty((n, c, 2))
        mx, inv = z.new_empty((n, c)), z.new_empty((n, c))
        lib.keypoints_forward_f32(zc.data_ptr(), g.data_ptr(), g.data_ptr(), temperature, n, h, w, c,
                                  out.data_ptr(), mx.data_ptr(), inv.data_ptr(), _threads(n))
        ctx.save_for_backward(zc, g, out, mx, inv)
        ctx.temperature = temperature
        return out

    @staticmethod
    @once_differentiable
    def backward(ctx, gout: torch.Tensor) -> tuple[torch.Tensor | None, ...]:  # type: ignore[override]
        lib = _NATIVE.loaded()
        assert lib is not None
        zc, g, out, mx, inv = ctx.saved_tensors
        n, c, h, w = zc.shape
        gout = gout.contiguous()
        gz = torch.empty_like(zc, memory_format=torch.channels_last)
        glogt = torch.empty(n, dtype=torch.float64)
        lib.keypoints_backward_f32(zc.data_ptr(), g.data_ptr(), g.data_ptr(), ctx.temperature, n, h, w, c,
                                   out.data_ptr(), mx.data_ptr(), inv.data_ptr(), gout.data_ptr(),
                                   gz.data_ptr(), glogt.data_ptr(), _threads(n))
        grad_t = glogt.sum().to(gout.dtype).reshape(1) if ctx.needs_input_grad[1] else None
        return gz if ctx.needs_input_grad[0] else None, grad_t, None


def _fusable(z: torch.Tensor, log_temperature: torch.Tensor, grid: torch.Tensor) -> bool:
    return (z.device.type == "cpu" and z.dtype == torch.float32 and z.dim() == 4 and z.shape[1] == FUSED_CHANNELS and z.shape[2] == z.shape[3]
            == grid.shape[0] and log_temperature.dtype == torch.float32 and log_temperature.numel() == 1
            and z.shape[0] > 0 and not torch.jit.is_tracing() and not torch.jit.is_scripting())


def fused_keypoints(z: torch.Tensor, log_temperature: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """:func:`keypoints_eager`'s result (to float rounding: the same sums in another order) through
    the fused kernel where it applies (float32 CPU tensors, a square image, the kernel built),
    else through :func:`keypoints_eager`. Autograd flows to ``z`` and ``log_temperature``."""
    if _fusable(z, log_temperature, grid) and _get_library() is not None:
        return _FusedKeypoints.apply(z, log_temperature, grid)
    return keypoints_eager(z, log_temperature, grid)
