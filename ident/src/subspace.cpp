#include "flexid/ident/subspace.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "flexid/ident/detail/n4sid_factorization.hpp"

namespace flexid::ident {
namespace {

std::string num(double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

int ceil_div(int a, int b) { return (a + b - 1) / b; }

// Sizes, finiteness and excitation of (u, Y); the RMS of each column.
void check_data(const Eigen::Ref<const Eigen::MatrixXd>& u,
                const Eigen::Ref<const Eigen::MatrixXd>& y, Eigen::VectorXd& su,
                Eigen::VectorXd& sy) {
  if (u.cols() < 1) throw std::invalid_argument("u: expected at least one input column, got 0");
  if (y.cols() < 1) throw std::invalid_argument("Y: expected at least one output column, got 0");
  if (u.rows() != y.rows()) {
    throw std::invalid_argument("u and Y: expected the same number of samples (rows), got " +
                                std::to_string(u.rows()) + " and " + std::to_string(y.rows()));
  }
  for (const auto* m : {&u, &y}) {
    const char* name = m == &u ? "u" : "Y";
    for (Eigen::Index c = 0; c < m->cols(); ++c) {
      for (Eigen::Index r = 0; r < m->rows(); ++r) {
        if (!std::isfinite((*m)(r, c))) {
          throw std::invalid_argument(std::string(name) + ": expected finite samples, got " +
                                      num((*m)(r, c)) + " at sample " + std::to_string(r) +
                                      ", column " + std::to_string(c));
        }
      }
    }
  }
  const double n = static_cast<double>(std::max<Eigen::Index>(u.rows(), 1));
  su = (u.colwise().squaredNorm().array() / n).sqrt().transpose();
  sy = (y.colwise().squaredNorm().array() / n).sqrt().transpose();
  for (Eigen::Index c = 0; c < u.cols(); ++c) {
    if (!(su(c) > 0.0)) {
      throw std::invalid_argument("u: input column " + std::to_string(c) +
                                  " is zero (expected an exciting input)");
    }
  }
  for (Eigen::Index c = 0; c < y.cols(); ++c) {
    const double range = y.col(c).maxCoeff() - y.col(c).minCoeff();
    if (!(range > 0.0)) {
      throw std::invalid_argument("Y: output column " + std::to_string(c) +
                                  " is constant (expected a varying output; the fit % is "
                                  "undefined)");
    }
  }
}

// Least squares min ||Phi theta - y|| accumulated block by block: R and Q^T y of the rows seen
// so far (Householder QR of [R, Q^T y; Phi_block, y_block]), then a complete orthogonal
// decomposition of the column-scaled R for the (minimum-norm) solution. The stacked matrix is
// one buffer sized for the largest block (max_rows), reused by every add.
class IncrementalLeastSquares {
 public:
  IncrementalLeastSquares(Eigen::Index q, Eigen::Index max_rows)
      : q_(q), r_(Eigen::MatrixXd::Zero(q + 1, q + 1)), work_(q + 1 + max_rows, q + 1) {}

  void add(const Eigen::Ref<const Eigen::MatrixXd>& phi,
           const Eigen::Ref<const Eigen::VectorXd>& y) {
    const Eigen::Index rows = q_ + 1 + phi.rows();
    work_.topRows(q_ + 1) = r_;
    work_.block(q_ + 1, 0, phi.rows(), q_) = phi;
    work_.block(q_ + 1, q_, phi.rows(), 1) = y;
    Eigen::Ref<Eigen::MatrixXd> m = work_.topRows(rows);
    Eigen::HouseholderQR<Eigen::Ref<Eigen::MatrixXd>> qr(m);
    r_ = m.topRows(q_ + 1).triangularView<Eigen::Upper>();
  }

  // theta and the numerical rank.
  Eigen::VectorXd solve(int* rank) const {
    const Eigen::MatrixXd r = r_.topLeftCorner(q_, q_);
    Eigen::VectorXd scale = r.colwise().norm().transpose();
    for (Eigen::Index i = 0; i < scale.size(); ++i) {
      if (!(scale(i) > 0.0)) scale(i) = 1.0;
    }
    const Eigen::MatrixXd rs = r * scale.cwiseInverse().asDiagonal();
    // The threshold is set before compute: the decomposition builds its Z reflectors for the
    // rank it finds then, and solve() uses the rank at the current threshold. Set afterwards
    // (as this did before), a rank below the default threshold's made solve() apply reflectors
    // that were never computed (uninitialised memory: results that changed from run to run in
    // rank-deficient cases, e.g. the closed-loop test's sinusoidal reference).
    Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(rs.rows(), rs.cols());
    cod.setThreshold(1e-11);
    cod.compute(rs);
    const Eigen::VectorXd z = cod.solve(Eigen::VectorXd(r_.col(q_).head(q_)));
    if (rank) *rank = static_cast<int>(cod.rank());
    return z.cwiseQuotient(scale);
  }

 private:
  Eigen::Index q_;
  Eigen::MatrixXd r_;
  Eigen::MatrixXd work_;  // [R, Q^T y; Phi_block, y_block]
};

constexpr Eigen::Index kBlockSamples = 1024;

// Rows 2 s (m + p) of the Hankel matrix the default horizon aims at (docs/identification.md).
constexpr int kDefaultHankelRows = 360;

// Simulated output of (A, B, C, D) from x0 (scaled or not: the caller's units).
Eigen::MatrixXd simulate(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                         const Eigen::MatrixXd& c, const Eigen::MatrixXd& d,
                         const Eigen::VectorXd& x0, const Eigen::Ref<const Eigen::MatrixXd>& u) {
  // Coefficient-based (lazy) products into preallocated vectors: no allocation per sample.
  Eigen::MatrixXd y(u.rows(), c.rows());
  Eigen::VectorXd x = x0, x_next(x0.size()), ut(u.cols()), yt(c.rows());
  for (Eigen::Index t = 0; t < u.rows(); ++t) {
    ut = u.row(t).transpose();
    yt.noalias() = c.lazyProduct(x);
    yt.noalias() += d.lazyProduct(ut);
    y.row(t) = yt.transpose();
    x_next.noalias() = a.lazyProduct(x);
    x_next.noalias() += b.lazyProduct(ut);
    x.swap(x_next);
  }
  return y;
}

// B, D (when estimate_d) and x0 by linear least squares on the simulation error of every
// output; all in the caller's (scaled) units. rows of the regressor: (t, output r).
void fit_b_d_x0(const Eigen::MatrixXd& a, const Eigen::MatrixXd& c,
                const Eigen::Ref<const Eigen::MatrixXd>& u,
                const Eigen::Ref<const Eigen::MatrixXd>& y, bool estimate_b, bool estimate_d,
                Eigen::MatrixXd& b, Eigen::MatrixXd& d, Eigen::VectorXd& x0, int* rank) {
  const Eigen::Index n = a.rows(), m = u.cols(), p = c.rows(), N = u.rows();
  const Eigen::Index nb = estimate_b ? n * m : 0, nd = estimate_d ? p * m : 0;
  const Eigen::Index q = nb + nd + n;
  // Known part of the response (B and D fixed when not estimated); none (exactly zero, not
  // simulated) when the fixed B and D are zero, as fit_n4sid's D = 0 with B estimated.
  const bool known_b = !estimate_b && !b.isZero(0.0), known_d = !estimate_d && !d.isZero(0.0);
  Eigen::MatrixXd known;
  if (known_b || known_d) {
    const Eigen::MatrixXd bk = estimate_b ? Eigen::MatrixXd::Zero(n, m) : b;
    const Eigen::MatrixXd dk = estimate_d ? Eigen::MatrixXd::Zero(p, m) : d;
    known = simulate(a, bk, c, dk, Eigen::VectorXd::Zero(n), u);
  }
  IncrementalLeastSquares ls(q, kBlockSamples * p);
  // State sensitivities X_j(t) = dx(t)/dB(:, j) (n x n per input), and C A^t for x0. The
  // per-sample updates are coefficient-based products into preallocated matrices swapped with
  // the old ones (no allocation per sample; n = 6: a few hundred flops a sample).
  std::vector<Eigen::MatrixXd> xs(static_cast<std::size_t>(m), Eigen::MatrixXd::Zero(n, n));
  Eigen::MatrixXd x_next(n, n);
  Eigen::MatrixXd cat = c, cat_next(p, n);
  Eigen::MatrixXd phi = Eigen::MatrixXd::Zero(kBlockSamples * p, q);
  Eigen::VectorXd rhs(kBlockSamples * p);
  Eigen::Index rows = 0;
  for (Eigen::Index t = 0; t < N; ++t) {
    const Eigen::Index r0 = rows * p;
    Eigen::Index col = 0;
    if (estimate_b) {
      for (Eigen::Index j = 0; j < m; ++j) {
        phi.block(r0, col, p, n).noalias() = c.lazyProduct(xs[static_cast<std::size_t>(j)]);
        col += n;
      }
    }
    if (estimate_d) {
      for (Eigen::Index j = 0; j < m; ++j) {
        // u(t, j) I (the off-diagonal zeros are phi's initial ones, never overwritten).
        phi.block(r0, col, p, p).diagonal().setConstant(u(t, j));
        col += p;
      }
    }
    phi.block(r0, col, p, n) = cat;
    if (known.size() > 0) {
      rhs.segment(r0, p) = (y.row(t) - known.row(t)).transpose();
    } else {
      rhs.segment(r0, p) = y.row(t).transpose();
    }
    ++rows;
    if (rows == kBlockSamples || t + 1 == N) {
      ls.add(phi.topRows(rows * p), rhs.head(rows * p));
      rows = 0;
    }
    if (estimate_b) {
      for (Eigen::Index j = 0; j < m; ++j) {
        Eigen::MatrixXd& xj = xs[static_cast<std::size_t>(j)];
        x_next.noalias() = a.lazyProduct(xj);
        x_next.diagonal().array() += u(t, j);
        xj.swap(x_next);
      }
    }
    cat_next.noalias() = cat.lazyProduct(a);
    cat.swap(cat_next);
  }
  const Eigen::VectorXd theta = ls.solve(rank);
  Eigen::Index col = 0;
  if (estimate_b) {
    b.resize(n, m);
    for (Eigen::Index j = 0; j < m; ++j, col += n) b.col(j) = theta.segment(col, n);
  }
  if (estimate_d) {
    d.resize(p, m);
    for (Eigen::Index j = 0; j < m; ++j, col += p) d.col(j) = theta.segment(col, p);
  } else if (estimate_b) {
    d = Eigen::MatrixXd::Zero(p, m);
  }
  x0 = theta.segment(col, n);
}

Eigen::VectorXd per_output_fit(const Eigen::Ref<const Eigen::MatrixXd>& y,
                               const Eigen::MatrixXd& yhat) {
  Eigen::VectorXd f(y.cols());
  for (Eigen::Index r = 0; r < y.cols(); ++r) {
    const auto yr = y.col(r);
    const double den = (yr.array() - yr.mean()).matrix().norm();
    f(r) = den > 0.0 ? 100.0 * (1.0 - (yr - yhat.col(r)).norm() / den)
                     : std::numeric_limits<double>::quiet_NaN();
  }
  return f;
}

// Column k of the transposed block Hankel matrix H = [Uf | Up | Yp | Yf] (j x 2 s (m + p), j =
// N - 2 s + 1) is a shifted channel of the scaled data z = [u Y]: z(shift + t, channel) for
// t = 0..j-1. Uf and Yf are shifted by s + i, Up and Yp by i (block row i = 0..s-1).
struct HankelColumn {
  int shift, channel;
};
HankelColumn hankel_column(int col, int m, int p, int s) {
  const int ms = m * s, ps = p * s;
  if (col < ms) return {s + col / m, col % m};                                 // Uf
  if (col < 2 * ms) return {(col - ms) / m, (col - ms) % m};                   // Up
  if (col < 2 * ms + ps) return {(col - 2 * ms) / p, m + (col - 2 * ms) % p};  // Yp
  return {s + (col - 2 * ms - ps) / p, m + (col - 2 * ms - ps) % p};           // Yf
}

// L32 (rows Yf, columns Wp of L in [Uf; Wp; Yf] = L Q^T) from the Householder QR of H itself
// (N x 2 s (m + p) doubles: 184 MB and 8.3 G flops at the benchmark's 64 k x 360).
void l32_from_qr(const Eigen::MatrixXd& z, int m, int s, Eigen::MatrixXd& l32) {
  const int q = static_cast<int>(z.cols()), p = q - m;
  const int j = static_cast<int>(z.rows()) - 2 * s + 1, ms = m * s, ps = p * s, wp = ms + ps;
  Eigen::MatrixXd h(j, 2 * s * q);
  for (int col = 0; col < h.cols(); ++col) {
    const HankelColumn hc = hankel_column(col, m, p, s);
    h.col(col) = z.col(hc.channel).segment(hc.shift, j);
  }
  Eigen::HouseholderQR<Eigen::Ref<Eigen::MatrixXd>> qr(h);
  // L = R^T; L32 = rows Yf, columns Wp of L = (rows Wp, columns Yf of R)^T.
  l32 = h.block(ms, ms + wp, wp, ps).transpose();
}

// L32 from the Cholesky factor of the Gram matrix G = H^T H = R^T R, built from lag sums of z
// without forming H: with K = 2 s shifts, the (shift k1, shift k2) block of channel products is
//   S(k1, k2) = sum_{t<j} z(k1 + t, :)^T z(k2 + t, :),
// S(0, d) = z(0:j)^T z(d:d+j) (2 s products of (m + p) x j by j x (m + p): 2 s (m + p)^2 N
// multiply-adds, 138 M at 64 k, s = 30, m + p = 6, against the QR's N (2 s (m + p))^2 = 8.3 G),
// and along each diagonal
//   S(k1 + 1, k2 + 1) = S(k1, k2) + z(k1 + j, :)^T z(k2 + j, :) - z(k1, :)^T z(k2, :)
// (the window slides by one sample: one product enters, one leaves); S(k2, k1) = S(k1, k2)^T.
// The Cholesky factor R_c = L_c^T equals the QR's R up to the signs of its rows (both are the
// unique triangular factor of G with a positive diagonal, once signs are fixed), so L32 is the
// same block of L_c, up to the signs of its columns; the SVD's left singular vectors and values
// do not see them.
//
// Accuracy: G has the squared condition number of H, and the Cholesky factor's worst-case
// relative error is about eps cond(G) (Higham, Accuracy and Stability of Numerical Algorithms,
// ch. 10), against the QR's eps cond(H). This does not hurt here because output noise keeps H
// well conditioned and what MOESP uses (L32's dominant singular subspace, the signal's) comes
// from the well-conditioned leading part of the factor: the columns are unit RMS, the inputs
// (Uf, Up, first) are exciting, and only the trailing directions (the noise's share of Yp and
// Yf) are small. Measured with LLT's reciprocal condition estimate (1-norm) of G:
//  - the benchmark's record (64 k samples, 1 % noise, 360 columns): rcond 1.9e-7 (cond(G) ~5e6,
//    bound eps cond(G) ~1e-9);
//  - the unit test's two-mode record at 1 % noise: rcond 4.1e-8, poles of the two paths agree
//    to 4e-16 relative; at 0.1 % noise: rcond 4.1e-10 (bound ~5e-7), poles agree to 8e-16;
//  - the closed-loop identification tests: rcond 6e-10 to 1e-9.
// Noise-free data of an exactly low order make H rank deficient (rank 2 s m + n): G is then
// singular to working precision (the Cholesky factorization fails, or its factor is
// meaningless). So the Gram path is taken only when the factorization succeeds and rcond(G) >=
// kGramMinRcond (cond(G) <= 1e10, bound ~2e-6, in practice round-off as measured above);
// otherwise fit_n4sid falls back to the Householder QR of H (l32_from_qr): slower, never less
// accurate.
constexpr double kGramMinRcond = 1e-10;

bool l32_from_gram(const Eigen::MatrixXd& z, int m, int s, Eigen::MatrixXd& l32) {
  const int q = static_cast<int>(z.cols()), p = q - m, k_shifts = 2 * s;
  const int j = static_cast<int>(z.rows()) - k_shifts + 1, ms = m * s, ps = p * s, wp = ms + ps;
  const int size = k_shifts * q;
  // gz: row/column index shift * q + channel; the blocks S(k1, k2), k1 <= k2, are filled.
  Eigen::MatrixXd gz(size, size);
  const auto z0 = z.topRows(j);
  for (int d = 0; d < k_shifts; ++d) {
    gz.block(0, d * q, q, q).noalias() = z0.transpose() * z.middleRows(d, j);
  }
  for (int k1 = 1; k1 < k_shifts; ++k1) {
    for (int k2 = k1; k2 < k_shifts; ++k2) {
      for (int c2 = 0; c2 < q; ++c2) {
        const double in2 = z(k2 - 1 + j, c2), out2 = z(k2 - 1, c2);
        for (int c1 = 0; c1 < q; ++c1) {
          gz(k1 * q + c1, k2 * q + c2) = gz((k1 - 1) * q + c1, (k2 - 1) * q + c2) +
                                         z(k1 - 1 + j, c1) * in2 - z(k1 - 1, c1) * out2;
        }
      }
    }
  }
  // G in H's column order, from gz's upper triangle (G is symmetric).
  std::vector<int> index(static_cast<std::size_t>(size));
  for (int col = 0; col < size; ++col) {
    const HankelColumn hc = hankel_column(col, m, p, s);
    index[static_cast<std::size_t>(col)] = hc.shift * q + hc.channel;
  }
  Eigen::MatrixXd g(size, size);
  for (int b = 0; b < size; ++b) {
    for (int a = 0; a < size; ++a) {
      const int ia = index[static_cast<std::size_t>(a)], ib = index[static_cast<std::size_t>(b)];
      g(a, b) = gz(std::min(ia, ib), std::max(ia, ib));
    }
  }
  const Eigen::LLT<Eigen::MatrixXd> llt(g);
  if (llt.info() != Eigen::Success) return false;
  const double rcond = llt.rcond();
  if (!(rcond >= kGramMinRcond)) return false;
  // L's block below the diagonal: rows Yf, columns Wp.
  l32 = llt.matrixLLT().block(ms + wp, ms, ps, wp);
  return true;
}

std::string poles_text(const Eigen::VectorXcd& z) {
  std::ostringstream os;
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    if (i) os << ", ";
    os << num(z(i).real());
    if (z(i).imag() != 0.0) os << (z(i).imag() > 0 ? "+" : "") << num(z(i).imag()) << "j";
    os << " (|z| " << num(std::abs(z(i))) << ")";
  }
  return os.str();
}

}  // namespace

model::LinearModel N4sidFit::model() const { return model::LinearModel(A, B, C, D, ts); }

namespace detail {

N4sidFit fit_n4sid(const Eigen::Ref<const Eigen::MatrixXd>& u,
                   const Eigen::Ref<const Eigen::MatrixXd>& Y, double ts, const N4sidOptions& o,
                   N4sidFactorization factorization, N4sidFactorization* used) {
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    throw std::invalid_argument("ts: expected a sample period > 0 s, got " + num(ts));
  }
  Eigen::VectorXd su, sy;
  check_data(u, Y, su, sy);
  const int N = static_cast<int>(u.rows()), m = static_cast<int>(u.cols()),
            p = static_cast<int>(Y.cols());
  if (o.order < 0) {
    throw std::invalid_argument("order: expected >= 0 (0: chosen from the singular values), got " +
                                std::to_string(o.order));
  }
  if (o.order == 0 && o.max_order < 1) {
    throw std::invalid_argument("max_order: expected >= 1, got " + std::to_string(o.max_order));
  }
  if (o.horizon < 0) {
    throw std::invalid_argument("horizon: expected >= 0 (0: chosen from the data), got " +
                                std::to_string(o.horizon));
  }
  N4sidFit fit;
  fit.ts = ts;
  fit.samples = N;
  const int nmax = o.order > 0 ? o.order : o.max_order;
  const int s_min = ceil_div(nmax, p) + 1;
  const auto columns = [&](int s) { return N - 2 * s + 1; };
  const auto rows = [&](int s) { return 2 * s * (m + p); };
  int s = o.horizon;
  if (s > 0) {
    if (s < s_min) {
      throw std::invalid_argument(
          "horizon: expected >= ceil(" + std::string(o.order > 0 ? "order" : "max_order") +
          " / outputs) + 1 = " + std::to_string(s_min) + " block rows, got " + std::to_string(s));
    }
    if (columns(s) < rows(s)) {
      throw std::invalid_argument("u, Y: " + std::to_string(N) +
                                  " samples are too few for horizon " + std::to_string(s) +
                                  " (expected N >= " + std::to_string(2 * s + rows(s) - 1) + ")");
    }
  } else {
    const int for_order = 2 * ceil_div(nmax, p) + 2;
    s = std::max(ceil_div(kDefaultHankelRows, 2 * (m + p)), for_order);
    while (s > s_min && columns(s) < 10 * rows(s)) --s;
    if (columns(s) < rows(s)) {
      throw std::invalid_argument("u, Y: " + std::to_string(N) + " samples are too few for order " +
                                  std::to_string(nmax) +
                                  " (expected N >= " + std::to_string(2 * s + rows(s) - 1) +
                                  " at the smallest horizon " + std::to_string(s) + ")");
    }
    if (s < for_order) {
      fit.warnings.push_back("horizon reduced to " + std::to_string(s) + " block rows (" +
                             std::to_string(for_order) + " suit order " + std::to_string(nmax) +
                             "): only " + std::to_string(N) + " samples");
    }
  }
  fit.horizon = s;

