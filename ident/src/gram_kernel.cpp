// The Gram-matrix update of the chunked normal equations (difference_normal_equations), the
// floating-point bulk of every prediction-error fit: ~N d^2 / 2 multiply-adds per call.
#include <cstring>

#include "pem_internal.hpp"

// The 32-byte vector type is passed only between always-inline helpers, so the ABI note gcc
// gives for it (an AVX argument without AVX enabled) concerns no call that is made.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace flexid::ident::detail {
namespace {

// Four doubles in GCC's vector extension: one AVX register in the x86-64-v3 clone below, two
// SSE2 registers in the portable one (the compiler lowers the same source to each).
typedef double V4 __attribute__((vector_size(32)));

// always_inline: helpers built for the baseline are inlined into each clone and so compiled for
// its instruction set.
[[gnu::always_inline]] inline V4 load4(const double* p) {
  V4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

[[gnu::always_inline]] inline double sum4(V4 v) { return (v[0] + v[2]) + (v[1] + v[3]); }

[[gnu::always_inline]] inline double dot(const double* a, const double* b, Eigen::Index m) {
  const Eigen::Index m4 = m - m % 4;
  V4 s = {0.0, 0.0, 0.0, 0.0};
  for (Eigen::Index i = 0; i < m4; i += 4) s += load4(a + i) * load4(b + i);
  double t = sum4(s);
  for (Eigen::Index i = m4; i < m; ++i) t += a[i] * b[i];
  return t;
}

/// G(lower) += J^T J for J (m x d, column-major, leading dimension ld): 2 x 2 blocks of column
/// dot products, each pair of column loads shared by four products. Built twice, for x86-64-v3
/// (AVX2 + FMA, chosen at load time where the CPU has them) and for the portable baseline, so the
/// default build stays portable and still uses the machine.
__attribute__((target_clones("arch=x86-64-v3", "default"))) void dot_block_update(
    const double* j, Eigen::Index ld, Eigen::Index m, Eigen::Index d, double* g) {
  const Eigen::Index m4 = m - m % 4;
  Eigen::Index k = 0;
  for (; k + 1 < d; k += 2) {
    const double* a0 = j + k * ld;
    const double* a1 = a0 + ld;
    for (Eigen::Index l = 0; l < k; l += 2) {
      const double* b0 = j + l * ld;
      const double* b1 = b0 + ld;
      V4 s00 = {0.0, 0.0, 0.0, 0.0}, s01 = s00, s10 = s00, s11 = s00;
      for (Eigen::Index i = 0; i < m4; i += 4) {
        const V4 x0 = load4(a0 + i), x1 = load4(a1 + i), y0 = load4(b0 + i), y1 = load4(b1 + i);
        s00 += x0 * y0;
        s01 += x0 * y1;
        s10 += x1 * y0;
        s11 += x1 * y1;
      }
      double t00 = sum4(s00), t01 = sum4(s01), t10 = sum4(s10), t11 = sum4(s11);
      for (Eigen::Index i = m4; i < m; ++i) {
        t00 += a0[i] * b0[i];
        t01 += a0[i] * b1[i];
        t10 += a1[i] * b0[i];
        t11 += a1[i] * b1[i];
      }
      g[k + l * d] += t00;
      g[k + (l + 1) * d] += t01;
      g[k + 1 + l * d] += t10;
      g[k + 1 + (l + 1) * d] += t11;
    }
    // The diagonal 2 x 2 block: three products.
    g[k + k * d] += dot(a0, a0, m);
    g[k + 1 + k * d] += dot(a1, a0, m);
    g[k + 1 + (k + 1) * d] += dot(a1, a1, m);
  }
  if (k < d) {  // odd d: the last column against every column
    const double* a = j + k * ld;
    for (Eigen::Index l = 0; l <= k; ++l) g[k + l * d] += dot(a, j + l * ld, m);
  }
}

bool has_avx2_fma() {
  static const bool yes = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
}

}  // namespace

void gram_update(const Eigen::Ref<const MatrixXd, 0, Eigen::OuterStride<>>& j, MatrixXd& gram) {
  const Eigen::Index d = j.cols();
  // Measured on 2048-row chunks (docs/benchmarks.md): the blocked dot products are 1.8x
  // (d = 16) and 5.5x (d = 40) faster than Eigen's rankUpdate with AVX2 + FMA; in the portable
  // SSE2 code they win only from about two dozen columns, below which Eigen's kernel is faster.
  if (has_avx2_fma() || d >= 24) {
    dot_block_update(j.data(), j.outerStride(), j.rows(), d, gram.data());
  } else {
    gram.selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
  }
}

}  // namespace flexid::ident::detail
