#pragma once
// ZOH-exact discrete grey-box regression: the parameters of seed eqs. (4.39)-(4.51)
// (H = -M^-1 K, J = -M^-1 C, g = M^-1 e1) from sampled q and a torque held over each period,
// without differentiating any signal (a deviation from seed sec. 4.3, see
// docs/seed-deviations.md I6).
//
// Why it is exact: for the linear model x = [q; q'], x' = Ac x + Bc tau, q = [I 0] x, with tau
// constant over [t_k, t_k+1), the samples obey x_k+1 = Phi x_k + Gamma tau_k. With three outputs
// and six states the observability index is 2 ([C; C Phi] is invertible), so
//   q_k+1 = A1 q_k + A2 q_k-1 + b1 tau_k + b2 tau_k-1
// exactly, with [A2 A1] = C Phi^2 [C; C Phi]^-1, b1 = C Gamma, b2 = C Phi Gamma - A1 C Gamma.
// The rigid joint has no spring (K's first column is zero, seed eq. 4.42), so q = c e1 is an
// equilibrium and (A1 + A2) e1 = e1. Imposing that, with w = [q2, q3] and dq_k = q_k - q_k-1:
//   y_k = [theta_k+1 - theta_k, w_k+1] = P w_k + D dq_k + b1 tau_k + b2 tau_k-1 (+ f s_k)
// with P = (A1 + A2)[:, 1:3], D = -A2: 7 regressors (8 with the Coulomb sign s_k) shared by the
// 3 outputs, one Rls<8, 3>. theta itself never enters (no drift, no encoder offset).
//
// Back to the seed's parameters: the realization xi_k = [q_k; A2 q_k-1 + b2 tau_k-1],
// Phi_d = [A1 I; A2 0], Gamma_d = [b1; b2], C = [I 0], is inverted exactly (ZOH, matrix log,
// model::d2c) and transformed to x = T xi with T = [C; C Ac'], which gives Ac = [0 I; H J] and
// Bc = [C Bc'; g]; C Bc' (zero for the true structure, relative degree 2) is reported as the
// structure residual and dropped.
//
// Noise: measurement noise on q makes the equation error coloured and correlated with the
// regressors (and, under feedback, with the torque), so least squares is biased. The offline fit
// refines by instrumental variables: instruments from a noise-free simulation of the previous
// estimate driven by the measured torque (an auxiliary-model IV, like IV4 without the noise
// prefilter; the first model from the seed's Savitzky-Golay regression); consistent in open
// loop.
#include <Eigen/Dense>
#include <stdexcept>
#include <string>

#include "flexid/ident/grey_box.hpp"
#include "flexid/ident/rls.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

inline constexpr int kZohGreyBoxParameters = 8;
using ZohGreyBoxRls = Rls<kZohGreyBoxParameters, kGreyBoxOutputs>;
using ZohGreyBoxRegressor = Eigen::Matrix<double, kZohGreyBoxParameters, 1>;
using ZohGreyBoxParameters = Eigen::Matrix<double, kZohGreyBoxParameters, kGreyBoxOutputs>;

struct ZohGreyBoxOptions {
  /// Estimate the Coulomb friction column (regressor sign(theta_k - theta_k-1)). When false the
  /// 8th regressor is 0 and its parameters stay 0.
  bool coulomb_friction = false;
  /// |theta_k - theta_k-1| / ts below this gives sign 0.
  double velocity_deadband_rad_s = 1e-3;
  RlsOptions rls{.forgetting_factor = 1.0, .initial_covariance = 1e8};
  /// Offline fit only: instrumental-variable refinements after the first stage (0: none).
  int iv_iterations = 3;
  /// Offline fit only: the first stage that generates the first instruments. Equation-error
  /// least squares is exact on clean data but, at fast sampling, even 1e-4 relative noise on
  /// the elastic coordinates gives it spurious poles (the information is in second differences,
  /// ~(omega Ts)^2 of the signal), and instruments simulated from such a model are useless.
  /// The seed's continuous regression on Savitzky-Golay derivatives (fit_grey_box) is biased
  /// but smooth and stable: a good source of instruments. Ignored when iv_iterations == 0.
  bool savitzky_golay_first_stage = true;
  int savitzky_golay_half_window = 15;
};

