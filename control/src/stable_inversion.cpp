// plan_stable_inversion's entry points and its transfer-function (zero-pole-gain) form.
#include "flexid/control/stable_inversion.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

#include "flexid/control/riccati.hpp"
#include "flexid/model/polynomial.hpp"
#include "internal.hpp"
#include "inversion_internal.hpp"

namespace flexid::control {
namespace {

using detail::bernstein_to_monomial;
using detail::cond_equilibrated;
using detail::EquilibratedSolve;
using detail::falling;
using detail::kMonomialEvaluationTolerance;
using detail::monomial_evaluation_error;
using detail::poly_asc;
using detail::solve_equilibrated;

Eigen::VectorXd ascending(const Eigen::VectorXd& desc) { return desc.reverse(); }

// Everything that depends on the time unit T (T = tf: normalized time; T = 1: seconds).
struct System {
  Eigen::MatrixXd m;  // p x p constraint matrix (rows not yet equilibrated)
  Eigen::VectorXd rhs;
  Eigen::MatrixXd mp;  // (p + q) x p: output coefficients -> particular-solution coefficients
  Eigen::MatrixXd f;   // companion of the zero dynamics in scaled derivative coordinates
  Eigen::MatrixXd wu;  // n_u x m left unstable basis
  InvariantSubspace stable;
  Eigen::VectorXd xi0, xi_final;
  double omega = 1, t_end = 1, u_final = 0;
  int q = 0;
};

struct Prepared {
  Eigen::VectorXcd zeros, poles;  // in rad/s
  double gain = 0;                // num = gain prod(s - zeros), den = prod(s - poles)
  int q = 0;                      // zeros at the origin
  int n_i = 0, n_f = 0, n_u = 0;
  int p = 0;
};

// d/dt^j xi of u_p at time x (units of the system): E (m x (p+q)).
Eigen::MatrixXd derivative_rows(int m, int cols, double x, double omega) {
  Eigen::MatrixXd e = Eigen::MatrixXd::Zero(m, cols);
  for (int j = 0; j < m; ++j) {
    for (int k = j; k < cols; ++k)
      e(j, k) = falling(k, j) * std::pow(x, k - j) / std::pow(omega, j);
  }
  return e;
}

System build_system(const Prepared& pr, const InversionTask& task, double unit,
                    const std::function<bool(std::complex<double>)>& unstable) {
  System s;
  const int p = pr.p, q = pr.q;
  const int m = static_cast<int>(pr.zeros.size());
  const int n = static_cast<int>(pr.poles.size());
  s.q = q;
  s.t_end = task.tf_s / unit;
  // Coefficients in the time unit, from the roots scaled by it: num(sigma / unit) and
  // den(sigma / unit), both times unit^n (a common factor leaves num(D) u = den(D) y as it is).
  // Never from coefficients in s: those of five flexible modes span 1e25.
  const Eigen::VectorXd nu =
      ascending(model::poly_from_roots(pr.zeros * unit)) * (pr.gain * std::pow(unit, n - m));
  const Eigen::VectorXd de = ascending(model::poly_from_roots(pr.poles * unit));
  // f = den(D) y_d ; ntilde(D) g = f ; u_p = D^-q g.
  Eigen::MatrixXd fm = Eigen::MatrixXd::Zero(p, p);
  for (int k = 0; k < p; ++k) {
    for (int j = 0; j <= n && k + j < p; ++j) fm(k, k + j) += de(j) * falling(k + j, j);
  }
  Eigen::MatrixXd nm = Eigen::MatrixXd::Zero(p, p);
  for (int k = 0; k < p; ++k) {
    for (int j = 0; j + q <= m && k + j < p; ++j) nm(k, k + j) += nu(j + q) * falling(k + j, j);
  }
  const Eigen::MatrixXd g = nm.triangularView<Eigen::Upper>().solve(fm);
  s.mp = Eigen::MatrixXd::Zero(p + q, p);
  for (int k = 0; k < p; ++k) s.mp.row(k + q) = g.row(k) / falling(k + q, q);

  double omega = 1.0;
  for (Eigen::Index i = 0; i < pr.zeros.size(); ++i) {
    omega = std::max(omega, std::abs(pr.zeros(i)) * unit);
  }
  s.omega = omega;
  // Companion of num in the derivative coordinates xi_j = u^(j) / omega^j: its last row is
  // omega times the monic polynomial whose roots are the zeros in units of omega (|root| <= 1).
  s.f = Eigen::MatrixXd::Zero(m, m);
  for (int j = 0; j + 1 < m; ++j) s.f(j, j + 1) = omega;
  if (m > 0) {
    const Eigen::VectorXd monic = ascending(model::poly_from_roots(pr.zeros * (unit / omega)));
    for (int j = 0; j < m; ++j) s.f(m - 1, j) = -monic(j) * omega;
  }
  if (m > 0) {
    s.wu = invariant_subspace(s.f.transpose(), unstable).basis.transpose();
    s.stable = invariant_subspace(s.f, [&](std::complex<double> z) { return !unstable(z); });
  } else {
    s.wu.resize(0, 0);
    s.stable.basis.resize(0, 0);
    s.stable.restriction.resize(0, 0);
  }
  if (s.wu.rows() != pr.n_u) {
    throw std::domain_error("plan_stable_inversion: " + std::to_string(s.wu.rows()) +
                            " unstable modes in the zero dynamics, " + std::to_string(pr.n_u) +
                            " unstable zeros: zeros too close to the imaginary axis");
  }
  s.xi0 = Eigen::VectorXd::Zero(m);
  for (int j = 0; j < m && j < static_cast<int>(task.initial_input_derivatives.size()); ++j) {
    s.xi0(j) = task.initial_input_derivatives[j] * std::pow(unit, j) / std::pow(omega, j);
  }
  const double f_final = de(0) * task.yf;
  if (q > 0) {
    if (std::abs(f_final) > 1e-12 * (de.cwiseAbs().maxCoeff() * std::abs(task.yf) + 1e-300)) {
      throw std::domain_error(
          "plan_stable_inversion: the transfer function has a zero at s = 0 and no pole there: "
          "holding y = yf != 0 needs an unbounded input; the plan cannot meet its constraints");
    }
    s.u_final = 0.0;
  } else {
    s.u_final = m >= 0 ? f_final / nu(0) : 0.0;
  }
  s.xi_final = Eigen::VectorXd::Zero(m);
  if (m > 0) s.xi_final(0) = s.u_final;

  s.m = Eigen::MatrixXd::Zero(p, p);
  s.rhs = Eigen::VectorXd::Zero(p);
  int row = 0;
  for (int j = 0; j < pr.n_i; ++j, ++row) {
    s.m(row, j) = falling(j, j);
    double v = j == 0 ? task.y0
                      : (j - 1 < static_cast<int>(task.initial_output_derivatives.size())
                             ? task.initial_output_derivatives[j - 1]
                             : 0.0);
    s.rhs(row) = v * std::pow(unit, j);
  }
  for (int j = 0; j < pr.n_f; ++j, ++row) {
    for (int k = j; k < p; ++k) s.m(row, k) = falling(k, j) * std::pow(s.t_end, k - j);
    double v = j == 0 ? task.yf
                      : (j - 1 < static_cast<int>(task.final_output_derivatives.size())
                             ? task.final_output_derivatives[j - 1]
                             : 0.0);
    s.rhs(row) = v * std::pow(unit, j);
  }
  if (pr.n_u > 0) {
    s.m.middleRows(row, pr.n_u) = s.wu * derivative_rows(m, p + q, 0.0, omega) * s.mp;
    s.rhs.segment(row, pr.n_u) = s.wu * s.xi0;
    row += pr.n_u;
    if (task.hold_after_tf) {
      s.m.middleRows(row, pr.n_u) = s.wu * derivative_rows(m, p + q, s.t_end, omega) * s.mp;
      s.rhs.segment(row, pr.n_u) = s.wu * s.xi_final;
      row += pr.n_u;
    }
  }
  return s;
}

void check_monomial_evaluation(const Eigen::VectorXd& b, const Eigen::VectorXd& c,
                               const InversionTask& task) {
  const double err =
      monomial_evaluation_error(b, c, std::max(std::abs(task.y0), std::abs(task.yf)));
  if (!(err <= kMonomialEvaluationTolerance)) {
    std::ostringstream os;
    os << "plan_stable_inversion: the planned output (degree " << b.size() - 1
       << ") cannot be evaluated in monomials of t: error " << err << " of its scale (at most "
       << kMonomialEvaluationTolerance << "); design on fewer modes (--modes K)";
    throw std::domain_error(os.str());
  }
}

}  // namespace

InversionTask seed_eq320_task(double tf_s, double yf) {
  InversionTask t;
  t.tf_s = tf_s;
  t.yf = yf;
  t.initial_output_conditions = 4;
  t.final_output_conditions = 6;
  t.hold_after_tf = false;
  return t;
}

namespace {

void check_task(const InversionTask& task) {
  if (!(task.tf_s > 0) || !std::isfinite(task.tf_s)) {
    throw std::invalid_argument("plan_stable_inversion: tf must be > 0 s, got " +
                                std::to_string(task.tf_s));
  }
  if (!std::isfinite(task.y0) || !std::isfinite(task.yf)) {
    throw std::invalid_argument("plan_stable_inversion: y0 and yf must be finite");
  }
  for (double v : task.initial_output_derivatives)
    if (!std::isfinite(v))
      throw std::invalid_argument("plan_stable_inversion: non-finite y0 derivative");
  for (double v : task.final_output_derivatives)
    if (!std::isfinite(v))
      throw std::invalid_argument("plan_stable_inversion: non-finite yf derivative");
  for (double v : task.initial_input_derivatives)
    if (!std::isfinite(v))
      throw std::invalid_argument("plan_stable_inversion: non-finite u0 derivative");
}

}  // namespace

InversionPlan plan_stable_inversion(const model::TransferFunction& g, const InversionTask& task) {
  if (g.sample_period_s != 0.0) {
    throw std::invalid_argument(
        "plan_stable_inversion: needs a continuous-time transfer function "
        "(sample period " +
        std::to_string(g.sample_period_s) + " s)");
  }
  // Coefficients a user typed may carry rounding leftovers as leading terms; models go through
  // zero_pole_gain and are never trimmed.
  const Eigen::VectorXd num = model::poly_trim(g.num, 1e-14);
  const Eigen::VectorXd den = model::poly_trim(g.den, 1e-14);
  if (!num.allFinite() || !den.allFinite() || den(0) == 0.0) {
    throw std::invalid_argument(
        "plan_stable_inversion: transfer function has a non-finite or "
        "zero denominator");
  }
  model::ZeroPoleGain z;
  if (num.cwiseAbs().maxCoeff() != 0.0) {
    z.gain = num(0) / den(0);
    z.zeros = model::poly_roots(num);
    z.relative_degree = static_cast<int>(den.size() - num.size());
  }
  z.poles = model::poly_roots(den);
  return plan_stable_inversion(z, task);
}

InversionPlan plan_stable_inversion(const model::ZeroPoleGain& g, const InversionTask& task) {
  if (g.sample_period_s != 0.0) {
    throw std::invalid_argument(
        "plan_stable_inversion: needs a continuous-time model (sample "
        "period " +
        std::to_string(g.sample_period_s) + " s)");
  }
  check_task(task);
  if (!g.zeros.allFinite() || !g.poles.allFinite() || !std::isfinite(g.gain)) {
    throw std::invalid_argument("plan_stable_inversion: non-finite zeros, poles or gain");
  }
  // (Improper is allowed: the input of y/u = s - alpha is planned as well, seed eq. 3.11.)
  if (g.gain == 0.0) {
    throw std::domain_error("plan_stable_inversion: the transfer function is identically zero");
  }
  Prepared pr;
  pr.zeros = g.zeros;
  pr.poles = g.poles;
  pr.gain = g.gain;
  // Zeros at the origin are made exact so that the particular solution is integrated for them.
  const double zscale = std::max(1.0, pr.zeros.size() ? pr.zeros.cwiseAbs().maxCoeff() : 1.0);
  for (Eigen::Index i = 0; i < pr.zeros.size(); ++i) {
    if (std::abs(pr.zeros(i)) <= 1e-9 * zscale) {
      pr.zeros(i) = 0.0;
      ++pr.q;
    }
  }
  const Eigen::VectorXd num = pr.gain * model::poly_from_roots(pr.zeros);
  const Eigen::VectorXd den = model::poly_from_roots(pr.poles);
  const int m = static_cast<int>(pr.zeros.size()), n = static_cast<int>(pr.poles.size());
  const double tol = task.imaginary_axis_tolerance;
  auto unstable = [tol](std::complex<double> z) {
    return z.real() >= -tol * std::max(1.0, std::abs(z));
  };
  auto unstable_scaled = [tol](std::complex<double> z) {
    return z.real() >= -tol * std::abs(z) || std::abs(z) == 0.0;
  };
  InversionPlan plan;
  plan.zero_unstable.resize(pr.zeros.size());
  for (Eigen::Index i = 0; i < pr.zeros.size(); ++i) {
    plan.zero_unstable[i] = unstable(pr.zeros(i));
    if (plan.zero_unstable[i]) ++pr.n_u;
  }
  pr.n_i = task.initial_output_conditions < 0 ? n : task.initial_output_conditions;
  pr.n_f = task.final_output_conditions < 0 ? n : task.final_output_conditions;
  if (task.hold_after_tf) {
    for (double v : task.final_output_derivatives) {
      if (v != 0.0) {
        throw std::invalid_argument(
            "plan_stable_inversion: hold_after_tf needs zero final output derivatives");
      }
    }
  }
  pr.p = pr.n_i + pr.n_f + pr.n_u * (task.hold_after_tf ? 2 : 1);
  if (pr.p < 1) {
    throw std::invalid_argument(
        "plan_stable_inversion: no constraints: set initial/final "
        "output conditions");
  }
  plan.tf_s = task.tf_s;
  plan.y0 = task.y0;
  plan.yf = task.yf;
  plan.num = num;
  plan.den = den;
  plan.zeros = pr.zeros;
  plan.conditions = pr.p;
  plan.held = task.hold_after_tf;
  plan.u_initial = task.initial_input_derivatives.empty() ? 0.0 : task.initial_input_derivatives[0];

  System s = build_system(pr, task, task.tf_s, unstable_scaled);
  // Unknowns in the Bernstein basis of degree p - 1 on [0, 1] (c = T b): the end-derivative
  // conditions become nearly triangular in the first and last control points, which keeps the
  // system well conditioned where the monomials in tau are not (cond ~1e13 at p = 16).
  const Eigen::MatrixXd bern = bernstein_to_monomial(pr.p);
  const EquilibratedSolve sol = solve_equilibrated(s.m * bern, s.rhs);
  plan.condition_number = sol.condition;
  if (!(plan.condition_number < 1e12)) {
    std::ostringstream os;
    os << "plan_stable_inversion: the " << pr.p << " constraints (" << pr.n_i << " at t = 0, "
       << pr.n_f << " at tf, " << pr.n_u << " unstable zero(s)"
       << (task.hold_after_tf ? " at t = 0 and tf" : "") << ") are dependent (condition "
       << plan.condition_number << "): the plan cannot meet them. Unstable zeros:";
    for (Eigen::Index i = 0; i < pr.zeros.size(); ++i) {
      if (plan.zero_unstable[i]) os << " " << pr.zeros(i);
    }
    os << " rad/s; the rows of a zero far beyond the others (|z| tf >> 1) are nearly those of its"
          " neighbours: design on a model without it (fewer modes, a higher fast-zero ratio)";
    throw std::domain_error(os.str());
  }
  const Eigen::VectorXd& bcp = sol.x;
  const Eigen::VectorXd c = bern * bcp;
  check_monomial_evaluation(bcp, c, task);
  try {
    plan.monomial_condition_number =
        cond_equilibrated(build_system(pr, task, 1.0, unstable_scaled).m);
  } catch (const std::exception&) {
    plan.monomial_condition_number = INFINITY;
  }

  plan.omega = s.omega;
  plan.u_final = s.u_final;
  plan.output_coefficients_normalized = c;
  plan.output_control_points = bcp;
  plan.output_coefficients.resize(c.size());
  for (Eigen::Index k = 0; k < c.size(); ++k)
    plan.output_coefficients(k) = c(k) / std::pow(task.tf_s, static_cast<double>(k));
  const Eigen::VectorXd up = s.mp * c;
  plan.particular_coefficients_normalized = up;
  plan.particular_coefficients.resize(up.size());
  for (Eigen::Index k = 0; k < up.size(); ++k)
    plan.particular_coefficients(k) = up(k) / std::pow(task.tf_s, static_cast<double>(k));

  // Homogeneous part: stable subspace coordinates at 0 and (continuation) at tf.
  const Eigen::Index mp_cols = up.size();
  plan.stable_basis = s.stable.basis;
  plan.stable_restriction = s.stable.restriction;
  plan.companion = s.f;
  Eigen::VectorXd xi_h0 = Eigen::VectorXd::Zero(m), xi_h1 = Eigen::VectorXd::Zero(m);
  if (m > 0) {
    xi_h0 = s.xi0 - derivative_rows(m, static_cast<int>(mp_cols), 0.0, s.omega) * up;
    plan.stable_state_at_0 = s.stable.basis.transpose() * xi_h0;
    Eigen::VectorXd xi_tf = derivative_rows(m, static_cast<int>(mp_cols), 1.0, s.omega) * up;
    if (plan.stable_state_at_0.size() > 0) {
      const Eigen::MatrixXd e1 = s.stable.restriction.exp();
      xi_tf += s.stable.basis * (e1 * plan.stable_state_at_0);
    }
    xi_h1 = xi_tf - s.xi_final;
    plan.stable_state_at_tf = s.stable.basis.transpose() * xi_h1;
    plan.post_state = xi_h1;
  }
  if (plan.stable_state_at_0.size() > 0) {
    Eigen::EigenSolver<Eigen::MatrixXd> es(s.stable.restriction);
    const Eigen::MatrixXcd x = es.eigenvectors();
    Eigen::JacobiSVD<Eigen::MatrixXcd> xs(x);
    const double cx = xs.singularValues()(0) / xs.singularValues()(x.cols() - 1);
    if (std::isfinite(cx) && cx < 1e8) {
      const Eigen::RowVectorXcd left = s.stable.basis.row(0).cast<std::complex<double>>() * x;
      const auto lu = x.partialPivLu();
      plan.stable_modes = es.eigenvalues();
      plan.stable_weights_0 = left.transpose().cwiseProduct(
          lu.solve(plan.stable_state_at_0.cast<std::complex<double>>()));
      plan.stable_weights_tf = left.transpose().cwiseProduct(
          lu.solve(plan.stable_state_at_tf.cast<std::complex<double>>()));
    }
  }
  double up_max = 0;
  for (int i = 0; i <= 50; ++i) up_max = std::max(up_max, std::abs(poly_asc(up, i / 50.0)));
  up_max = std::max(up_max, 1e-300);
  // Modal coefficients A_i / C_i for the report (distinct zeros only).
  if (m > 0) {
    Eigen::EigenSolver<Eigen::MatrixXd> es(s.f);
    const Eigen::MatrixXcd x = es.eigenvectors();
    Eigen::JacobiSVD<Eigen::MatrixXcd> xs(x);
    const double cx = xs.singularValues()(0) / xs.singularValues()(m - 1);
    if (std::isfinite(cx) && cx < 1e10) {
      const Eigen::VectorXcd a0 = x.partialPivLu().solve(xi_h0.cast<std::complex<double>>());
      const Eigen::VectorXcd a1 = x.partialPivLu().solve(xi_h1.cast<std::complex<double>>());
      plan.transient_coefficients.resize(m);
      plan.post_coefficients.resize(m);
      // Reorder to the order of plan.zeros (eigenvalues of F are zeros * tf).
      std::vector<bool> used(m, false);
      for (int i = 0; i < m; ++i) {
        int best = -1;
        double err = INFINITY;
        for (int j = 0; j < m; ++j) {
          if (used[j]) continue;
          const double e = std::abs(es.eigenvalues()(j) - pr.zeros(i) * task.tf_s);
          if (e < err) {
            err = e;
            best = j;
          }
        }
        used[best] = true;
        plan.transient_coefficients(i) = x(0, best) * a0(best);
        plan.post_coefficients(i) = x(0, best) * a1(best);
        if (plan.zero_unstable[i]) {
          plan.unstable_mode_residual = std::max(plan.unstable_mode_residual,
                                                 std::abs(plan.transient_coefficients(i)) / up_max);
          plan.post_unstable_mode_residual = std::max(plan.post_unstable_mode_residual,
                                                      std::abs(plan.post_coefficients(i)) / up_max);
        }
      }
    } else {
      if (s.wu.rows() > 0) {
        plan.unstable_mode_residual = (s.wu * xi_h0).norm() / up_max;
        plan.post_unstable_mode_residual = (s.wu * xi_h1).norm() / up_max;
      }
    }
  }
  double slowest = INFINITY;
  for (Eigen::Index i = 0; i < pr.zeros.size(); ++i) {
    if (!plan.zero_unstable[i]) slowest = std::min(slowest, -pr.zeros(i).real());
  }
  plan.settle_time_s = task.tf_s + (std::isfinite(slowest) ? 21.0 / slowest : 0.0);
  return plan;
}

InversionPlan plan_stable_inversion(const model::LinearModel& g, const InversionTask& task,
                                    int output, int input) {
  if (!g.is_continuous()) {
    throw std::invalid_argument(
        "plan_stable_inversion: needs a continuous-time model (got "
        "sample period " +
        std::to_string(g.sample_period_s()) + " s)");
  }
  check_task(task);
  if (output < 0 || output >= g.outputs() || input < 0 || input >= g.inputs()) {
    throw std::invalid_argument("plan_stable_inversion: no channel " + std::to_string(output) +
                                " <- " + std::to_string(input));
  }
  if (detail::has_rounding_feedthrough(g, output, input)) {
    return plan_stable_inversion(detail::without_feedthrough(g, output, input), task, output,
                                 input);
  }
  // The transfer-function form first (the seed's conditions, its accuracy on few modes); when
  // its conditions are dependent, as with more than about three flexible modes, the special
  // coordinates, which need fewer of them and no polynomial in s.
  // Only a plan that cannot meet its conditions (domain_error) falls through; a bad task or
  // model (invalid_argument) is the caller's to fix.
  try {
    return plan_stable_inversion(g.zero_pole_gain(output, input), task);
  } catch (const std::domain_error&) {
    if (auto plan = detail::plan_in_special_coordinates(g, output, input, task))
      return *std::move(plan);
    throw;
  }
}

}  // namespace flexid::control
