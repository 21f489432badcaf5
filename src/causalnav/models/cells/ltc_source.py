"""C++ source of the fused LTC kernel (compiled at first use by :mod:`.ltc_kernel`).

Plain C++17 with no torch headers, exported with C linkage for ``ctypes``: ``ltc_forward_f32``,
``ltc_backward_f32`` and the ``f64`` twins. Kept in a Python module so it ships in the wheel.
Inside, the batch is the innermost (lane) dimension, so every loop over a synapse or a neuron
runs over contiguous batch lanes and vectorises. Batch elements are independent and are split
across ``std::thread`` workers; parameter gradients are summed per worker in double precision,
then across workers in a fixed order. ``exp_f32`` comes from :data:`causalnav.models.native.PRELUDE`.
"""

from causalnav.models.native import PRELUDE

SOURCE = r"""
#include <cmath>
#include <cstdint>
#include <cstring>
#include <thread>
#include <vector>
""" + PRELUDE + r"""

// Layout. Inputs from torch are batch-major and contiguous: u (B,T,F) mapped inputs,
// cmt (B,T,N), v0 (B,N), g_h (B,T,N); per-neuron glv, gl (N); sensory synapses
// ssrc -> sdst with sw, smu, ssigma, serev (K); recurrent synapses src -> dst with w, mu,
// sigma, erev (S). Inside, every quantity is stored lane-minor ([..][b]) so the loops over
// the batch lanes are contiguous and vectorise. The tape written by forward for backward:
// vs, den (T,U,N,B) = state and denominator (with eps) after/at every unfold,
// ssig (T,K,B) and sig (T,U,S,B) = the sensory and recurrent sigmoids.

static inline float exp_any(float x) { return exp_f32(x); }
static inline double exp_any(double x) { return std::exp(x); }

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
struct Tape {
  R *vs, *den, *ssig, *sig;
};

// Lanes [b0, b1) of batch; L = b1 - b0. Row r of a lane-minor tape array starts at r*B + b0.
template <typename R>
static void forward_range(const Problem<R>& p, const Tape<R>& tp, int64_t b0, int64_t b1,
                          R* h_out) {
  const int64_t B = p.B, T = p.T, F = p.F, N = p.N, U = p.U, K = p.K, S = p.S, L = b1 - b0;
  std::vector<R> ut(F * L), cmt(N * L), numS(N * L), denS(N * L), v(N * L), num(N * L),
      den(N * L);
  for (int64_t j = 0; j < N; ++j)
    for (int64_t l = 0; l < L; ++l) v[j * L + l] = p.v0[(b0 + l) * N + j];
  for (int64_t t = 0; t < T; ++t) {
    for (int64_t l = 0; l < L; ++l) {
      const R* ub = p.u + ((b0 + l) * T + t) * F;
      const R* cb = p.cmt + ((b0 + l) * T + t) * N;
      for (int64_t f = 0; f < F; ++f) ut[f * L + l] = ub[f];
      for (int64_t j = 0; j < N; ++j) cmt[j * L + l] = cb[j];
    }
    std::fill(numS.begin(), numS.end(), R(0));
    std::fill(denS.begin(), denS.end(), R(0));
    for (int64_t k = 0; k < K; ++k) {
      R* __restrict sg = tp.ssig + (t * K + k) * B + b0;
      const R* __restrict x = ut.data() + p.ssrc[k] * L;
      R* __restrict ns = numS.data() + p.sdst[k] * L;
      R* __restrict ds = denS.data() + p.sdst[k] * L;
      const R sig_k = p.ssigma[k], mu_k = p.smu[k], w_k = p.sw[k], e_k = p.serev[k];
#pragma omp simd
      for (int64_t l = 0; l < L; ++l) {
        const R s = R(1) / (R(1) + exp_any(-sig_k * (x[l] - mu_k)));
        sg[l] = s;
        ns[l] += w_k * s * e_k;
        ds[l] += w_k * s;
      }
    }
    for (int64_t u = 0; u < U; ++u) {
      for (int64_t j = 0; j < N; ++j) {
        const R glv = p.glv[j], gl = p.gl[j];
#pragma omp simd
        for (int64_t l = 0; l < L; ++l) {
          const int64_t q = j * L + l;
          num[q] = cmt[q] * v[q] + glv + numS[q];
          den[q] = cmt[q] + gl + denS[q];
        }
      }
      for (int64_t s = 0; s < S; ++s) {
        R* __restrict sg = tp.sig + ((t * U + u) * S + s) * B + b0;
        const R* __restrict x = v.data() + p.src[s] * L;
        R* __restrict nm = num.data() + p.dst[s] * L;
        R* __restrict dn = den.data() + p.dst[s] * L;
        const R sig_s = p.sigma[s], mu_s = p.mu[s], w_s = p.w[s], e_s = p.erev[s];
#pragma omp simd
        for (int64_t l = 0; l < L; ++l) {
          const R g = R(1) / (R(1) + exp_any(-sig_s * (x[l] - mu_s)));
          sg[l] = g;
          nm[l] += w_s * g * e_s;
          dn[l] += w_s * g;
        }
      }
      for (int64_t j = 0; j < N; ++j) {
        R* __restrict vs = tp.vs + ((t * U + u) * N + j) * B + b0;
        R* __restrict dd = tp.den + ((t * U + u) * N + j) * B + b0;
#pragma omp simd
        for (int64_t l = 0; l < L; ++l) {
          const int64_t q = j * L + l;
          const R d = den[q] + p.eps;
          v[q] = num[q] / d;
          vs[l] = v[q];
          dd[l] = d;
        }
      }
    }
    for (int64_t l = 0; l < L; ++l) {
      R* hb = h_out + ((b0 + l) * T + t) * N;
      for (int64_t j = 0; j < N; ++j) hb[j] = v[j * L + l];
    }
  }
}

// Parameter gradients of one batch range, accumulated in double.
struct Accum {
  std::vector<double> glv, gl, sw, smu, ssigma, serev, w, mu, sigma, erev;
  Accum(int64_t N, int64_t K, int64_t S)
      : glv(N), gl(N), sw(K), smu(K), ssigma(K), serev(K), w(S), mu(S), sigma(S), erev(S) {}
};

template <typename R>
static inline double lane_sum(const R* x, int64_t L) {
  double total = 0.0;
  for (int64_t l = 0; l < L; ++l) total += double(x[l]);
  return total;
}

// Writes g_u (B,T,F), g_cmt (B,T,N), g_v0 (B,N) for lanes [b0, b1); adds parameter
// gradients to acc.
template <typename R>
static void backward_range(const Problem<R>& p, const Tape<R>& tp, int64_t b0, int64_t b1,
                           const R* g_h, R* g_u, R* g_cmt, R* g_v0, Accum& acc) {
  const int64_t B = p.B, T = p.T, F = p.F, N = p.N, U = p.U, K = p.K, S = p.S, L = b1 - b0;
  std::vector<R> ut(F * L), cmt(N * L), gv(N * L), gv_new(N * L), gnum(N * L), gden(N * L),
      gnumS(N * L), gdenS(N * L), gcmt(N * L), gu(F * L), vin0(N * L), tmp(4 * L);
  for (int64_t j = 0; j < N; ++j)
    for (int64_t l = 0; l < L; ++l) vin0[j * L + l] = p.v0[(b0 + l) * N + j];
  std::fill(gv.begin(), gv.end(), R(0));
  for (int64_t t = T - 1; t >= 0; --t) {
    for (int64_t l = 0; l < L; ++l) {
      const int64_t bt = (b0 + l) * T + t;
      for (int64_t f = 0; f < F; ++f) ut[f * L + l] = p.u[bt * F + f];
      for (int64_t j = 0; j < N; ++j) {
        cmt[j * L + l] = p.cmt[bt * N + j];
        gv[j * L + l] += g_h[bt * N + j];
      }
    }
    std::fill(gnumS.begin(), gnumS.end(), R(0));
    std::fill(gdenS.begin(), gdenS.end(), R(0));
    std::fill(gcmt.begin(), gcmt.end(), R(0));
    std::fill(gu.begin(), gu.end(), R(0));
    for (int64_t u = U - 1; u >= 0; --u) {
      // State entering this unfold: lane-minor rows with stride `vstride` between neurons.
      const R* vin;
      int64_t vstride;
      if (u > 0) { vin = tp.vs + (t * U + u - 1) * N * B + b0; vstride = B; }
      else if (t > 0) { vin = tp.vs + ((t - 1) * U + U - 1) * N * B + b0; vstride = B; }
      else { vin = vin0.data(); vstride = L; }
      for (int64_t j = 0; j < N; ++j) {
        const R* __restrict vo = tp.vs + ((t * U + u) * N + j) * B + b0;
        const R* __restrict dd = tp.den + ((t * U + u) * N + j) * B + b0;
        const R* __restrict vi = vin + j * vstride;
        R* __restrict gvj = gv.data() + j * L;
        R* __restrict gn = gnum.data() + j * L;
        R* __restrict gd = gden.data() + j * L;
        R* __restrict gnew = gv_new.data() + j * L;
        R* __restrict gc = gcmt.data() + j * L;
        R* __restrict gns = gnumS.data() + j * L;
        R* __restrict gds = gdenS.data() + j * L;
        const R* __restrict cm = cmt.data() + j * L;
#pragma omp simd
        for (int64_t l = 0; l < L; ++l) {
          gn[l] = gvj[l] / dd[l];
          gd[l] = -gvj[l] * vo[l] / dd[l];
          gc[l] += gn[l] * vi[l] + gd[l];
          gns[l] += gn[l];
          gds[l] += gd[l];
          gnew[l] = gn[l] * cm[l];
        }
        acc.glv[j] += lane_sum(gn, L);
        acc.gl[j] += lane_sum(gd, L);
      }
      for (int64_t s = 0; s < S; ++s) {
        const int64_t i = p.src[s], j = p.dst[s];
        const R* __restrict sg = tp.sig + ((t * U + u) * S + s) * B + b0;
        const R* __restrict vi = vin + i * vstride;
        const R* __restrict gn = gnum.data() + j * L;
        const R* __restrict gd = gden.data() + j * L;
        R* __restrict gnew = gv_new.data() + i * L;
        const R w_s = p.w[s], mu_s = p.mu[s], sig_s = p.sigma[s], e_s = p.erev[s];
        R a_e = 0, a_w = 0, a_sigma = 0, a_mu = 0;
#pragma omp simd reduction(+ : a_e, a_w, a_sigma, a_mu)
        for (int64_t l = 0; l < L; ++l) {
          const R ga = gn[l] * e_s + gd[l];
          a_e += gn[l] * w_s * sg[l];
          a_w += ga * sg[l];
          const R gz = ga * w_s * sg[l] * (R(1) - sg[l]);
          a_sigma += gz * (vi[l] - mu_s);
          a_mu -= gz * sig_s;
          gnew[l] += gz * sig_s;
        }
        acc.erev[s] += a_e;
        acc.w[s] += a_w;
        acc.sigma[s] += a_sigma;
        acc.mu[s] += a_mu;
      }
      std::swap(gv, gv_new);
    }
    for (int64_t k = 0; k < K; ++k) {
      const int64_t i = p.ssrc[k], j = p.sdst[k];
      const R* __restrict sg = tp.ssig + (t * K + k) * B + b0;
      const R* __restrict x = ut.data() + i * L;
      const R* __restrict gn = gnumS.data() + j * L;
      const R* __restrict gd = gdenS.data() + j * L;
      R* __restrict gx = gu.data() + i * L;
      const R w_k = p.sw[k], mu_k = p.smu[k], sig_k = p.ssigma[k], e_k = p.serev[k];
      R a_e = 0, a_w = 0, a_sigma = 0, a_mu = 0;
#pragma omp simd reduction(+ : a_e, a_w, a_sigma, a_mu)
      for (int64_t l = 0; l < L; ++l) {
        const R ga = gn[l] * e_k + gd[l];
        a_e += gn[l] * w_k * sg[l];
        a_w += ga * sg[l];
        const R gz = ga * w_k * sg[l] * (R(1) - sg[l]);
        a_sigma += gz * (x[l] - mu_k);
        a_mu -= gz * sig_k;
        gx[l] += gz * sig_k;
      }
      acc.serev[k] += a_e;
      acc.sw[k] += a_w;
      acc.ssigma[k] += a_sigma;
      acc.smu[k] += a_mu;
    }
    for (int64_t l = 0; l < L; ++l) {
      const int64_t bt = (b0 + l) * T + t;
      for (int64_t f = 0; f < F; ++f) g_u[bt * F + f] = gu[f * L + l];
      for (int64_t j = 0; j < N; ++j) g_cmt[bt * N + j] = gcmt[j * L + l];
    }
  }
  for (int64_t j = 0; j < N; ++j)
    for (int64_t l = 0; l < L; ++l) g_v0[(b0 + l) * N + j] = gv[j * L + l];
}

template <typename Fn>
static void parallel(int64_t B, int64_t threads, Fn fn) {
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

// tape: vs, den, ssig, sig (written here); h_out (B,T,N): the state after each step.
template <typename R>
static void forward(const int64_t* dims, const void* const* ptr, double eps, int64_t threads,
                    R* const* tape, R* h_out) {
  const Problem<R> p = make<R>(dims, ptr, eps);
  const Tape<R> tp{tape[0], tape[1], tape[2], tape[3]};
  parallel(p.B, threads,
           [&](int64_t, int64_t b0, int64_t b1) { forward_range(p, tp, b0, b1, h_out); });
}

// grads: g_u, g_cmt, g_v0, then g_glv, g_gl (N), g_sw, g_smu, g_ssigma, g_serev (K),
// g_w, g_mu, g_sigma, g_erev (S); the first three are fully written, the rest assigned.
template <typename R>
static void backward(const int64_t* dims, const void* const* ptr, double eps, int64_t threads,
                     R* const* tape, const R* g_h, R* const* g) {
  const Problem<R> p = make<R>(dims, ptr, eps);
  const Tape<R> tp{tape[0], tape[1], tape[2], tape[3]};
  const int64_t n = threads < 1 ? 1 : (threads > p.B ? p.B : threads);
  std::vector<Accum> acc(n, Accum(p.N, p.K, p.S));
  parallel(p.B, n, [&](int64_t k, int64_t b0, int64_t b1) {
    backward_range(p, tp, b0, b1, g_h, g[0], g[1], g[2], acc[k]);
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
                                     int64_t n, R* const* tape, R* h_out) {                     \
    forward<R>(d, p, e, n, tape, h_out);                                                        \
  }                                                                                             \
  extern "C" void ltc_backward_##NAME(const int64_t* d, const void* const* p, double e,       \
                                      int64_t n, R* const* tape, const R* gh, R* const* g) {    \
    backward<R>(d, p, e, n, tape, gh, g);                                                       \
  }
EXPORT(float, f32)
EXPORT(double, f64)
"""
