#include "flexid/control/riccati.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace flexid::control {
namespace {

std::string dims(const Eigen::MatrixXd& m) {
  return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

void require_finite(MatRef m, const char* name, const char* where) {
  if (!m.allFinite()) {
    throw std::invalid_argument(std::string(where) + ": " + name + " has a non-finite entry");
  }
}

// Upper-triangular complex solve (T + shift I) y = f.
void triangular_shifted_solve(const Eigen::MatrixXcd& t, std::complex<double> shift,
                              Eigen::VectorXcd& y) {
  const Eigen::Index n = t.rows();
  for (Eigen::Index i = n - 1; i >= 0; --i) {
    std::complex<double> s = y(i);
    for (Eigen::Index j = i + 1; j < n; ++j) s -= t(i, j) * y(j);
    y(i) = s / (t(i, i) + shift);
  }
}

}  // namespace

int ordered_complex_schur(MatRef a, const std::function<bool(std::complex<double>)>& select,
                          Eigen::MatrixXcd& q, Eigen::MatrixXcd& t) {
  require(a.rows() == a.cols(), "ordered_complex_schur: A must be square, got " + dims(a));
  const Eigen::Index n = a.rows();
  if (n == 0) {
    q.resize(0, 0);
    t.resize(0, 0);
    return 0;
  }
  Eigen::ComplexSchur<Eigen::MatrixXcd> schur(a.cast<std::complex<double>>());
  if (schur.info() != Eigen::Success) {
    throw std::domain_error("ordered_complex_schur: the Schur iteration did not converge");
  }
  q = schur.matrixU();
  t = schur.matrixT();
  // Bubble the selected eigenvalues to the top with adjacent swaps (LAPACK ztrexc): a Givens
  // rotation maps [t12, t22 - t11] to [r, 0], which exchanges the two diagonal entries.
  int placed = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!select(t(i, i))) continue;
    for (Eigen::Index k = i - 1; k >= placed; --k) {
      const std::complex<double> t11 = t(k, k), t22 = t(k + 1, k + 1);
      Eigen::JacobiRotation<std::complex<double>> g;
      g.makeGivens(t(k, k + 1), t22 - t11);
      t.applyOnTheLeft(k, k + 1, g.adjoint());
      t.applyOnTheRight(k, k + 1, g);
      q.applyOnTheRight(k, k + 1, g);
      t(k, k) = t22;
      t(k + 1, k + 1) = t11;
      t(k + 1, k) = 0.0;
    }
    ++placed;
  }
  return placed;
}

InvariantSubspace invariant_subspace(MatRef a,
                                     const std::function<bool(std::complex<double>)>& select) {
  Eigen::MatrixXcd q, t;
  const int k = ordered_complex_schur(a, select, q, t);
  const Eigen::Index n = a.rows();
  InvariantSubspace out;
  out.eigenvalues = t.diagonal().head(k);
  if (k == 0) {
    out.basis.resize(n, 0);
    out.restriction.resize(0, 0);
    return out;
  }
  // The span of the complex Schur vectors is real when the selection is closed under
  // conjugation: [Re Q1, Im Q1] then has rank k.
  Eigen::MatrixXd both(n, 2 * k);
  both << q.leftCols(k).real(), q.leftCols(k).imag();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(both, Eigen::ComputeThinU);
  const Eigen::VectorXd sv = svd.singularValues();
  if (2 * k > k && sv.size() > k && sv(k) > 1e-6 * sv(0)) {
    // The computed eigenvalues of a badly conditioned matrix can put the two halves of a pair on
    // either side of the selection: a numerical failure of this matrix, not a bad argument.
    throw std::domain_error(
        "invariant_subspace: the selected eigenvalues are not closed under conjugation");
  }
  out.basis = svd.matrixU().leftCols(k);
  out.restriction = out.basis.transpose() * a * out.basis;
  return out;
}