/// phi_k from q_k, q_k-1, tau_k, tau_k-1; no allocation.
inline ZohGreyBoxRegressor zoh_grey_box_regressor(const Eigen::Ref<const Eigen::Vector3d>& q,
                                                  const Eigen::Ref<const Eigen::Vector3d>& q_prev,
                                                  double tau, double tau_prev, double ts,
                                                  const ZohGreyBoxOptions& o = {}) {
  ZohGreyBoxRegressor phi;
  const double dtheta = q(0) - q_prev(0);
  const double s = !o.coulomb_friction || std::abs(dtheta) < o.velocity_deadband_rad_s * ts
                       ? 0.0
                       : (dtheta > 0.0 ? 1.0 : -1.0);
  phi << q(1), q(2), dtheta, q(1) - q_prev(1), q(2) - q_prev(2), tau, tau_prev, s;
  return phi;
}

/// y_k = [theta_k+1 - theta_k, w_k+1].
inline Eigen::Vector3d zoh_grey_box_output(const Eigen::Ref<const Eigen::Vector3d>& q_next,
                                           const Eigen::Ref<const Eigen::Vector3d>& q) {
  return Eigen::Vector3d(q_next(0) - q(0), q_next(1), q_next(2));
}

/// q_k+1 = A1 q_k + A2 q_k-1 + b1 tau_k + b2 tau_k-1 + f s_k, at sample period ts.
struct ZohArx {
  Eigen::Matrix3d a1 = Eigen::Matrix3d::Identity(), a2 = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b1 = Eigen::Vector3d::Zero(), b2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d friction = Eigen::Vector3d::Zero();
  double sample_period_s = 0.0;

  /// From Theta (8 x 3, column i = output i), as estimated by ZohGreyBoxRls.
  static ZohArx from_parameters(const Eigen::Ref<const Eigen::MatrixXd>& theta, double ts);
  ZohGreyBoxParameters parameters() const;
  /// The exact sampled form of a continuous grey-box model (friction: h mapped to f).
  /// Throws std::domain_error when [C; C Phi] is singular.
  static ZohArx from_grey_box(const GreyBoxModel& m, double ts);

  /// Realization xi = [q_k; A2 q_k-1 + b2 tau_k-1] (6 states, outputs q).
  model::LinearModel realization() const;
  /// One step of the noise-free recursion (for simulation and instruments).
  Eigen::Vector3d predict(const Eigen::Vector3d& q, const Eigen::Vector3d& q_prev, double tau,
                          double tau_prev, double sign = 0.0) const {
    return a1 * q + a2 * q_prev + b1 * tau + b2 * tau_prev + friction * sign;
  }
};

/// Recursive instrumental variables for the ZOH regression (Soderstrom & Stoica, System
/// Identification, sec. 8.3 and 9.3): Theta = (sum z phi^T)^-1 sum z y^T, with instruments z
/// correlated with the regressors but not with the equation error. Under measurement noise
/// (encoder quantization, gauge noise) and feedback, the least-squares estimate of
/// ZohGreyBoxRls is biased (the noise sits in the regressors dq_k, w_k and, through the
/// controller, in tau_k); IV is consistent when z is built from exogenous signals (the joint
/// reference of a closed-loop experiment) or from data old enough not to share noise with the
/// row.
///
/// Kept in information form: update() accumulates R = lambda R + z phi^T and
/// B = lambda B + z y^T (allocation-free, ~100 flops), and solve() gives Theta = R^-1 B with
/// rows and columns equilibrated (the regressors span ~6 orders of magnitude). This is the
/// covariance-form recursion theta_k = theta_k-1 + P z (y - Theta^T phi)/(1 + phi^T P z) with
/// P(0) -> infinity, without the rounding a huge P(0) costs that recursion on such regressors;
/// the estimate is needed only when it is converted to H, J, g (about once a second).
class ZohGreyBoxRiv {
 public:
  using Moment = Eigen::Matrix<double, kZohGreyBoxParameters, kZohGreyBoxParameters>;
  /// lambda in (0, 1]: exponential forgetting of old rows (1: growing memory).
  explicit ZohGreyBoxRiv(double forgetting_factor = 1.0);

