#include "flexid/control/planned_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/control/special_coordinates.hpp"
#include "internal.hpp"

// Closed-form state trajectories of a stable-inversion plan (see planned_trajectory.hpp).
namespace flexid::control {

namespace {

using detail::split_zero_dynamics;
using detail::ZeroDynamicsSplit;

// k-th derivative of sum_i c_i x^i (ascending coefficients).
double poly_derivative(const Eigen::VectorXd& c, double x, int k) {
  double acc = 0.0;
  for (Eigen::Index i = c.size() - 1; i >= k; --i) {
    double f = 1.0;
    for (int j = 0; j < k; ++j) f *= static_cast<double>(i - j);
    acc = acc * x + c(i) * f;
  }
  return acc;
}

// Bound of |P^(k)| on [0, 1].
double poly_derivative_scale(const Eigen::VectorXd& c, int k) {
  double s = 0.0;
  for (Eigen::Index i = k; i < c.size(); ++i) {
    double f = 1.0;
    for (int j = 0; j < k; ++j) f *= static_cast<double>(i - j);
    s += std::abs(c(i)) * f;
  }
  return s;
}

PlannedTrajectory replay(const InversionPlan& plan, const model::LinearModel& g, double ts,
                         int samples, int input) {
  PlannedTrajectory out;
  out.closed_form = false;
  out.u = plan.tabulate_input(ts, (samples - 1) * ts);
  const model::LinearModel gi = g.select({0}, {input});
  out.x = simulate_continuous(
      gi, [&](double t) { return plan.input(t); }, ts, samples, 20);
  return out;
}

// planned_trajectory and planned_trajectory_rows: rows == nullptr fills x (samples x n), else
// projected = rows x^T (k x samples) without the whole state trajectory.
PlannedTrajectory planned_core(const InversionPlan& plan, const model::LinearModel& g, double ts,
                               int samples, int output, int input, const Eigen::MatrixXd* rows) {
  if (!g.is_continuous() || input < 0 || input >= g.inputs() || output < 0 ||
      output >= g.outputs()) {
    throw std::invalid_argument("planned_trajectory: needs a continuous model and a valid channel");
  }
  if (!(ts > 0) || samples < 1) {
    throw std::invalid_argument("planned_trajectory: sample period must be > 0 and samples >= 1");
  }
  const int n = g.states();
  const Eigen::VectorXd& a = plan.output_coefficients_normalized;
  const int p = static_cast<int>(a.size()) - 1;
  // The closed form is the exactly tracked trajectory from rest: needs y_d^(1..n-1) = 0 at both
  // ends and the unstable modes at their equilibrium after tf (hold).
  // A D of rounding size (a Tustin/d2c round trip leaves ~1e-20) counts as zero.
  const bool rounding_d = detail::has_rounding_feedthrough(g, output, input);
  bool exact = plan.held && (g.d()(output, input) == 0.0 || rounding_d) && p >= 0;
  // A plan in special coordinates is exact from rest with the chain y^(0..r-1) pinned.
  const int pinned = plan.special_coordinates && exact ? g.relative_degree(output, input) : n;
  for (int j = 1; exact && j < pinned; ++j) {
    const double sc = poly_derivative_scale(a, j) + 1e-300;
    if (std::abs(poly_derivative(a, 0.0, j)) > 1e-8 * sc ||
        std::abs(poly_derivative(a, 1.0, j)) > 1e-8 * sc) {
      exact = false;
    }
  }
  const auto replayed = [&] {
    PlannedTrajectory r = replay(plan, g, ts, samples, input);
    if (rows) {
      r.projected.noalias() = *rows * r.x.transpose();
      r.x.resize(0, 0);
      r.u.resize(0);
    }
    return r;
  };
  if (!exact) return replayed();
  const model::LinearModel gz = rounding_d ? detail::without_feedthrough(g, output, input) : g;
  const SpecialCoordinateBasis scb = special_coordinate_basis(gz, output, input);
  const int r = scb.relative_degree, na = n - r;
  const double tf = plan.tf_s;
  ZeroDynamicsSplit sp;
  // Polynomials on [0, tf] by their Bernstein control points (the plan's; a plan assembled by
  // hand gets them from its monomials, T lower triangular), evaluated on the basis below: its
  // values are positive and sum to one, so nothing cancels near tau = 1, where the monomials of
  // seven modes' zero dynamics lost 1e-4 of the state.
  const Eigen::VectorXd b =
      plan.output_control_points.size() == p + 1
          ? plan.output_control_points
          : Eigen::VectorXd(
                detail::bernstein_to_monomial(p + 1).triangularView<Eigen::Lower>().solve(a));
  Eigen::MatrixXd xb;  // z_p's control points (na x (p + 1))
  Eigen::VectorXd m0;
  if (na > 0) {
    const Eigen::MatrixXd at = tf * scb.a_aa;
    Eigen::PartialPivLU<Eigen::MatrixXd> lu(at);
    if (!(lu.rcond() > 1e-12)) return replayed();  // zero near s = 0
    // z_p = sum_j m_j P^(j)(tau), m_j = -(tf A_aa)^-(j+1) tf L_ad.
    Eigen::MatrixXd m(na, p + 1);
    m.col(0) = -lu.solve(tf * scb.l_ad);
    for (int j = 1; j <= p; ++j) m.col(j) = lu.solve(m.col(j - 1));
    m0 = m.col(0);
    xb = detail::zero_dynamics_particular(m, b);
    sp = split_zero_dynamics(scb.a_aa);
  }
  PlannedTrajectory out;
  if (!rows) out.u = plan.tabulate_input(ts, (samples - 1) * ts);  // the rows' caller has it
  // Chain states: y_d^(j)(t) = P^(j)(tau) / tf^j.
  Eigen::MatrixXd chain(r, p + 1);
  for (int j = 0; j < r; ++j) {
    chain.row(j) = detail::bernstein_derivative(b, j).transpose() / std::pow(tf, j);
  }
  // Samples during the motion (k < k1): the polynomial parts as products with the Bernstein
  // basis C(p, i) tau^i (1 - tau)^(p - i); after it, the equilibrium at yf. The stable
  // homogeneous part of the zero dynamics is carried from sample to sample by one small
  // exponential (decaying: nothing grows). All of it chunk by chunk, so that the temporaries
  // stay a few KiB however long the trajectory (whole-trajectory temporaries were 0.9 MB of fresh
  // pages per inversion design with glibc's default allocator).
  int k1 = 0;
  while (k1 < samples && k1 * ts / tf <= 1.0) ++k1;
  const double scale = na > 0 ? std::max({xb.cwiseAbs().maxCoeff(), std::abs(m0.norm() * plan.yf),
                                          std::abs(m0.norm() * plan.y0), 1e-300})
                              : 1.0;
  Eigen::VectorXd c0, c1, h;  // stable coordinates at 0, after tf, and carried
  Eigen::MatrixXd es;
  if (na > 0) {
    c0 = sp.winv * (m0 * plan.y0 - xb.col(0));  // rest minus z_p(0)
    out.dropped_unstable_part = c0.tail(sp.nu).norm() / scale;
    if (k1 < samples) {
      // After tf: around the equilibrium at yf; the start is z(tf) from the motion's closed form.
      Eigen::VectorXd ztf = xb.col(p);
      if (sp.ns > 0) ztf += sp.vs * ((sp.ts * tf).exp() * c0.head(sp.ns));
      c1 = sp.winv * (ztf - m0 * plan.yf);
      out.dropped_unstable_part =
          std::max(out.dropped_unstable_part, c1.tail(sp.nu).norm() / scale);
    }
    if (sp.ns > 0) es = (sp.ts * ts).exp();
  }
  const Eigen::MatrixXd tinv = scb.t.inverse();
  const Eigen::MatrixXd sink = rows ? Eigen::MatrixXd(*rows * tinv) : tinv;  // y -> output
  if (rows)
    out.projected.resize(sink.rows(), samples);
  else
    out.x.resize(samples, n);
  constexpr int kChunk = 256;
  const Eigen::VectorXd binom = detail::binomial_row(p);
  Eigen::MatrixXd pw(p + 1, kChunk), y(n, kChunk), hs(std::max(sp.ns, 0), kChunk);
  Eigen::VectorXd next;
  for (int k0 = 0; k0 < samples; k0 += kChunk) {
    const int len = std::min(kChunk, samples - k0);
    const int during = std::clamp(k1 - k0, 0, len);  // samples of this chunk with k < k1
    detail::bernstein_basis_columns(binom, k0, ts, tf, pw.leftCols(during));
    auto yc = y.leftCols(len);
    yc.bottomLeftCorner(r, during).noalias() = chain * pw.leftCols(during);
    yc.bottomRightCorner(r, len - during).setZero();
    yc.block(na, during, 1, len - during).setConstant(plan.yf);
    if (na > 0) {
      yc.topLeftCorner(na, during).noalias() = xb * pw.leftCols(during);
      yc.topRightCorner(na, len - during).colwise() = m0 * plan.yf;
      if (sp.ns > 0) {
        for (int i = 0; i < len; ++i) {
          const int k = k0 + i;
          if (k == 0) {
            h = c0.head(sp.ns);
          } else if (k == k1) {
            h = (sp.ts * (k1 * ts - tf)).exp() * c1.head(sp.ns);
          } else {
            next.noalias() = es * h;
            h.swap(next);
          }
          hs.col(i) = h;
        }
        yc.topRows(na).noalias() += sp.vs * hs.leftCols(len);
      }
    }
    if (rows)
      out.projected.middleCols(k0, len).noalias() = sink * yc;
    else
      out.x.middleRows(k0, len).noalias() = (sink * yc).transpose();
  }
  return out;
}

}  // namespace

PlannedTrajectory planned_trajectory(const InversionPlan& plan, const model::LinearModel& g,
                                     double ts, int samples, int output, int input) {
  return planned_core(plan, g, ts, samples, output, input, nullptr);
}

PlannedTrajectory planned_trajectory_rows(const InversionPlan& plan, const model::LinearModel& g,
                                          const Eigen::Ref<const Eigen::MatrixXd>& rows, double ts,
                                          int samples, int output, int input) {
  if (rows.cols() != g.states()) {
    throw std::invalid_argument("planned_trajectory_rows: rows has " + std::to_string(rows.cols()) +
                                " columns, the model " + std::to_string(g.states()) + " states");
  }
  const Eigen::MatrixXd r = rows;
  return planned_core(plan, g, ts, samples, output, input, &r);
}

}  // namespace flexid::control
