#include "flexid/control/stable_inversion.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/control/riccati.hpp"
#include "flexid/control/special_coordinates.hpp"
#include "flexid/model/polynomial.hpp"
#include "internal.hpp"

namespace flexid::control {
namespace {

// k! / (k - j)!, 0 when j > k.
double falling(int k, int j) {
  if (j > k) return 0.0;
  double r = 1.0;
  for (int i = 0; i < j; ++i) r *= (k - i);
  return r;
}

double poly_asc(const Eigen::VectorXd& c, double x, int derivative = 0) {
  double acc = 0.0;
  for (Eigen::Index k = c.size() - 1; k >= derivative; --k) {
    acc = acc * x + c(k) * falling(static_cast<int>(k), derivative);
  }
  return acc;
}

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

constexpr double kMonomialEvaluationTolerance = 1e-6;
// Bernstein control points bound the polynomial (convex hull): at most this times the motion's
// range.
constexpr double kMaxControlPointRange = 2.0;

// The j-th derivative's control points (degree p - 1 - j; empty beyond the degree).
Eigen::VectorXd bernstein_differences(const Eigen::VectorXd& b, int j) {
  const Eigen::Index p = b.size();
  if (j >= p) return Eigen::VectorXd();
  Eigen::VectorXd w = b;
  for (int k = 1; k <= j; ++k) {
    for (Eigen::Index i = 0; i + k < p; ++i) w(i) = (p - k) * (w(i + 1) - w(i));
  }
  return w.head(p - j);
}

double de_casteljau(Eigen::VectorXd w, double tau) {
  if (w.size() == 0) return 0.0;
  for (Eigen::Index r = 1; r < w.size(); ++r)
    for (Eigen::Index k = 0; k + r < w.size(); ++k) w(k) = (1 - tau) * w(k) + tau * w(k + 1);
  return w(0);
}

}  // namespace

namespace detail {

// Monomial coefficients c (in tau) of the Bernstein basis of degree p - 1 on [0, 1]: c = T b.
// Unknowns in this basis make the end-derivative conditions nearly triangular in the first and
// last control points, which keeps the systems well conditioned where the monomials in tau are
// not (cond ~1e13 at p = 16).
Eigen::MatrixXd bernstein_to_monomial(int p) {
  const int deg = p - 1;
  Eigen::MatrixXd bern = Eigen::MatrixXd::Zero(p, p);
  auto binom = [](int n, int k) {
    double r = 1;
    for (int i = 1; i <= k; ++i) r = r * (n - k + i) / i;
    return r;
  };
  for (int j = 0; j <= deg; ++j)
    for (int i = 0; i <= deg - j; ++i)
      bern(j + i, j) = binom(deg, j) * binom(deg - j, i) * ((i % 2) ? -1.0 : 1.0);
  return bern;
}

// The j-th derivative of the Bernstein polynomial of degree d = b.size() - 1 with control points
// b, as control points of the same degree: d!/(d-j)! times the j-th forward differences (degree
// d - j), raised back to degree d (each raise takes convex combinations of neighbours), O(d j).
// Sums of derivatives formed this way stay on control points of the size of the polynomial's
// values; formed on monomials, their coefficients carry the factorials (u_p of seven modes:
// coefficients to 4e7 for a value of 7e-3, wrong in the third digit at tf).
Eigen::VectorXd bernstein_derivative(const Eigen::VectorXd& b, int j) {
  const Eigen::Index p = b.size();
  const int d = static_cast<int>(p) - 1;
  if (j > d) return Eigen::VectorXd::Zero(p);
  Eigen::VectorXd w(p);
  w.head(p - j) = bernstein_differences(b, j);
  // Degree q -> q + 1 in place, from the top: new_i = i/(q+1) old_(i-1) + (1 - i/(q+1)) old_i.
  for (int q = d - j; q < d; ++q) {
    w(q + 1) = w(q);
    for (int i = q; i >= 1; --i) {
      const double t = static_cast<double>(i) / (q + 1);
      w(i) = t * w(i - 1) + (1 - t) * w(i);
    }
  }
  return w;
}

Eigen::VectorXd binomial_row(int degree) {
  Eigen::VectorXd c(degree + 1);
  c(0) = 1.0;
  for (int i = 1; i <= degree; ++i) c(i) = c(i - 1) * (degree - i + 1) / i;
  return c;
}

void bernstein_basis(const Eigen::Ref<const Eigen::VectorXd>& binom, double tau,
                     Eigen::Ref<Eigen::VectorXd> out) {
  const Eigen::Index d = out.size() - 1;
  // (1 - tau)^(d - i) from the right, tau^i from the left.
  double v = 1.0;
  for (Eigen::Index i = d; i >= 0; --i, v *= 1.0 - tau) out(i) = v;
  v = 1.0;
  for (Eigen::Index i = 0; i <= d; ++i, v *= tau) out(i) *= binom(i) * v;
}

}  // namespace detail

namespace {

using detail::bernstein_derivative;
using detail::bernstein_to_monomial;

// Row j: the j-th derivative at tau = 0 (at_end: tau = 1) of the Bernstein polynomial of degree
// p - 1 as a functional of its control points: d!/(d-j)! times the j-th forward (backward)
// difference of the first (last) j + 1 points.
Eigen::MatrixXd bernstein_end_derivatives(int p, bool at_end) {
  const int d = p - 1;
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(p, p);
  for (int j = 0; j <= d; ++j) {
    double binom = 1.0;  // C(j, i)
    for (int i = 0; i <= j; ++i) {
      const double f = falling(d, j) * binom;
      if (at_end)
        m(j, d - i) = ((i % 2) ? -1.0 : 1.0) * f;
      else
        m(j, i) = (((j - i) % 2) ? -1.0 : 1.0) * f;
      binom = binom * (j - i) / (i + 1);
    }
  }
  return m;
}

// The plan is stored and evaluated (here, in controller files, on the rig) as a polynomial in
// monomials of tau; a high degree with large alternating coefficients cancels catastrophically
// (seven modes: 46 coefficients up to 1e19, y_d evaluated to 3e17 m). Refuse such a plan rather
// than write it: compare with de Casteljau on the control points.
// Relative to the larger of min_scale and the polynomial's largest value.
double monomial_evaluation_error(const Eigen::VectorXd& b, const Eigen::VectorXd& c,
                                 double min_scale) {
  double err = 0.0, scale = std::max(min_scale, 1e-300);
  for (int i = 0; i <= 200; ++i) {
    const double tau = i / 200.0, v = de_casteljau(b, tau);
    scale = std::max(scale, std::abs(v));
    err = std::max(err, std::abs(v - poly_asc(c, tau)));
  }
  return err / scale;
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

// Row equilibration, then an SVD solve (p is small) that also gives the conditioning.
struct EquilibratedSolve {
  Eigen::VectorXd x;
  double condition = INFINITY;
};
EquilibratedSolve solve_equilibrated(Eigen::MatrixXd m, Eigen::VectorXd rhs) {
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    const double nr = m.row(i).norm();
    if (nr > 0) {
      m.row(i) /= nr;
      rhs(i) /= nr;
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::VectorXd sv = svd.singularValues();
  EquilibratedSolve out;
  out.condition = sv(sv.size() - 1) > 0 ? sv(0) / sv(sv.size() - 1) : INFINITY;
  out.x = svd.solve(rhs);
  return out;
}

double cond_equilibrated(Eigen::MatrixXd m) {
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    const double nr = m.row(i).norm();
    if (nr > 0) m.row(i) /= nr;
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m);
  const Eigen::VectorXd sv = svd.singularValues();
  return sv(sv.size() - 1) > 0 ? sv(0) / sv(sv.size() - 1) : INFINITY;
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

}  // namespace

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
    if (auto plan = plan_in_special_coordinates(g, output, input, task)) return *std::move(plan);
    throw;
  }
}

double InversionPlan::output(double t, int derivative) const {
  if (t <= 0) return derivative == 0 ? y0 : 0.0;
  if (t >= tf_s) return derivative == 0 ? yf : 0.0;
  const double v =
      output_control_points.size() > 0
          ? de_casteljau(bernstein_differences(output_control_points, derivative), t / tf_s)
          : poly_asc(output_coefficients_normalized, t / tf_s, derivative);
  return v / std::pow(tf_s, derivative);
}

Eigen::VectorXd InversionPlan::tabulate_output(double ts, double t_end, int derivative) const {
  if (!(ts > 0) || !(t_end >= 0) || derivative < 0) {
    throw std::invalid_argument(
        "tabulate_output: sample period must be > 0, t_end >= 0 and the "
        "derivative >= 0");
  }
  const Eigen::Index n = static_cast<Eigen::Index>(std::floor(t_end / ts + 1e-9)) + 1;
  Eigen::VectorXd out(n);
  const Eigen::VectorXd w = output_control_points.size() > 0
                                ? bernstein_differences(output_control_points, derivative)
                                : Eigen::VectorXd();
  const Eigen::VectorXd binom =
      detail::binomial_row(std::max<int>(static_cast<int>(w.size()) - 1, 0));
  Eigen::VectorXd basis(std::max<Eigen::Index>(w.size(), 1));
  const double scale = 1.0 / std::pow(tf_s, derivative);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double t = i * ts;
    if (t <= 0 || t >= tf_s || output_control_points.size() == 0) {
      out(i) = output(t, derivative);
    } else if (w.size() == 0) {
      out(i) = 0.0;
    } else {
      detail::bernstein_basis(binom, t / tf_s, basis);
      out(i) = w.dot(basis) * scale;
    }
  }
  return out;
}