  /// One row: instruments z, regressors phi, outputs y. No allocation. Non-finite data throws
  /// std::invalid_argument and leaves the estimator untouched.
  void update(const ZohGreyBoxRegressor& z, const ZohGreyBoxRegressor& phi,
              const Eigen::Vector3d& y) {
    if (!z.allFinite() || !phi.allFinite() || !y.allFinite()) {
      throw std::invalid_argument(
          "ZohGreyBoxRiv::update: non-finite instrument, regressor or "
          "output at update " +
          std::to_string(updates_));
    }
    const double l = forgetting_factor_;
    r_ = l * r_;
    r_.noalias() += z * phi.transpose();
    b_ = l * b_;
    b_.noalias() += z * y.transpose();
    zz_ = l * zz_ + z.cwiseAbs2();
    pp_ = l * pp_ + phi.cwiseAbs2();
    ++updates_;
  }

  /// Theta (8 x 3) over the first `active` parameters (7: no Coulomb column, whose parameters
  /// are then 0). No allocation. False (theta untouched) while R is singular or badly
  /// conditioned (fewer rows than parameters, or instruments that do not excite every
  /// regressor direction). trace, when given, receives trace(R^-1) (the IV analogue of
  /// trace(P), for logs).
  bool solve(int active, ZohGreyBoxParameters& theta, double* trace = nullptr) const;

  const Moment& moment() const { return r_; }
  long long updates() const { return updates_; }
  double forgetting_factor() const { return forgetting_factor_; }
  void reset();

 private:
  double forgetting_factor_;
  Moment r_ = Moment::Zero();
  ZohGreyBoxParameters b_ = ZohGreyBoxParameters::Zero();
  ZohGreyBoxRegressor zz_ = ZohGreyBoxRegressor::Zero(), pp_ = ZohGreyBoxRegressor::Zero();
  long long updates_ = 0;
};

struct ZohConversion {
  GreyBoxModel model;
  /// |C Bc'| / |g|: zero for data from the true structure (the fit's relative-degree check).
  double structure_residual = 0.0;
};

/// ZOH inverse (exact) and the coordinate change to x = [q; q']. Allocates (matrix log): call
/// about once a second in a live loop, not per sample. Throws std::domain_error when the
/// discrete model has a real pole <= 0 (no ZOH equivalent) or T is singular.
ZohConversion to_grey_box(const ZohArx& arx);

struct ZohGreyBoxFit {
  GreyBoxModel model;
  ZohArx arx;
  /// Theta (8 x 3) and its standard deviations from the final (LS or IV) step.
  ZohGreyBoxParameters arx_parameters, arx_standard_deviations;
  /// Theta of the least-squares step alone (what the IV refinement started from).
  ZohGreyBoxParameters least_squares_parameters;
  double structure_residual = 0.0;
  int iv_iterations = 0;
  model::LinearModel continuous, discrete_0_5ms, discrete_1ms;
  FitReport report;
};

/// q: samples x 3 (q_k at t_k); tau: samples, tau_k held over [t_k, t_k+1). output_rows: p x 3
/// (empty -> q1). Least squares by ZohGreyBoxRls, then options.iv_iterations IV refinements.
/// The report's simulation fit compares output_rows.row(0) q with the identified discrete model
/// driven by tau from the first two samples. Throws std::invalid_argument on size mismatches,
/// non-finite data, constant torque or fewer than 30 samples; std::domain_error when the
/// estimate has no continuous ZOH equivalent.
ZohGreyBoxFit fit_grey_box_zoh(const Eigen::Ref<const Eigen::MatrixXd>& q,
                               const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                               const Eigen::Ref<const Eigen::MatrixXd>& output_rows,
                               const ZohGreyBoxOptions& options = {});

}  // namespace flexid::ident