  // Scaled data z = [u Y] (each column unit RMS); L32 of the LQ factorization of the block
  // Hankel matrix [Uf; Wp; Yf] from its Gram matrix's Cholesky factor, or from the Householder QR
  // of the (transposed) Hankel matrix itself when the Gram matrix is ill-conditioned.
  Eigen::MatrixXd z(N, m + p);
  z.leftCols(m) = u * su.cwiseInverse().asDiagonal();
  z.rightCols(p) = Y * sy.cwiseInverse().asDiagonal();
  const auto us = z.leftCols(m);
  const auto ys = z.rightCols(p);
  const int j = columns(s);
  Eigen::MatrixXd l32;
  N4sidFactorization ran = N4sidFactorization::kHouseholderQr;
  if (factorization != N4sidFactorization::kHouseholderQr && l32_from_gram(z, m, s, l32)) {
    ran = N4sidFactorization::kGramCholesky;
  } else {
    l32_from_qr(z, m, s, l32);
  }
  if (used) *used = ran;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(l32, Eigen::ComputeThinU);
  fit.singular_values = svd.singularValues();
  const Eigen::VectorXd& sv = fit.singular_values;
  const int nsv = static_cast<int>(sv.size());
  const int order_cap = std::min((s - 1) * p, nsv - 1);
  int n = o.order;
  if (n > order_cap) {
    throw std::invalid_argument("order: expected at most " + std::to_string(order_cap) +
                                " at horizon " + std::to_string(s) + " with " + std::to_string(p) +
                                " output(s), got " + std::to_string(n));
  }
  const double floor = sv(0) * 1e-15;
  const auto gap = [&](int k) {  // log10(sigma_k / sigma_(k+1)), k = 1..nsv-1
    return std::log10(std::max(sv(k - 1), floor)) - std::log10(std::max(sv(k), floor));
  };
  if (!(sv(0) > 0.0)) throw std::invalid_argument("Y: the outputs do not respond to the past data");
  if (n == 0) {
    const int top = std::min(o.max_order, order_cap);
    n = 1;
    for (int k = 2; k <= top; ++k) {
      if (gap(k) > gap(n)) n = k;
    }
    if (n == top && top < nsv - 1) {
      fit.warnings.push_back("the order chosen is the max_order bound " + std::to_string(top) +
                             ": the largest singular-value gap may lie beyond it");
    }
  }
  fit.order = n;
  fit.order_gap_decades = gap(n);