Eigen::MatrixXd solve_sylvester(MatRef a, MatRef b, MatRef c) {
  require(
      a.rows() == a.cols() && b.rows() == b.cols() && c.rows() == a.rows() && c.cols() == b.rows(),
      "solve_sylvester: expected A n x n, B m x m, C n x m; got A " + dims(a) + ", B " + dims(b) +
          ", C " + dims(c));
  const Eigen::Index n = a.rows(), m = b.rows();
  if (n == 0 || m == 0) return Eigen::MatrixXd::Zero(n, m);
  Eigen::ComplexSchur<Eigen::MatrixXcd> sa(a.cast<std::complex<double>>());
  Eigen::ComplexSchur<Eigen::MatrixXcd> sb(b.cast<std::complex<double>>());
  const Eigen::MatrixXcd& ta = sa.matrixT();
  const Eigen::MatrixXcd& tb = sb.matrixT();
  const double scale = a.norm() + b.norm() + 1e-300;
  double min_sep = INFINITY;
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < m; ++j) min_sep = std::min(min_sep, std::abs(ta(i, i) + tb(j, j)));
  }
  if (min_sep <= 1e-13 * scale) {
    throw std::domain_error(
        "solve_sylvester: A and -B share an eigenvalue; the equation has no unique solution");
  }
  Eigen::MatrixXcd f = sa.matrixU().adjoint() * c.cast<std::complex<double>>() * sb.matrixU();
  Eigen::MatrixXcd y(n, m);
  for (Eigen::Index j = 0; j < m; ++j) {
    Eigen::VectorXcd rhs = f.col(j);
    for (Eigen::Index i = 0; i < j; ++i) rhs -= tb(i, j) * y.col(i);
    triangular_shifted_solve(ta, tb(j, j), rhs);
    y.col(j) = rhs;
  }
  return (sa.matrixU() * y * sb.matrixU().adjoint()).real();
}

Eigen::MatrixXd solve_lyapunov(MatRef a, MatRef q) {
  Eigen::MatrixXd x = solve_sylvester(a.transpose(), a, -q);
  return 0.5 * (x + x.transpose());
}

namespace {

Eigen::MatrixXd care_residual(MatRef a, MatRef b, MatRef q, const Eigen::LLT<Eigen::MatrixXd>& r,
                              MatRef n, MatRef x, double* scale) {
  const Eigen::MatrixXd xbn = x * b + n;
  const Eigen::MatrixXd quad = xbn * r.solve(xbn.transpose());
  const Eigen::MatrixXd atx = a.transpose() * x;
  if (scale) *scale = 2 * atx.norm() + quad.norm() + q.norm();
  return atx + atx.transpose() - quad + q;
}

}  // namespace

double care_relative_residual(MatRef a, MatRef b, MatRef q, MatRef r, MatRef n_in, MatRef x) {
  const Eigen::MatrixXd n =
      n_in.size() == 0 ? Eigen::MatrixXd::Zero(a.rows(), b.cols()) : Eigen::MatrixXd(n_in);
  Eigen::LLT<Eigen::MatrixXd> llt(r);
  double scale = 0;
  const Eigen::MatrixXd res = care_residual(a, b, q, llt, n, x, &scale);
  return res.norm() / (scale > 0 ? scale : 1.0);
}

Eigen::VectorXcd unstabilizable_modes(MatRef a, MatRef b, double margin) {
  const Eigen::Index n = a.rows();
  Eigen::VectorXcd lam = Eigen::EigenSolver<Eigen::MatrixXd>(a, false).eigenvalues();
  std::vector<std::complex<double>> bad;
  const double scale = a.norm() + b.norm() + 1e-300;
  for (Eigen::Index i = 0; i < lam.size(); ++i) {
    if (lam(i).real() < -margin) continue;
    Eigen::MatrixXcd pbh(n, n + b.cols());
    pbh << a.cast<std::complex<double>>() - lam(i) * Eigen::MatrixXcd::Identity(n, n),
        b.cast<std::complex<double>>();
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(pbh);
    if (svd.singularValues()(n - 1) <= 1e-10 * scale) bad.push_back(lam(i));
  }
  Eigen::VectorXcd out(bad.size());
  for (size_t i = 0; i < bad.size(); ++i) out(i) = bad[i];
  return out;
}

