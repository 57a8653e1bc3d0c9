// The Gram-matrix update of the chunked normal equations (difference_normal_equations), the
// floating-point bulk of every prediction-error fit: ~N d^2 / 2 multiply-adds per call.
#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>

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

/// G(lower) += J^T J for J (m x d, column-major, leading dimension ld), in blocks of 4 x 2
/// column dot products (eight accumulators; six column loads feed eight multiply-adds) over
/// row blocks of kRowBlock, so the columns a block reads stay in L1. Built twice, for x86-64-v3
/// (AVX2 + FMA, chosen at load time where the CPU has them) and for the portable baseline, so
/// the default build stays portable and still uses the machine. The strictly upper triangle is
/// not written.
__attribute__((target_clones("arch=x86-64-v3", "default"))) void dot_block_update(
    const double* j, Eigen::Index ld, Eigen::Index m, Eigen::Index d, double* g) {
  constexpr Eigen::Index kRowBlock = 256;
  for (Eigen::Index r0 = 0; r0 < m; r0 += kRowBlock) {
    const Eigen::Index mr = std::min(kRowBlock, m - r0), m4 = mr - mr % 4;
    Eigen::Index k = 0;
    for (; k + 3 < d; k += 4) {
      const double* a[4] = {j + k * ld + r0, j + (k + 1) * ld + r0, j + (k + 2) * ld + r0,
                            j + (k + 3) * ld + r0};
      for (Eigen::Index l = 0; l < k + 4; l += 2) {
        const double* b0 = j + l * ld + r0;
        const double* b1 = b0 + ld;
        V4 s[4][2] = {};
        for (Eigen::Index i = 0; i < m4; i += 4) {
          const V4 y0 = load4(b0 + i), y1 = load4(b1 + i);
          for (int q = 0; q < 4; ++q) {
            const V4 x = load4(a[q] + i);
            s[q][0] += x * y0;
            s[q][1] += x * y1;
          }
        }
        for (int q = 0; q < 4; ++q) {
          double t0 = sum4(s[q][0]), t1 = sum4(s[q][1]);
          for (Eigen::Index i = m4; i < mr; ++i) {
            t0 += a[q][i] * b0[i];
            t1 += a[q][i] * b1[i];
          }
          const Eigen::Index row = k + q;
          if (l <= row) g[row + l * d] += t0;
          if (l + 1 <= row) g[row + (l + 1) * d] += t1;
        }
      }
    }
    for (; k < d; ++k) {  // the last d % 4 columns against every column up to the diagonal
      const double* a = j + k * ld + r0;
      for (Eigen::Index l = 0; l <= k; ++l) g[k + l * d] += dot(a, j + l * ld + r0, mr);
    }
  }
}

bool has_avx2_fma() {
  static const bool yes = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
}

}  // namespace

void gram_update(const Eigen::Ref<const MatrixXd, 0, Eigen::OuterStride<>>& j, MatrixXd& gram) {
  const Eigen::Index d = j.cols();
  if (gram.rows() != d || gram.cols() != d) {
    throw std::logic_error("gram_update: gram must be " + std::to_string(d) + " x " +
                           std::to_string(d));
  }
  // On 2048-row chunks (bench_ident BM_GramChunk, docs/benchmarks.md) the blocked dot products
  // beat Eigen's rankUpdate with AVX2 + FMA at every width measured; in portable SSE2 code a
  // first 2 x 2 version won only from about two dozen columns (1.5x slower at 16, 2.2x faster
  // at 40), so below that Eigen's kernel stays.
  if (has_avx2_fma() || d >= 24) {
    dot_block_update(j.data(), j.outerStride(), j.rows(), d, gram.data());
  } else {
    gram.selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
  }
}

}  // namespace flexid::ident::detail
