"""C++ source of the fused LTC kernel (compiled at first use by :mod:`.ltc_kernel`).

Plain C++17 with no torch headers, exported with C linkage for ``ctypes``: ``ltc_forward_f32``,
``ltc_backward_f32`` and the ``f64`` twins. Kept in a Python module so it ships in the wheel.
Batch elements are independent and are split across ``std::thread`` workers; parameter
gradients are summed per worker in double precision, then across workers in a fixed order.
"""

SOURCE = r"""
#include <cmath>
#include <cstdint>
#include <cstring>
#include <thread>
#include <vector>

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

// sig[s] = sigmoid(sigma[s] * (v[src[s]] - mu[s])) for s < n (z is scratch).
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