CareResult solve_care(MatRef a, MatRef b, MatRef q, MatRef r, MatRef n_in,
                      const CareOptions& options) {
  const Eigen::Index n = a.rows(), m = b.cols();
  require(a.cols() == n && b.rows() == n && q.rows() == n && q.cols() == n && r.rows() == m &&
              r.cols() == m,
          "solve_care: expected A n x n, B n x m, Q n x n, R m x m; got A " + dims(a) + ", B " +
              dims(b) + ", Q " + dims(q) + ", R " + dims(r));
  require(n_in.size() == 0 || (n_in.rows() == n && n_in.cols() == m),
          "solve_care: N must be n x m or empty, got " + dims(n_in));
  require_finite(a, "A", "solve_care");
  require_finite(b, "B", "solve_care");
  require_finite(q, "Q", "solve_care");
  require_finite(r, "R", "solve_care");
  require((q - q.transpose()).norm() <= 1e-10 * (q.norm() + 1e-300),
          "solve_care: Q must be symmetric");
  Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (r + r.transpose()));
  require(llt.info() == Eigen::Success, "solve_care: R must be symmetric positive definite");
  const Eigen::MatrixXd nn = n_in.size() == 0 ? Eigen::MatrixXd::Zero(n, m) : Eigen::MatrixXd(n_in);

  const Eigen::VectorXcd bad = unstabilizable_modes(a, b);
  if (bad.size() > 0) {
    std::ostringstream os;
    os << "solve_care: (A, B) is not stabilizable: uncontrollable eigenvalue(s)";
    for (Eigen::Index i = 0; i < bad.size(); ++i) os << " " << bad(i);
    throw std::domain_error(os.str());
  }

  // Diagonal state scaling x = D xs (powers of two, exact) to balance the Hamiltonian: the
  // flexible-link models mix 1e0 and 1e5 entries.
  Eigen::VectorXd d = Eigen::VectorXd::Ones(n);
  {
    Eigen::MatrixXd as = a.cwiseAbs();
    for (int sweep = 0; sweep < 10; ++sweep) {
      bool changed = false;
      for (Eigen::Index i = 0; i < n; ++i) {
        double row = 0, col = 0;
        for (Eigen::Index j = 0; j < n; ++j) {
          if (j == i) continue;
          row += as(i, j) * d(j) / d(i);
          col += as(j, i) * d(i) / d(j);
        }
        if (row == 0 || col == 0) continue;
        const double f = std::exp2(std::round(0.5 * std::log2(row / col)));
        if (f != 1.0) {
          d(i) *= f;
          changed = true;
        }
      }
      if (!changed) break;
    }
  }
  const Eigen::MatrixXd as = d.cwiseInverse().asDiagonal() * a * d.asDiagonal();
  const Eigen::MatrixXd bs = d.cwiseInverse().asDiagonal() * b;
  const Eigen::MatrixXd qs = d.asDiagonal() * q * d.asDiagonal();
  const Eigen::MatrixXd ns = d.asDiagonal() * nn;
  // Cross term folded in: A - B R^-1 N^T, Q - N R^-1 N^T.
  const Eigen::MatrixXd rinv_nt = llt.solve(ns.transpose());
  const Eigen::MatrixXd a1 = as - bs * rinv_nt;
  const Eigen::MatrixXd q1 = qs - ns * rinv_nt;
  const Eigen::MatrixXd g = bs * llt.solve(bs.transpose());
  Eigen::MatrixXd h(2 * n, 2 * n);
  h << a1, -g, -q1, -a1.transpose();
  const double hnorm = h.norm();
  Eigen::MatrixXcd qh, th;
  const int k = ordered_complex_schur(
      h, [](std::complex<double> z) { return z.real() < 0; }, qh, th);
  double min_re = INFINITY;
  for (Eigen::Index i = 0; i < 2 * n; ++i) min_re = std::min(min_re, std::abs(th(i, i).real()));
  if (k != n || min_re <= 1e-12 * hnorm) {
    throw std::domain_error(
        "solve_care: the Hamiltonian has eigenvalues on the imaginary axis: (A, B) is not "
        "stabilizable or (Q, A) has an unobservable mode on the imaginary axis");
  }
  const Eigen::MatrixXcd u1 = qh.topLeftCorner(n, n), u2 = qh.bottomLeftCorner(n, n);
  Eigen::PartialPivLU<Eigen::MatrixXcd> lu(u1.transpose());
  Eigen::MatrixXcd xs_c = lu.solve(u2.transpose()).transpose();
  Eigen::MatrixXd xs = xs_c.real();
  xs = 0.5 * (xs + xs.transpose());
  // Back to the original coordinates: X = D^-1 Xs D^-1.
  Eigen::MatrixXd x = d.cwiseInverse().asDiagonal() * xs * d.cwiseInverse().asDiagonal();

  CareResult out;
  double scale = 0;
  Eigen::MatrixXd res = care_residual(a, b, q, llt, nn, x, &scale);
  out.relative_residual = res.norm() / (scale > 0 ? scale : 1.0);
  // Newton refinement: (A - B K)^T dX + dX (A - B K) = -Res(X).
  while (out.relative_residual > 0.01 * options.max_relative_residual &&
         out.newton_steps < options.max_newton_steps) {
    const Eigen::MatrixXd kk = llt.solve((x * b + nn).transpose());
    const Eigen::MatrixXd ac = a - b * kk;
    Eigen::MatrixXd dx = solve_lyapunov(ac, res);
    const Eigen::MatrixXd xn = x + dx;
    double sn = 0;
    Eigen::MatrixXd rn = care_residual(a, b, q, llt, nn, xn, &sn);
    const double rel = rn.norm() / (sn > 0 ? sn : 1.0);
    ++out.newton_steps;
    if (!(rel < out.relative_residual)) break;
    x = 0.5 * (xn + xn.transpose());
    res = care_residual(a, b, q, llt, nn, x, &scale);
    out.relative_residual = res.norm() / (scale > 0 ? scale : 1.0);
  }
  if (!(out.relative_residual <= options.max_relative_residual)) {
    std::ostringstream os;
    os << "solve_care: relative residual " << out.relative_residual << " above the required "
       << options.max_relative_residual;
    throw std::domain_error(os.str());
  }
  out.x = x;
  out.k = llt.solve((x * b + nn).transpose());
  out.closed_loop_poles = Eigen::EigenSolver<Eigen::MatrixXd>(a - b * out.k, false).eigenvalues();
  for (Eigen::Index i = 0; i < out.closed_loop_poles.size(); ++i) {
    if (!(out.closed_loop_poles(i).real() < 0)) {
      throw std::domain_error("solve_care: the solution does not stabilize A - B K");
    }
  }
  return out;
}

