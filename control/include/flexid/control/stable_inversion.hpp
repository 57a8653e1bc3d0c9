#pragma once
// Stable inversion by output planning (seed sec. 3.1-3.2, eqs. 3.1-3.9 and 3.19-3.20).
//
// For a SISO transfer function y/u = num/den (any degrees, zeros anywhere) the input of the
// inverse system den(d/dt) y = num(d/dt) u is u = u_p + sum_i A_i e^{z_i t} (z_i the zeros,
// u_p the polynomial particular solution, coefficients B_i). A polynomial output
// y_d(t) = sum a_i t^i is planned on [0, tf] so that
//   - the boundary derivatives of y_d are the requested ones,
//   - every A_i of a zero with Re z_i >= 0 (right half plane or imaginary axis) vanishes
//     (seed eq. 3.7): the open-loop input has no unstable-zero modes on [0, tf];
//   - (hold_after_tf, default) the unstable part of the inverse system's state is also at its
//     equilibrium at tf, so that holding y = yf after tf needs only decaying input terms.
// The unstable-mode conditions are written coordinate-free (projection of the input's
// derivative state on the left unstable invariant subspace of the zero dynamics), so repeated or
// imaginary-axis zeros need no Vandermonde matrix. The system is solved in normalized time
// tau = t/tf with scaled derivative coordinates (cond ~1e2-1e4 instead of ~1e14 in monomials).
#include <Eigen/Dense>
#include <complex>
#include <functional>
#include <vector>

#include "flexid/model/linear_model.hpp"

namespace flexid::control {

struct InversionTask {
  double tf_s = 0.0;  ///< Duration of the planned motion (> 0).
  double y0 = 0.0;    ///< Output at t = 0.
  double yf = 0.0;    ///< Output at t = tf.
  /// Output derivatives y^(0..k-1) fixed at t = 0 / t = tf. -1: what exact tracking from rest
  /// to rest needs, and u, u' continuous: r + 2 (r the relative degree) when a model is planned
  /// in special coordinates, deg den in the transfer-function form (which needs them all).
  int initial_output_conditions = -1;
  int final_output_conditions = -1;
  /// y^(1), y^(2), ... at t = 0 and t = tf (missing entries are 0).
  std::vector<double> initial_output_derivatives;
  std::vector<double> final_output_derivatives;
  /// u^(0..m-1)(0), m = deg num (missing entries are 0: the plant starts at rest).
  std::vector<double> initial_input_derivatives;
  /// Also cancel the unstable modes at tf (bounded input while y is held at yf after tf).
  bool hold_after_tf = true;
  /// A zero counts as unstable when Re z >= -tolerance * max(1, |z|).
  double imaginary_axis_tolerance = 1e-8;
};

/// The seed's constraint set of eq. (3.20): y^(0..3)(0) = 0, y(tf) = yf, y^(1..5)(tf) = 0, the
/// two unstable A_i = 0 (12 conditions for the IST model), nothing at tf for the unstable modes.
InversionTask seed_eq320_task(double tf_s, double yf);

struct InversionPlan {
  double tf_s = 0, y0 = 0, yf = 0;
  /// Transfer function the plan was made for (descending powers of s, from the roots; for
  /// reports: a many-mode model's coefficients span many decades).
  Eigen::VectorXd num, den;
  /// a_i: y_d(t) = sum_i a_i t^i on [0, tf] (the seed's a_{i+1}); monomials in t, for reports.
  Eigen::VectorXd output_coefficients;
  /// The same polynomial in tau = t / tf (what evaluation uses).
  Eigen::VectorXd output_coefficients_normalized;
  /// And in the Bernstein basis on tau in [0, 1] (what the plan solved for; the normalized
  /// coefficients are its monomial form, checked to evaluate within 1e-6 of it). output(),
  /// tabulate_output() and planned_trajectory evaluate these: the basis is positive and sums to
  /// one, so nothing cancels (the monomials of many modes do, most near tf).
  Eigen::VectorXd output_control_points;
  /// B_i: u_p(t) = sum_i B_i t^i (seed eq. 3.6); and in tau.
  Eigen::VectorXd particular_coefficients;
  Eigen::VectorXd particular_coefficients_normalized;
  /// u_p in the Bernstein basis on tau when the plan formed it there (special coordinates; empty
  /// in the transfer-function form): input() and tabulate_input() evaluate these when present.
  Eigen::VectorXd particular_control_points;
  Eigen::VectorXcd zeros;  ///< Zeros of num.
  std::vector<bool> zero_unstable;
  /// A_i per zero (seed eq. 3.4/3.5) when the zeros are distinct (else empty): the unstable ones
  /// are zero to rounding.
  Eigen::VectorXcd transient_coefficients;
  /// The same for the continuation after tf (u = u_final + sum C_i e^{z_i (t - tf)}).
  Eigen::VectorXcd post_coefficients;
  /// Largest |A_i| (resp. |C_i|) of an unstable zero relative to max |u_p| on [0, tf].
  double unstable_mode_residual = 0;
  double post_unstable_mode_residual = 0;
  double u_final = 0;  ///< Input that holds y = yf (den(0) yf / num(0)).
  int conditions = 0;  ///< Number of constraints = number of coefficients p.
  /// 2-norm condition number of the solved (normalized, row-equilibrated) system and of the
  /// same system written in monomials of t (what a direct solve of seed eq. 3.20 would face).
  double condition_number = 0;
  double monomial_condition_number = 0;
  /// Time after which the stable transients after tf are below 1e-9 of their start.
  double settle_time_s = 0;
  /// Planned in the special coordinate basis (models, hold after tf; see
  /// plan_stable_inversion(LinearModel)): exact from rest with y^(0..r-1) pinned at the ends.
  /// false: the transfer-function form, exact from rest with y^(0..n-1) pinned.
  bool special_coordinates = false;
  /// Unstable zeros too fast to cancel independently (|z| tf >> the plan's degree), whose
  /// conditions were replaced by as many extra end pins; unstable_mode_residual says what is left.
  int fast_zeros_replaced = 0;