double InversionPlan::input(double t) const {
  if (t < 0) return u_initial;
  const double tau = t / tf_s;
  if (tau <= 1.0) {
    double u = particular_control_points.size() > 0
                   ? de_casteljau(particular_control_points, tau)
                   : poly_asc(particular_coefficients_normalized, tau);
    if (stable_modes.size() > 0) {
      std::complex<double> acc = 0.0;
      for (Eigen::Index i = 0; i < stable_modes.size(); ++i)
        acc += stable_weights_0(i) * std::exp(stable_modes(i) * tau);
      u += acc.real();
    } else if (stable_state_at_0.size() > 0) {
      const Eigen::MatrixXd e = (stable_restriction * tau).exp();
      u += stable_basis.row(0).dot(e * stable_state_at_0);
    }
    return u;
  }
  if (held) {
    double u = u_final;
    if (stable_modes.size() > 0) {
      std::complex<double> acc = 0.0;
      for (Eigen::Index i = 0; i < stable_modes.size(); ++i)
        acc += stable_weights_tf(i) * std::exp(stable_modes(i) * (tau - 1.0));
      u += acc.real();
    } else if (stable_state_at_tf.size() > 0) {
      const Eigen::MatrixXd e = (stable_restriction * (tau - 1.0)).exp();
      u += stable_basis.row(0).dot(e * stable_state_at_tf);
    }
    return u;
  }
  if (post_state.size() == 0) return u_final;
  const Eigen::MatrixXd e = (companion * (tau - 1.0)).exp();
  return u_final + (e * post_state)(0);
}