DareResult solve_dare(MatRef a_in, MatRef b, MatRef q, MatRef r) {
  const Eigen::Index n = a_in.rows(), m = b.cols();
  require(a_in.cols() == n && b.rows() == n && q.rows() == n && q.cols() == n && r.rows() == m &&
              r.cols() == m,
          "solve_dare: expected A n x n, B n x m, Q n x n, R m x m; got A " + dims(a_in) + ", B " +
              dims(b) + ", Q " + dims(q) + ", R " + dims(r));
  Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (r + r.transpose()));
  require(llt.info() == Eigen::Success, "solve_dare: R must be symmetric positive definite");
  Eigen::MatrixXd ak = a_in, gk = b * llt.solve(b.transpose()), hk = 0.5 * (q + q.transpose());
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(n, n);
  DareResult out;
  bool converged = false;
  for (int it = 0; it < 100; ++it) {
    Eigen::PartialPivLU<Eigen::MatrixXd> w(eye + gk * hk);
    const Eigen::MatrixXd wa = w.solve(ak);
    const Eigen::MatrixXd wg = w.solve(gk);
    const Eigen::MatrixXd hn = hk + ak.transpose() * hk * wa;
    const Eigen::MatrixXd gn = gk + ak * wg * ak.transpose();
    ak = ak * wa;
    const double change = (hn - hk).norm();
    hk = 0.5 * (hn + hn.transpose());
    gk = 0.5 * (gn + gn.transpose());
    out.iterations = it + 1;
    if (!hk.allFinite()) break;
    if (change <= 1e-13 * hk.norm()) {
      converged = true;
      break;
    }
  }
  if (!converged) {
    throw std::domain_error(
        "solve_dare: doubling did not converge: (A, B) not stabilizable or (Q, A) not detectable");
  }
  const Eigen::MatrixXd& x = hk;
  const Eigen::MatrixXd s = r + b.transpose() * x * b;
  out.k = s.ldlt().solve(b.transpose() * x * a_in);
  const Eigen::MatrixXd res =
      a_in.transpose() * x * a_in - a_in.transpose() * x * b * out.k + q - x;
  out.relative_residual = res.norm() / (x.norm() + q.norm() + 1e-300);
  if (!(out.relative_residual <= 1e-8)) {
    throw std::domain_error("solve_dare: relative residual " +
                            std::to_string(out.relative_residual) + " too large");
  }
  out.x = x;
  return out;
}