  // Gamma_s = U_n S_n^(1/2); C = first block row; A by shift invariance. The sign of each
  // singular vector is fixed (its largest entry positive): the Cholesky and QR factors differ by
  // the signs of their rows, which would otherwise show as a sign flip of state coordinates.
  Eigen::MatrixXd un = svd.matrixU().leftCols(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    Eigen::Index imax = 0;
    un.col(k).cwiseAbs().maxCoeff(&imax);
    if (un(imax, k) < 0.0) un.col(k) = -un.col(k);
  }
  const Eigen::MatrixXd gamma = un * sv.head(n).cwiseSqrt().asDiagonal();
  const Eigen::MatrixXd cs = gamma.topRows(p);
  Eigen::MatrixXd a =
      gamma.topRows((s - 1) * p).colPivHouseholderQr().solve(gamma.bottomRows((s - 1) * p));

  Eigen::EigenSolver<Eigen::MatrixXd> eig(a);
  Eigen::VectorXcd poles = eig.eigenvalues();
  if (poles.cwiseAbs().maxCoeff() >= 1.0 && o.enforce_stability) {
    Eigen::VectorXcd reflected = poles;
    int moved = 0;
    for (Eigen::Index i = 0; i < poles.size(); ++i) {
      const double r = std::abs(poles(i));
      if (r > 1.0) {
        reflected(i) = poles(i) / (r * r);
        ++moved;
      }
    }
    if (moved > 0) {
      const Eigen::MatrixXcd v = eig.eigenvectors();
      a = (v * reflected.asDiagonal() * v.inverse()).real();
      fit.warnings.push_back(std::to_string(moved) + " unstable pole(s) reflected into the unit " +
                             "circle (enforce_stability): " + poles_text(poles));
      poles = Eigen::EigenSolver<Eigen::MatrixXd>(a).eigenvalues();
    }
  }
  fit.poles = poles;
  fit.stable = poles.cwiseAbs().maxCoeff() < 1.0;
  if (!fit.stable) {
    Eigen::VectorXcd bad(poles.size());
    Eigen::Index k = 0;
    for (Eigen::Index i = 0; i < poles.size(); ++i) {
      if (std::abs(poles(i)) >= 1.0) bad(k++) = poles(i);
    }
    fit.warnings.push_back("the model is not stable: pole(s) on or outside the unit circle " +
                           poles_text(bad.head(k)) +
                           " (an integrating mode, e.g. an arm's rigid mode under torque, sits at "
                           "z = 1; enforce_stability reflects poles beyond it)");
  }

