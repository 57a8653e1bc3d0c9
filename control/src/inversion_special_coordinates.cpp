// plan_stable_inversion in the special coordinate basis (seed App. A, Theorem 2).
#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>
#include <utility>
#include <vector>

#include "flexid/control/riccati.hpp"
#include "flexid/control/special_coordinates.hpp"
#include "flexid/control/stable_inversion.hpp"
#include "flexid/model/polynomial.hpp"
#include "internal.hpp"
#include "inversion_internal.hpp"

namespace flexid::control {
namespace {

// ---------------------------------------------------------------- in special coordinates
// Stable inversion in the special coordinate basis (seed App. A, Theorem 2): y = x_1 of a chain
// of r integrators, zero dynamics x_a' = A_aa x_a + L_ad y, u = (y^(r) - E_da x_a - E_d x_d) /
// beta. Exact tracking from rest needs y^(0..r-1) at the ends (the chain; two more pins make u and
// u' continuous) and the unstable part of x_a at its equilibrium at 0 and tf; the stable part is
// the closed-form transient. No polynomial in s is formed, so this holds at any number of modes
// (a 34-state model's characteristic polynomial spans 1e90 in s; its conditions in the
// transfer-function form number 2 n + 2 n_u instead of 2 (r + 2) + 2 n_u).
//
// The conditions of an unstable zero with |z| tf >> the polynomial's degree approach end
// derivative pins (the coefficient of e^{z t} is ~ sum_k y^(n+k)(0) / z^k), so several such
// zeros make the system numerically dependent. Each one that does is replaced by one more pin at
// each end (the same count), and what remains of its mode is measured: the plan is accepted when
// that residual is below kFastZeroResidual of the zero dynamics' scale (it is what the closed form
// drops; the output error is proportional to it). Fastest zeros are replaced first.
constexpr double kFastZeroResidual = 1e-7;
constexpr double kMaxCondition = 1e12;
// Bernstein control points bound the polynomial (convex hull): at most this times the motion's
// range.
constexpr double kMaxControlPointRange = 2.0;

using detail::bernstein_derivative;

struct ScbAttempt {
  bool ok = false;
  double condition = INFINITY, residual = INFINITY;
  int replaced = 0;  // fast unstable zeros replaced by pins
  int n_i = 0, n_f = 0, n_su = 0;
  Eigen::VectorXd b;     // Bernstein control points
  Eigen::VectorXd c;     // monomial coefficients in tau
  Eigen::VectorXd ub;    // u_p's Bernstein control points (degree p - 1)
  Eigen::MatrixXd rows;  // the conditions on b, before the pins are projected out
};

// u_p = (y^(r) - E_da x_p - E_d x_d) / beta with x_p = sum_j m_j y^(j) (tau units, y^(j) in
// seconds is P^(j) / tf^j), on the control points of y_d (b): every term is a derivative of one
// Bernstein polynomial, so u_p's control points are one weighted sum of bernstein_derivative.
Eigen::VectorXd particular_input_points(const SpecialCoordinateBasis& scb,
                                        const Eigen::MatrixXd& mc, const Eigen::VectorXd& b,
                                        double tf) {
  const int p = static_cast<int>(b.size()), r = scb.relative_degree;
  Eigen::VectorXd ub = Eigen::VectorXd::Zero(p);
  for (int j = 0; j < p; ++j) {
    double w = mc.rows() > 0 ? -scb.e_da.dot(mc.col(j)) : 0.0;
    if (j == r) w += 1.0 / std::pow(tf, r);
    if (j < r) w -= scb.e_d(j) / std::pow(tf, j);
    if (w != 0.0) ub += w * bernstein_derivative(b, j);
  }
  return ub / scb.beta;
}

double pin_value(const InversionTask& task, bool at_end, int j, double tf) {
  if (j == 0) return at_end ? task.yf : task.y0;
  const auto& d = at_end ? task.final_output_derivatives : task.initial_output_derivatives;
  return (j - 1 < static_cast<int>(d.size()) ? d[j - 1] : 0.0) * std::pow(tf, j);
}

}  // namespace

namespace detail {

std::optional<InversionPlan> plan_in_special_coordinates(const model::LinearModel& g, int output,
                                                         int input, const InversionTask& task) {
  if (!task.hold_after_tf) return std::nullopt;  // seed eq. 3.20's set: transfer-function form
  for (double v : task.initial_input_derivatives) {
    if (v != 0.0) return std::nullopt;
  }
  const model::LinearModel gi = g.select({output}, {input});
  if (gi.d()(0, 0) != 0.0) return std::nullopt;
  const SpecialCoordinateBasis scb = special_coordinate_basis(gi, 0, 0);
  const int n = gi.states(), r = scb.relative_degree, na = n - r;
  const double tf = task.tf_s;
  // Pins per end: the seed's n (u smooth to order n - r - 1) while that is well conditioned,
  // else r + 2 (exact from rest, u and u' continuous); or the task's.
  std::vector<std::pair<int, int>> pin_options;
  if (task.initial_output_conditions < 0 && task.final_output_conditions < 0) {
    pin_options = {{n, n}};
    if (r + 2 < n) pin_options.push_back({r + 2, r + 2});
  } else {
    pin_options = {{task.initial_output_conditions < 0 ? n : task.initial_output_conditions,
                    task.final_output_conditions < 0 ? n : task.final_output_conditions}};
  }
  for (const auto& [pi, pf] : pin_options) {
    if (pi < r || pf < r) return std::nullopt;  // not exact from rest: the general form
  }
  const Eigen::MatrixXd at = tf * scb.a_aa;
  const Eigen::VectorXd lt = tf * scb.l_ad;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  if (na > 0) {
    lu.compute(at);
    if (!(lu.rcond() > 1e-12)) return std::nullopt;  // a zero at s = 0: the general form
  }
  const double tol = task.imaginary_axis_tolerance;
  auto unstable = [tol](std::complex<double> z) {
    return z.real() >= -tol * std::abs(z) || std::abs(z) == 0.0;
  };
  Eigen::VectorXcd zeta = na > 0 ? Eigen::VectorXcd(at.eigenvalues()) : Eigen::VectorXcd();
  std::vector<double> moduli;  // distinct moduli of the unstable zeros (in tau), descending
  for (Eigen::Index i = 0; i < zeta.size(); ++i) {
    if (unstable(zeta(i))) moduli.push_back(std::abs(zeta(i)));
  }
  std::sort(moduli.rbegin(), moduli.rend());
  moduli.erase(std::unique(moduli.begin(), moduli.end(),
                           [](double a, double b) { return std::abs(a - b) <= 1e-9 * a; }),
               moduli.end());

  // The stable subspace does not depend on which unstable zeros are replaced.
  const InvariantSubspace vs =
      na > 0 ? invariant_subspace(at, [&](std::complex<double> z) { return !unstable(z); })
             : InvariantSubspace{};
  const int ns = static_cast<int>(vs.basis.cols());
  ScbAttempt best;
  Eigen::MatrixXd winv;
  Eigen::MatrixXd mcols;  // m_j = -(tf A_aa)^-(j+1) tf L_ad
  for (std::size_t option = 0, attempt = 0; option < pin_options.size() && !best.ok;
       attempt = attempt < moduli.size() ? attempt + 1 : (++option, 0)) {
    const int n_i0 = pin_options[option].first, n_f0 = pin_options[option].second;
    // Zeros with modulus >= cut are replaced (none in the first attempt).
    const double cut = attempt == 0 ? INFINITY : moduli[attempt - 1] * (1 - 1e-9);
    InvariantSubspace s_su, s_fu;
    if (na > 0) {
      s_su = invariant_subspace(
          at, [&](std::complex<double> z) { return unstable(z) && std::abs(z) < cut; });
      s_fu = invariant_subspace(
          at, [&](std::complex<double> z) { return unstable(z) && std::abs(z) >= cut; });
    }
    const int nsu = static_cast<int>(s_su.basis.cols()), nfu = static_cast<int>(s_fu.basis.cols());
    if (ns + nsu + nfu != na) {
      throw std::domain_error(
          "plan_stable_inversion: the zero dynamics' stable and unstable "
          "subspaces do not span its space (zeros too close to the imaginary axis)");
    }
    ScbAttempt a;
    a.replaced = nfu;
    a.n_i = n_i0 + nfu;
    a.n_f = n_f0 + nfu;
    a.n_su = nsu;
    const int p = a.n_i + a.n_f + 2 * nsu;
    Eigen::MatrixXd wmat(na, na), wi;
    if (na > 0) {
      wmat << vs.basis, s_su.basis, s_fu.basis;
      Eigen::PartialPivLU<Eigen::MatrixXd> wl(wmat);
      if (!(wl.rcond() > 1e-12)) continue;
      wi = wl.inverse();
    }
    Eigen::MatrixXd mc(na, p);
    if (na > 0) {
      mc.col(0) = -lu.solve(lt);
      for (int j = 1; j < p; ++j) mc.col(j) = lu.solve(mc.col(j - 1));
    }
    // End derivatives as functionals of the Bernstein control points b (degree p - 1), built
    // directly (forward / backward differences): products with the monomial basis cancel.
    const Eigen::MatrixXd d0f = bernstein_end_derivatives(p, false);
    const Eigen::MatrixXd d1f = bernstein_end_derivatives(p, true);
    Eigen::MatrixXd me = Eigen::MatrixXd::Zero(p, p);
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(p);
    int row = 0;
    for (int j = 0; j < a.n_i; ++j, ++row) {
      if (j < p) me.row(row) = d0f.row(j);
      rhs(row) = pin_value(task, false, j, tf);
    }
    for (int j = 0; j < a.n_f; ++j, ++row) {
      if (j < p) me.row(row) = d1f.row(j);
      rhs(row) = pin_value(task, true, j, tf);
    }
    if (nsu > 0) {
      // An orthonormal basis of the left invariant subspace of the cancelled zeros: it
      // annihilates the others' right subspaces as the rows of W^-1 do, but mixes the zeros'
      // conditions without amplifying them.
      const Eigen::MatrixXd u = invariant_subspace(at.transpose(), [&](std::complex<double> z) {
                                  return unstable(z) && std::abs(z) < cut;
                                }).basis.transpose();
      const Eigen::MatrixXd um = u * mc;  // nsu x p: U m_j
      me.middleRows(row, nsu) = um * d0f;
      rhs.segment(row, nsu) = u * mc.col(0) * task.y0;
      row += nsu;
      me.middleRows(row, nsu) = um * d1f;
      rhs.segment(row, nsu) = u * mc.col(0) * task.yf;
      row += nsu;
    }
    const Eigen::MatrixXd bern = bernstein_to_monomial(p);
    a.rows = me;
    Eigen::VectorXd re = rhs;
    if (nsu > 0) {
      // The zero-dynamics rows carry large components along the pins (they involve every
      // derivative at the ends, the pinned ones too): remove them with the pins' own values
      // (row operations, the same solution), which leaves what the pins do not already fix.
      // With P = R^T Q^T the pins read Q^T b = g = R^-T h, so r b = v becomes
      // r (I - Q Q^T) b = v - (r Q) g.
      const int np = a.n_i + a.n_f;
      Eigen::HouseholderQR<Eigen::MatrixXd> qr(me.topRows(np).transpose());
      const Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(p, np);
      const Eigen::MatrixXd rt = qr.matrixQR().topRows(np).triangularView<Eigen::Upper>();
      const Eigen::VectorXd gq = rt.transpose().triangularView<Eigen::Lower>().solve(re.head(np));
      const Eigen::MatrixXd rq = me.bottomRows(p - np) * q;
      me.bottomRows(p - np) -= rq * q.transpose();
      re.tail(p - np) -= rq * gq;
    }
    const EquilibratedSolve sol = solve_equilibrated(me, re);
    a.condition = sol.condition;
    a.b = sol.x;
    a.c = bern * a.b;
    a.ub = particular_input_points(scb, mc, a.b, tf);
    // What the closed form drops: the unstable parts of the zero dynamics' mismatch at 0 and tf.
    a.residual = 0.0;
    if (na > 0 && a.c.allFinite()) {
      const Eigen::VectorXd xp0 = mc * (d0f * a.b), xp1 = mc * (d1f * a.b);
      double cmax = 0.0;
      for (int i = 0; i <= 50; ++i) cmax = std::max(cmax, std::abs(poly_asc(a.c, i / 50.0)));
      const double scale = std::max(
          {mc.col(0).norm() * std::max({std::abs(task.y0), std::abs(task.yf), cmax}), 1e-300});
      const Eigen::VectorXd d0 = wi * (mc.col(0) * task.y0 - xp0);
      Eigen::VectorXd xa1 = xp1;
      if (ns > 0) xa1 += vs.basis * (vs.restriction.exp() * d0.head(ns));
      const Eigen::VectorXd d1 = wi * (xa1 - mc.col(0) * task.yf);
      a.residual = std::max(d0.tail(nsu + nfu).norm(), d1.tail(nsu + nfu).norm()) / scale;
    } else if (!a.c.allFinite()) {
      a.residual = INFINITY;
    }
    // An ill-conditioned solve can meet every condition with a wild polynomial: a tip motion
    // from y0 to yf that leaves twice their range is no plan (seven modes: 6.5 km).
    const double span =
        std::max({std::abs(task.y0), std::abs(task.yf), std::abs(task.yf - task.y0)});
    a.ok = a.condition < kMaxCondition && a.residual < kFastZeroResidual &&
           monomial_evaluation_error(a.b, a.c, std::max(std::abs(task.y0), std::abs(task.yf))) <=
               kMonomialEvaluationTolerance &&
           monomial_evaluation_error(a.ub, bern * a.ub, 0.0) <= kMonomialEvaluationTolerance &&
           a.b.cwiseAbs().maxCoeff() <= kMaxControlPointRange * span;
    if (a.ok || (!best.ok && a.residual < best.residual)) {
      best = a;
      winv = wi;
      mcols = mc;
    }
  }
  if (!best.ok) {
    std::ostringstream os;
    os << "plan_stable_inversion: no plan meets the unstable-zero conditions: ";
    if (best.c.size() == 0) {
      os << "the zero dynamics' invariant subspaces are dependent";
    } else {
      os << "the best (" << best.n_i << " conditions at t = 0, " << best.n_f << " at tf, "
         << best.n_su << " unstable zero(s) cancelled exactly, " << best.replaced
         << " fast one(s) replaced by end pins) has condition " << best.condition << " and leaves "
         << best.residual << " of the zero dynamics' scale in unstable modes (at most "
         << kFastZeroResidual << ")";
    }
    os << ". Unstable zeros:";
    for (Eigen::Index i = 0; i < zeta.size(); ++i) {
      if (unstable(zeta(i))) os << " " << zeta(i) / tf;
    }
    os << " rad/s: design on a model without the fastest (fewer modes: --modes K; a higher "
          "fast-zero ratio) "
          "or with a longer tf";
    throw std::domain_error(os.str());
  }

  // The plan, in the fields the transfer-function form fills.
  InversionPlan plan;
  plan.special_coordinates = true;
  plan.fast_zeros_replaced = best.replaced;
  plan.tf_s = tf;
  plan.y0 = task.y0;
  plan.yf = task.yf;
  plan.num = scb.beta * model::poly_from_roots(zeta / tf);  // beta = C A^(r-1) B, the gain
  plan.den = model::poly_from_roots(gi.poles());
  plan.zeros = zeta / tf;
  plan.zero_unstable.resize(zeta.size());
  for (Eigen::Index i = 0; i < zeta.size(); ++i) plan.zero_unstable[i] = unstable(zeta(i));
  plan.conditions = static_cast<int>(best.c.size());
  plan.condition_number = best.condition;
  {
    // The same rows on monomials of t in seconds (b = T^-1 c, c_k = tf^k c_sec_k).
    Eigen::MatrixXd sec =
        best.rows * bernstein_to_monomial(static_cast<int>(best.b.size())).inverse();
    for (Eigen::Index k = 0; k < sec.cols(); ++k)
      sec.col(k) *= std::pow(tf, static_cast<double>(k));
    plan.monomial_condition_number = cond_equilibrated(sec);
  }
  const Eigen::VectorXd& c = best.c;  // evaluates in monomials: part of best.ok
  const int p = static_cast<int>(c.size());
  plan.output_coefficients_normalized = c;
  plan.output_control_points = best.b;
  plan.output_coefficients.resize(p);
  for (int k = 0; k < p; ++k)
    plan.output_coefficients(k) = c(k) / std::pow(tf, static_cast<double>(k));
  // u_p from its control points (particular_input_points), whose monomial form was checked.
  const Eigen::VectorXd up = bernstein_to_monomial(p) * best.ub;
  plan.particular_control_points = best.ub;
  plan.particular_coefficients_normalized = up;
  plan.particular_coefficients.resize(p);
  for (int k = 0; k < p; ++k)
    plan.particular_coefficients(k) = up(k) / std::pow(tf, static_cast<double>(k));
  const Eigen::VectorXd m0 = na > 0 ? Eigen::VectorXd(mcols.col(0)) : Eigen::VectorXd();
  const double rest_gain = -((na > 0 ? scb.e_da.dot(m0) : 0.0) + scb.e_d(0)) / scb.beta;
  plan.u_final = rest_gain * task.yf;
  plan.u_initial = rest_gain * task.y0;
  plan.held = true;
  plan.omega = 1.0;
  Eigen::VectorXd d0 = Eigen::VectorXd::Zero(na), d1 = Eigen::VectorXd::Zero(na);
  if (na > 0) {
    const int pb = static_cast<int>(best.b.size());
    d0 = m0 * task.y0 - mcols * (bernstein_end_derivatives(pb, false) * best.b);
    Eigen::VectorXd xa1 = mcols * (bernstein_end_derivatives(pb, true) * best.b);
    const Eigen::VectorXd h0 = (winv * d0).head(ns);
    if (ns > 0) xa1 += vs.basis * (vs.restriction.exp() * h0);
    d1 = xa1 - m0 * task.yf;
    plan.stable_basis = -(scb.e_da * vs.basis) / scb.beta;  // 1 x ns: stable coordinates -> u
    plan.stable_restriction = vs.restriction;
    plan.stable_state_at_0 = h0;
    plan.stable_state_at_tf = (winv * d1).head(ns);
    if (ns > 0) {
      Eigen::EigenSolver<Eigen::MatrixXd> es(vs.restriction);
      const Eigen::MatrixXcd x = es.eigenvectors();
      Eigen::JacobiSVD<Eigen::MatrixXcd> xs(x);
      const double cx = xs.singularValues()(0) / xs.singularValues()(x.cols() - 1);
      if (std::isfinite(cx) && cx < 1e8) {
        const Eigen::RowVectorXcd left = plan.stable_basis.row(0).cast<std::complex<double>>() * x;
        const auto xl = x.partialPivLu();
        plan.stable_modes = es.eigenvalues();
        plan.stable_weights_0 = left.transpose().cwiseProduct(
            xl.solve(plan.stable_state_at_0.cast<std::complex<double>>()));
        plan.stable_weights_tf = left.transpose().cwiseProduct(
            xl.solve(plan.stable_state_at_tf.cast<std::complex<double>>()));
      }
    }
  }
  double up_max = 0;
  for (int i = 0; i <= 50; ++i) up_max = std::max(up_max, std::abs(poly_asc(up, i / 50.0)));
  up_max = std::max(up_max, 1e-300);
  // A_i per zero: u_h = -(E_da / beta) e^{A tau} d0 = sum_i A_i e^{zeta_i tau}.
  if (na > 0) {
    Eigen::EigenSolver<Eigen::MatrixXd> es(at);
    const Eigen::MatrixXcd x = es.eigenvectors();
    Eigen::JacobiSVD<Eigen::MatrixXcd> xs(x);
    const double cx = xs.singularValues()(0) / xs.singularValues()(na - 1);
    const Eigen::RowVectorXcd ex = scb.e_da.cast<std::complex<double>>() * x / (-scb.beta);
    if (std::isfinite(cx) && cx < 1e10) {
      plan.zeros = es.eigenvalues() / tf;  // the order of the coefficients
      for (int i = 0; i < na; ++i) plan.zero_unstable[i] = unstable(es.eigenvalues()(i));
      const auto xl = x.partialPivLu();
      const Eigen::VectorXcd a0 = xl.solve(d0.cast<std::complex<double>>());
      const Eigen::VectorXcd a1 = xl.solve(d1.cast<std::complex<double>>());
      plan.transient_coefficients = ex.transpose().cwiseProduct(a0);
      plan.post_coefficients = ex.transpose().cwiseProduct(a1);
      for (int i = 0; i < na; ++i) {
        if (!plan.zero_unstable[i]) continue;
        plan.unstable_mode_residual = std::max(plan.unstable_mode_residual,
                                               std::abs(plan.transient_coefficients(i)) / up_max);
        plan.post_unstable_mode_residual = std::max(plan.post_unstable_mode_residual,
                                                    std::abs(plan.post_coefficients(i)) / up_max);
      }
    } else {
      const int nu = na - ns;
      plan.unstable_mode_residual = (winv * d0).tail(nu).norm() * ex.norm() / up_max;
      plan.post_unstable_mode_residual = (winv * d1).tail(nu).norm() * ex.norm() / up_max;
    }
  }
  double slowest = INFINITY;
  for (Eigen::Index i = 0; i < zeta.size(); ++i) {
    if (!unstable(zeta(i))) slowest = std::min(slowest, -zeta(i).real() / tf);
  }
  plan.settle_time_s = tf + (std::isfinite(slowest) ? 21.0 / slowest : 0.0);
  return plan;
}

}  // namespace detail
}  // namespace flexid::control