KalmanGain steady_state_kalman(MatRef phi, MatRef h, MatRef w, MatRef v) {
  const DareResult d = solve_dare(phi.transpose(), h.transpose(), w, v);
  KalmanGain out;
  out.p = d.x;
  out.relative_residual = d.relative_residual;
  const Eigen::MatrixXd s = h * d.x * h.transpose() + v;
  out.l = s.ldlt().solve(h * d.x).transpose();
  return out;
}

RegulatorSolution solve_regulator_equations(MatRef a, MatRef b, MatRef c, MatRef d, MatRef s,
                                            MatRef q, double speed) {
  const Eigen::Index n = a.rows(), m = b.cols(), p = c.rows(), ns = s.rows();
  require(a.cols() == n && b.rows() == n && c.cols() == n && d.rows() == p && d.cols() == m &&
              s.cols() == ns && q.rows() == p && q.cols() == ns,
          "solve_regulator_equations: expected A n x n, B n x m, C p x n, D p x m, S s x s, "
          "Q p x s; got A " +
              dims(a) + ", B " + dims(b) + ", C " + dims(c) + ", D " + dims(d) + ", S " + dims(s) +
              ", Q " + dims(q));
  require(p == m, "solve_regulator_equations: needs as many inputs as outputs (got " +
                      std::to_string(m) + " inputs, " + std::to_string(p) + " outputs)");
  require(std::isfinite(speed), "solve_regulator_equations: speed must be finite");
  const Eigen::Index nu = (n + m) * ns;
  Eigen::MatrixXd big = Eigen::MatrixXd::Zero(nu, nu);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(nu);
  // vec(A Pi) - speed vec(Pi S) + vec(B Gamma) = 0; vec(C Pi) + vec(D Gamma) = vec(Q).
  for (Eigen::Index j = 0; j < ns; ++j) {
    big.block(j * n, j * n, n, n) += a;
    for (Eigen::Index k = 0; k < ns; ++k) {
      if (s(k, j) != 0) big.block(j * n, k * n, n, n).diagonal().array() -= speed * s(k, j);
    }
    big.block(j * n, n * ns + j * m, n, m) = b;
    big.block(n * ns + j * p, j * n, p, n) = c;
    big.block(n * ns + j * p, n * ns + j * m, p, m) = d;
    rhs.segment(n * ns + j * p, p) = q.col(j);
  }
  Eigen::FullPivLU<Eigen::MatrixXd> lu(big);
  RegulatorSolution out;
  const double rc = lu.rcond();
  out.condition_estimate = rc > 0 ? 1.0 / rc : INFINITY;
  if (!(rc > 1e-14)) {
    throw std::domain_error(
        "solve_regulator_equations: singular (reciprocal condition " + std::to_string(rc) +
        "): a transmission zero of (A, B, C, D) coincides with an eigenvalue of speed * S");
  }
  const Eigen::VectorXd sol = lu.solve(rhs);
  out.pi = Eigen::Map<const Eigen::MatrixXd>(sol.data(), n, ns);
  out.gamma = Eigen::Map<const Eigen::MatrixXd>(sol.data() + n * ns, m, ns);
  const double r1 = (speed * out.pi * s - a * out.pi - b * out.gamma).norm();
  const double r2 = (c * out.pi + d * out.gamma - q).norm();
  const double scale = (a * out.pi).norm() + (b * out.gamma).norm() +
                       std::abs(speed) * (out.pi * s).norm() + q.norm() + 1e-300;
  out.relative_residual = (r1 + r2) / scale;
  if (!(out.relative_residual <= 1e-9)) {
    throw std::domain_error("solve_regulator_equations: relative residual " +
                            std::to_string(out.relative_residual) + " too large");
  }
  return out;
}

}  // namespace flexid::control