  Eigen::MatrixXd bs, ds = Eigen::MatrixXd::Zero(p, m);
  Eigen::VectorXd x0;
  int rank = 0;
  fit_b_d_x0(a, cs, us, ys, true, o.estimate_d, bs, ds, x0, &rank);
  const int unknowns = n * m + (o.estimate_d ? p * m : 0) + n;
  if (rank < unknowns) {
    fit.warnings.push_back("B, D, x0: the data determine " + std::to_string(rank) + " of " +
                           std::to_string(unknowns) +
                           " combinations (the minimum-norm solution is used)");
  }
  fit.A = a;
  fit.B = bs * su.cwiseInverse().asDiagonal();
  fit.C = sy.asDiagonal() * cs;
  fit.D = sy.asDiagonal() * ds * su.cwiseInverse().asDiagonal();
  fit.x0 = x0;
  const Eigen::MatrixXd yhat = simulate(fit.A, fit.B, fit.C, fit.D, fit.x0, u);
  fit.fit_percent = per_output_fit(Y, yhat);
  if (j < 10 * rows(s)) {
    fit.warnings.push_back("short data for horizon " + std::to_string(s) + ": " +
                           std::to_string(j) + " Hankel columns for " + std::to_string(rows(s)) +
                           " rows (the estimate is noisier than with >= 10x as many)");
  }
  return fit;
}

}  // namespace detail

