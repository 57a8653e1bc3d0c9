// Regressors of the polynomial fits in the difference basis: columns, normal equations, covariance.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "pem_internal.hpp"

namespace flexid::ident {
namespace {

using detail::Block;

int total_columns(const std::vector<Block>& blocks) {
  int d = 0;
  for (const auto& b : blocks) d += b.count;
  return d;
}

}  // namespace

namespace detail {

// Every estimate is computed in the difference basis, never in the lag basis. At 1 kHz every
// pole of a flexible arm sits near z = 1, so the lagged regressors x(t-1), ..., x(t-n) are
// nearly equal: the column-scaled Jacobian of an ARMAX(6,6,6) of the IST joint loop has
// condition ~2e12 (J^T J: ~1e24, numerically singular, and Gauss-Newton crawls to a point 20 %
// above the noise floor). The same space is spanned by the differences (Delta^k x)(t - lag),
// Delta = 1 - q^-1 (the delta operator of fast-sampling identification, Middleton & Goodwin),
// with condition ~2e5. Column k of a block in that basis is the lag-basis J times M, with
// M(j, k) = (-1)^j binom(k, j), so the lag coefficients are theta = M alpha; M is unit upper
// triangular up to signs, hence exactly invertible.

/// Block-diagonal M for blocks of these sizes.
MatrixXd difference_basis(const std::vector<Block>& blocks) {
  const int d = total_columns(blocks);
  MatrixXd m = MatrixXd::Zero(d, d);
  int o = 0;
  for (const auto& b : blocks) {
    for (int k = 0; k < b.count; ++k) {
      double c = 1.0;  // (-1)^j binom(k, j)
      for (int j = 0; j <= k; ++j) {
        m(o + j, o + k) = c;
        c = -c * (k - j) / (j + 1);
      }
    }
    o += b.count;
  }
  return m;
}

/// J (rows t0..N-1) in the difference basis, into `j` (resized only when its shape changes, so
/// iterations reuse it); `work` holds the signal being differenced. Samples before 0 are zero,
/// as in the lag basis; every block needs t0 >= lag + count - 1 (no sample before 0 is read).
void difference_jacobian(const std::vector<Block>& blocks, int t0, MatrixXd& j, VectorXd& work) {
  const Eigen::Index n = blocks.empty() ? 0 : blocks.front().x().size(), rows = n - t0;
  const int d = total_columns(blocks);
  if (j.rows() != rows || j.cols() != d) j.resize(rows, d);
  int c = 0;
  for (const auto& b : blocks) {
    if (b.count == 0) continue;
    work = b.x();
    for (int k = 0; k < b.count; ++k) {
      j.col(c + k) = b.sign * work.segment(t0 - b.lag, rows);
      for (Eigen::Index i = n - 1; i >= 1; --i) work(i) -= work(i - 1);  // Delta, in place
    }
    c += b.count;
  }
}

/// J^T J and J^T r of the difference-basis J (rows t0..N-1; r has N - t0 entries) without
/// forming J: it is built and multiplied out kRows rows at a time in `chunk`, each block's
/// differences taken on a window of its signal in `window`. Both are reused across calls, so an
/// iteration touches no new memory (a whole 64k x 16 J would be 8 MB of fresh pages per fit).
void difference_normal_equations(const std::vector<Block>& blocks, int t0,
                                 const Eigen::Ref<const VectorXd>& r, MatrixXd& gram,
                                 VectorXd& grad, NormalEquationsWorkspace& ws) {
  const Eigen::Index n = blocks.empty() ? 0 : blocks.front().x().size(), rows = n - t0;
  const int d = total_columns(blocks);
  gram.setZero(d, d);
  grad.setZero(d);
  const Eigen::Index chunk_rows = NormalEquationsWorkspace::kRows;
  for (Eigen::Index first = 0; first < rows; first += chunk_rows) {
    const Eigen::Index m = std::min(chunk_rows, rows - first);
    // The chunk is a view on storage that only grows: the same thread's fits of other column
    // counts reuse it.
    if (ws.chunk_storage.size() < chunk_rows * d) ws.chunk_storage.resize(chunk_rows * d);
    Eigen::Map<MatrixXd> chunk(ws.chunk_storage.data(), chunk_rows, d);
    int c = 0;
    for (const auto& b : blocks) {
      if (b.count == 0) continue;
      // Rows first..first+m-1 are samples t = t0 + first + i; column k is (Delta^k x)(t - lag),
      // which reads x back to t - lag - (count - 1) >= 0.
      const Eigen::Index lead = b.count - 1, start = t0 + first - b.lag - lead, len = m + lead;
      // Two halves of one buffer, sized once: each difference is taken out of place from one
      // into the other, a loop without a carried dependency that the compiler vectorizes.
      if (ws.window.size() < 2 * len) ws.window.resize(2 * (chunk_rows + lead));
      double* cur = ws.window.data();
      double* nxt = cur + ws.window.size() / 2;
      const double* x = b.x().data() + start;
      std::copy(x, x + len, cur);
      for (int k = 0; k < b.count; ++k) {
        chunk.col(c + k).head(m) = b.sign * Eigen::Map<const VectorXd>(cur + lead, m);
        if (k + 1 < b.count) {
          const double* __restrict from = cur;
          double* __restrict to = nxt;
          for (Eigen::Index i = 1; i < len; ++i) to[i] = from[i] - from[i - 1];
          std::swap(cur, nxt);
        }
      }
      c += b.count;
    }
    const auto j = chunk.topRows(m);
    gram_update(j, gram);
    grad.noalias() += j.transpose() * r.segment(first, m);
  }
  gram.triangularView<Eigen::StrictlyUpper>() = gram.transpose();
}

NormalEquationsWorkspace& NormalEquationsWorkspace::for_this_thread() {
  thread_local NormalEquationsWorkspace ws;
  return ws;
}

SignalScratch& SignalScratch::for_this_thread() {
  thread_local SignalScratch s;
  return s;
}

void SignalScratch::release_if_large() {
  VectorXd* all[] = {&yf,     &uf,   &ef,      &e, &e_t, &work,     &sm_y,        &sm_u,
                     &sm_sim, &ehat, &start_e, &u, &y,   &report_e, &report_yhat, &report_sim};
  Eigen::Index bytes = 0;
  for (const VectorXd* v : all) bytes += v->size() * static_cast<Eigen::Index>(sizeof(double));
  if (bytes > kKeepBytes) {
    for (VectorXd* v : all) v->resize(0);
  }
}

/// Solves (G + mu diag(G)) x = rhs with Jacobi scaling; false when not positive definite.
bool solve_scaled(const MatrixXd& g, const VectorXd& rhs, double mu, VectorXd& x) {
  const Eigen::Index d = g.rows();
  VectorXd scale(d);
  for (Eigen::Index i = 0; i < d; ++i) scale(i) = g(i, i) > 0.0 ? 1.0 / std::sqrt(g(i, i)) : 1.0;
  MatrixXd h = scale.asDiagonal() * g * scale.asDiagonal();
  h.diagonal().array() += mu;
  Eigen::LLT<MatrixXd> llt(h);
  if (llt.info() != Eigen::Success) return false;
  x = scale.asDiagonal() * llt.solve(scale.asDiagonal() * rhs);
  return x.allFinite();
}

/// Reciprocal condition estimate of the Jacobi-scaled Gram matrix (eigenvalue ratio).
double scaled_rcond(const MatrixXd& g) {
  const Eigen::Index d = g.rows();
  if (d == 0) return 1.0;
  VectorXd scale(d);
  for (Eigen::Index i = 0; i < d; ++i) scale(i) = g(i, i) > 0.0 ? 1.0 / std::sqrt(g(i, i)) : 1.0;
  const MatrixXd h = scale.asDiagonal() * g * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<MatrixXd> es(h, Eigen::EigenvaluesOnly);
  const double mx = es.eigenvalues().maxCoeff();
  return mx > 0.0 ? std::max(0.0, es.eigenvalues().minCoeff()) / mx : 0.0;
}

/// sigma^2 M G^-1 M^T (scaled); infinity everywhere when G is singular.
MatrixXd covariance_from_information(const Information& info, double sigma2) {
  const MatrixXd& g = info.gram;
  const Eigen::Index d = g.rows();
  VectorXd scale(d);
  for (Eigen::Index i = 0; i < d; ++i) scale(i) = g(i, i) > 0.0 ? 1.0 / std::sqrt(g(i, i)) : 1.0;
  const MatrixXd h = scale.asDiagonal() * g * scale.asDiagonal();
  Eigen::LDLT<MatrixXd> ldlt(h);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 0.0).all()) {
    return MatrixXd::Constant(d, d, std::numeric_limits<double>::infinity());
  }
  const MatrixXd inv = ldlt.solve(MatrixXd::Identity(d, d));
  const MatrixXd w = info.basis * scale.asDiagonal();
  return sigma2 * w * inv * w.transpose();
}

}  // namespace detail
}  // namespace flexid::ident