Eigen::VectorXd InversionPlan::tabulate_input(double ts, double t_end) const {
  if (!(ts > 0) || !(t_end >= 0)) {
    throw std::invalid_argument("tabulate_input: sample period must be > 0 and t_end >= 0");
  }
  const Eigen::Index n = static_cast<Eigen::Index>(std::floor(t_end / ts + 1e-9)) + 1;
  Eigen::VectorXd out(n);
  // The stable transients are propagated with one exponential per sample (decaying: no growth
  // of rounding errors).
  const Eigen::Index k = stable_state_at_0.size();
  Eigen::MatrixXd phi =
      k > 0 ? Eigen::MatrixXd((stable_restriction * (ts / tf_s)).exp()) : Eigen::MatrixXd();
  Eigen::VectorXd z0 = stable_state_at_0;
  bool post_started = false;
  Eigen::VectorXd z1, tmp(k);  // tmp: products without a temporary per sample
  const Eigen::Index pc = particular_control_points.size();
  const Eigen::VectorXd binom =
      detail::binomial_row(static_cast<int>(std::max<Eigen::Index>(pc - 1, 0)));
  Eigen::VectorXd basis(std::max<Eigen::Index>(pc, 1));
  for (Eigen::Index i = 0; i < n; ++i) {
    const double t = i * ts, tau = t / tf_s;
    if (tau <= 1.0 || !held) {
      if (tau <= 1.0) {
        double u;
        if (pc > 0) {
          detail::bernstein_basis(binom, tau, basis);
          u = particular_control_points.dot(basis);
        } else {
          u = poly_asc(particular_coefficients_normalized, tau);
        }
        if (k > 0) {
          u += stable_basis.row(0).dot(z0);
          tmp.noalias() = phi * z0;
          z0.swap(tmp);
        }
        out(i) = u;
      } else {
        out(i) = input(t);
      }
    } else {
      if (!post_started) {
        post_started = true;
        z1 = k > 0 ? Eigen::VectorXd((stable_restriction * (tau - 1.0)).exp() * stable_state_at_tf)
                   : Eigen::VectorXd();
      }
      double u = u_final;
      if (k > 0) {
        u += stable_basis.row(0).dot(z1);
        tmp.noalias() = phi * z1;
        z1.swap(tmp);
      }
      out(i) = u;
    }
  }
  return out;
}

Eigen::MatrixXd simulate_continuous(const model::LinearModel& g,
                                    const std::function<double(double)>& u, double ts, int samples,
                                    int substeps, const Eigen::VectorXd& x0) {
  if (!g.is_continuous() || g.inputs() != 1) {
    throw std::invalid_argument("simulate_continuous: needs a continuous single-input model");
  }
  const int n = g.states();
  Eigen::VectorXd x = x0.size() == n ? x0 : Eigen::VectorXd::Zero(n);
  Eigen::MatrixXd out(samples, n);
  const double h = ts / substeps;
  const Eigen::MatrixXd& a = g.a();
  const Eigen::VectorXd b = g.b().col(0);
  for (int k = 0; k < samples; ++k) {
    out.row(k) = x.transpose();
    for (int s = 0; s < substeps; ++s) {
      const double t = k * ts + s * h;
      const double u0 = u(t), um = u(t + 0.5 * h), u1 = u(t + h);
      const Eigen::VectorXd k1 = a * x + b * u0;
      const Eigen::VectorXd k2 = a * (x + 0.5 * h * k1) + b * um;
      const Eigen::VectorXd k3 = a * (x + 0.5 * h * k2) + b * um;
      const Eigen::VectorXd k4 = a * (x + h * k3) + b * u1;
      x += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
  }
  return out;
}

}  // namespace flexid::control