N4sidFit fit_n4sid(const Eigen::Ref<const Eigen::MatrixXd>& u,
                   const Eigen::Ref<const Eigen::MatrixXd>& Y, double ts, const N4sidOptions& o) {
  return detail::fit_n4sid(u, Y, ts, o, detail::N4sidFactorization::kAuto);
}

Eigen::VectorXd simulation_fit_percent(const model::LinearModel& lm,
                                       const Eigen::Ref<const Eigen::MatrixXd>& u,
                                       const Eigen::Ref<const Eigen::MatrixXd>& Y,
                                       Eigen::VectorXd* x0_out) {
  if (lm.is_continuous()) {
    throw std::invalid_argument("model: expected a discrete model (sample period > 0)");
  }
  Eigen::VectorXd su, sy;
  check_data(u, Y, su, sy);
  if (u.cols() != lm.inputs() || Y.cols() != lm.outputs()) {
    throw std::invalid_argument("u, Y: expected " + std::to_string(lm.inputs()) + " input and " +
                                std::to_string(lm.outputs()) + " output columns, got " +
                                std::to_string(u.cols()) + " and " + std::to_string(Y.cols()));
  }
  const Eigen::MatrixXd ys = Y * sy.cwiseInverse().asDiagonal();
  const Eigen::MatrixXd cs = sy.cwiseInverse().asDiagonal() * lm.c();
  Eigen::MatrixXd b = lm.b(), d = sy.cwiseInverse().asDiagonal() * lm.d();
  Eigen::VectorXd x0;
  fit_b_d_x0(lm.a(), cs, u, ys, false, false, b, d, x0, nullptr);
  const Eigen::MatrixXd yhat = simulate(lm.a(), lm.b(), lm.c(), lm.d(), x0, u);
  if (x0_out) *x0_out = x0;
  return per_output_fit(Y, yhat);
}