  /// k-th time derivative of y_d (constant yf after tf, y0 before 0).
  double output(double t_s, int derivative = 0) const;
  /// Open-loop input u_ol(t) (seed eq. 3.9), any t; 0-th value before t = 0.
  double input(double t_s) const;
  /// u_ol at t = k T, k = 0..floor(t_end / T).
  Eigen::VectorXd tabulate_input(double sample_period_s, double t_end_s) const;
  /// output(k T, derivative) for k = 0..floor(t_end / T), O(degree) per sample.
  Eigen::VectorXd tabulate_output(double sample_period_s, double t_end_s, int derivative = 0) const;

  // Evaluation data (normalized time; derivative state xi_j = u^(j) / omega^j).
  double omega = 1;
  /// Row 0 maps the stable coordinates to u (the transfer-function form keeps all of V_s,
  /// m x k; the special-coordinate form only that row, 1 x k).
  Eigen::MatrixXd stable_basis;
  Eigen::MatrixXd stable_restriction;  ///< T_s (k x k)
  Eigen::VectorXd stable_state_at_0, stable_state_at_tf;
  Eigen::MatrixXd companion;   ///< F (m x m), for the continuation without hold
  Eigen::VectorXd post_state;  ///< xi_h(tf) - xi_final
  bool held = true;
  double u_initial = 0;
  /// Modal form of the stable transients (when T_s is diagonalizable): u_h(tau) =
  /// Re sum_i w_i e^{lambda_i tau} before tf and with post weights after tf.
  Eigen::VectorXcd stable_modes, stable_weights_0, stable_weights_tf;
};

/// Throws std::invalid_argument for a bad task (tf <= 0, non-finite values, continuous time
/// required) and std::domain_error when the plan cannot meet its constraints (singular system,
/// a zero at s = 0 while holding yf needs a nonzero constant input, ...).
InversionPlan plan_stable_inversion(const model::TransferFunction& g, const InversionTask& task);
/// The core: every model goes through its factored form (LinearModel::zero_pole_gain), so a
/// many-mode model keeps every pole and zero (no coefficient in s is ever trimmed).
InversionPlan plan_stable_inversion(const model::ZeroPoleGain& g, const InversionTask& task);
/// Models: planned in the transfer-function form from the model's zeros, poles and gain; when
/// its conditions are dependent (more than about three flexible modes), in the special
/// coordinate basis (seed App. A) if the task holds yf after tf, the plant starts at rest and the
/// channel has no zero at s = 0: any number of modes, the unstable zeros too fast to cancel
/// independently replaced by end pins (fast_zeros_replaced; the residual is bounded by 1e-7 of
/// the zero dynamics' scale).
InversionPlan plan_stable_inversion(const model::LinearModel& g, const InversionTask& task,
                                    int output = 0, int input = 0);

/// States of a continuous model driven by u(t) (any callable input), integrated by RK4 with
/// `substeps` steps per sample: row k = x(k T), k = 0..samples-1.
Eigen::MatrixXd simulate_continuous(const model::LinearModel& g,
                                    const std::function<double(double)>& u, double sample_period_s,
                                    int samples, int substeps = 20,
                                    const Eigen::VectorXd& x0 = Eigen::VectorXd());

}  // namespace flexid::control