void attach_validation(N4sidFit& fit, const Eigen::Ref<const Eigen::MatrixXd>& u,
                       const Eigen::Ref<const Eigen::MatrixXd>& Y) {
  fit.validation_fit_percent = simulation_fit_percent(fit.model(), u, Y);
}

FitReport n4sid_report(const N4sidFit& fit) {
  FitReport r;
  r.method = "n4sid (PO-MOESP)";
  r.structure = "state space, " + std::to_string(fit.order) + " states, discrete";
  r.termination = Termination::kDirect;
  r.message = "order " + std::to_string(fit.order) + " (singular-value gap " +
              num(fit.order_gap_decades) + " decades), horizon " + std::to_string(fit.horizon);
  r.samples = fit.samples;
  const auto n = fit.A.rows(), m = fit.B.cols(), p = fit.C.rows();
  r.parameters = static_cast<int>(n * n + n * m + p * n + (fit.D.isZero(0.0) ? 0 : p * m));
  r.simulation_fit =
      Fit{fit.fit_percent.size() ? fit.fit_percent(0) : 0.0, 0, InitialCondition::kEstimate};
  if (fit.validation_fit_percent.size() > 0) {
    r.validation_simulation_fit =
        Fit{fit.validation_fit_percent(0), 0, InitialCondition::kEstimate};
  }
  r.warnings = fit.warnings;
  return r;
}

datasets::ModelFile n4sid_model_file(const N4sidFit& fit, const std::vector<std::string>& inputs,
                                     const std::vector<std::string>& outputs) {
  if (static_cast<Eigen::Index>(inputs.size()) != fit.B.cols()) {
    throw std::invalid_argument("inputs: expected " + std::to_string(fit.B.cols()) +
                                " names (columns of B), got " + std::to_string(inputs.size()));
  }
  if (static_cast<Eigen::Index>(outputs.size()) != fit.C.rows()) {
    throw std::invalid_argument("outputs: expected " + std::to_string(fit.C.rows()) +
                                " names (rows of C), got " + std::to_string(outputs.size()));
  }
  const FitReport r = n4sid_report(fit);
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kStateSpace;
  f.method = r.method;
  f.structure = r.structure;
  f.sample_period_s = fit.ts;
  f.inputs = inputs;
  f.outputs = outputs;
  f.state_space = fit.model();
  f.state_space.input_names = inputs;
  for (const auto& o : outputs)
    f.state_space.output_names.push_back(datasets::channel_of_column(o));
  for (int i = 0; i < fit.order; ++i)
    f.state_space.state_names.push_back("x" + std::to_string(i + 1));
  const bool validated = fit.validation_fit_percent.size() > 0;
  const Fit& best = validated ? *r.validation_simulation_fit : r.simulation_fit;
  f.fit_percent = best.percent;
  f.fit_kind = best.label();
  f.fit_data = validated ? "validation" : "estimation";
  f.warnings = fit.warnings;
  auto& d = f.details;
  const auto row = [](const Eigen::VectorXd& v) { return Eigen::MatrixXd(v.transpose()); };
  if (validated) {
    d.emplace_back("validation_initial_condition", to_string(InitialCondition::kEstimate));
    d.emplace_back("validation_fit_percent_per_output", row(fit.validation_fit_percent));
  }
  d.emplace_back("estimation_fit_percent", r.simulation_fit.percent);
  d.emplace_back("estimation_fit_percent_per_output", row(fit.fit_percent));
  d.emplace_back("termination", to_string(r.termination));
  d.emplace_back("order", static_cast<double>(fit.order));
  d.emplace_back("horizon", static_cast<double>(fit.horizon));
  d.emplace_back("order_gap_decades", fit.order_gap_decades);
  d.emplace_back("singular_values", row(fit.singular_values));
  d.emplace_back("stable", std::string(fit.stable ? "yes" : "no"));
  d.emplace_back("poles", datasets::complex_rows(fit.poles));  // rows: real, imaginary
  d.emplace_back("x0", row(fit.x0));
  return f;
}

N4sidIdentification identify_n4sid(const Eigen::Ref<const Eigen::MatrixXd>& u,
                                   const Eigen::Ref<const Eigen::MatrixXd>& Y, double ts,
                                   const N4sidOptions& options,
                                   const std::vector<std::string>& inputs,
                                   const std::vector<std::string>& outputs,
                                   const Eigen::MatrixXd* u_val, const Eigen::MatrixXd* y_val) {
  if ((u_val == nullptr) != (y_val == nullptr)) {
    throw std::invalid_argument("identify_n4sid: validation needs both u and Y");
  }
  if (static_cast<Eigen::Index>(inputs.size()) != u.cols()) {
    throw std::invalid_argument("inputs: expected " + std::to_string(u.cols()) +
                                " names (columns of u), got " + std::to_string(inputs.size()));
  }
  if (static_cast<Eigen::Index>(outputs.size()) != Y.cols()) {
    throw std::invalid_argument("outputs: expected " + std::to_string(Y.cols()) +
                                " names (columns of Y), got " + std::to_string(outputs.size()));
  }
  N4sidIdentification id;
  id.fit = fit_n4sid(u, Y, ts, options);
  if (u_val) attach_validation(id.fit, *u_val, *y_val);
  id.file = n4sid_model_file(id.fit, inputs, outputs);
  return id;
}

}  // namespace flexid::ident
