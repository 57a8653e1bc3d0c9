#pragma once
// Output-error (simulation-error) refinement of the grey-box model of seed sec. 4.3. The
// equation-error regression (fit_grey_box, eq. 4.50) regresses q'' on q, q' and tau, all
// differentiated or smoothed sensor signals: an errors-in-variables problem whose estimate is
// biased (on the shipped torque step the second mode comes out ~10 % low). Output error is the
// consistent estimator under white measurement noise: the continuous model
//   q'' = H q + J q' + g tau      (H = -M^-1 K with column 0 zero, J = -M^-1 C, g = M^-1 e1)
// is discretized exactly by ZOH (the torque is held over each sample), simulated from an
// initial state x0 = [q0; q0'] with the measured torque, and the weighted error between the raw
// measurements and their prediction
//   y_k = R q_k   (R: one row per sensor, e.g. the encoder angle [1 0 0] and the gauges'
//                  gain * curvature rows; offsets removed by the caller)
// is minimized over theta = (H's 6 free entries, J's 9, g's 3) and x0 by Levenberg-Marquardt
// (Ceres), with central-difference derivatives of the whole simulation. Each sensor's residual
// is weighted by 1 / its noise standard deviation (given, or the start model's residual RMS),
// re-estimated from the residuals after each solve (maximum likelihood with unknown
// per-channel noise variances).
//
// Coulomb friction is not simulated: on a log where theta' keeps one sign once moving (a
// torque step) it is a constant torque offset from the same instant as the step, which g
// absorbs as a scale factor (poles and zeros are unchanged; g is then g (1 - f_c/|tau|)). The
// start model's friction column is dropped.
#include <Eigen/Dense>
#include <vector>

#include "flexid/ident/grey_box.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

/// Which parameters the output error adjusts.
enum class GreyBoxOeStructure {
  /// The 18 free entries of H, J, g (H's column 0 is zero). On encoder + gauge data one
  /// direction is nearly unidentifiable: the hub's participation in the second mode (below one
  /// encoder count on the shipped step), i.e. g0 against the theta row of H, on which the
  /// non-minimum-phase tip zeros depend strongly (tip leading coefficient (r + L) g0 + g1 is a
  /// small difference of large terms).
  kFree,
  /// M, K and C with the structure of the beam's Hermite discretization (uniform beam):
  ///   M = [m00, rho b^T; rho b, rho M_ee],  K = kappa [0 0; 0 K_ee],  C symmetric (6),
  /// with b, M_ee and K_ee the shapes of a nominal model (the geometry: hub radius, length)
  /// and m00, rho, kappa and C estimated: 9 parameters. Momentum conservation through the
  /// mass coupling then ties the hub's modal participation to the measured beam modes.
  kUniformBeam,
};

struct GreyBoxOeOptions {
  GreyBoxOeStructure structure = GreyBoxOeStructure::kFree;
  /// kUniformBeam: the nominal M and K (3 x 3, e.g. FlexibleLinkModel::mass(), stiffness())
  /// whose shapes b = M(1:2, 0), M_ee = M(1:2, 1:2), K_ee = K(1:2, 1:2) are kept.
  Eigen::Matrix3d nominal_mass = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d nominal_stiffness = Eigen::Matrix3d::Zero();
  /// Estimate x0 = [q0; q0'] (6 extra parameters); false: start from x0 = [R^+ y_0; 0] (a log
  /// that starts at rest) held fixed.
  bool estimate_initial_state = true;
  /// Noise standard deviation per measurement channel (the weight is its inverse). Empty: the
  /// residual RMS of each channel under the start model.
  std::vector<double> noise_std;
  /// Solves after the first, each with the weights reset to 1 / (channel residual RMS) at the
  /// previous optimum; stops early when no weight changes by more than 5 %.
  int reweight_passes = 2;
  int max_iterations = 200;
  double function_tolerance = 1e-12;
  double parameter_tolerance = 1e-10;
  double gradient_tolerance = 1e-14;
  /// Central-difference step relative to each parameter's scale.
  double difference_step = 1e-6;
};

struct GreyBoxOeFit {
  GreyBoxModel model;  ///< friction_part = 0.
  GreyBoxModel start;  ///< The start model as used (friction dropped).
  /// Theta in the 7 x 3 layout of fit_grey_box (row 6, Coulomb, = 0) and its standard
  /// deviations from the Gauss-Newton covariance at the optimum (scaled by the weighted
  /// residual variance).
  Eigen::Matrix<double, kGreyBoxParameters, kGreyBoxOutputs> parameters, standard_deviations;
  Eigen::Matrix<double, 6, 1> initial_state = Eigen::Matrix<double, 6, 1>::Zero();
  /// kUniformBeam: the estimated M, K, C (for kFree: zero).
  Eigen::Matrix3d mass = Eigen::Matrix3d::Zero(), stiffness = Eigen::Matrix3d::Zero(),
                  damping = Eigen::Matrix3d::Zero();
  model::LinearModel continuous, discrete_0_5ms, discrete_1ms;
  /// Per measurement channel: the weight used in the last solve and the simulation fit % of
  /// the final model.
  Eigen::VectorXd weights, channel_fit_percent;
  double seconds = 0.0;  ///< Wall time of the refinement.
  int passes = 0;        ///< Solves run (1 + reweightings).
  FitReport report;
};

/// measurements: samples x p raw sensor readings (offsets removed); measurement_rows: p x 3,
/// y = R q (R must have rank 3); tau: samples, the torque held over [t_k, t_k+1). output_rows
/// as for fit_grey_box (the model's outputs; the report's simulation fit compares its first row
/// applied to the least-squares q = R^+ y with the simulation, as fit_grey_box does).
/// Throws std::invalid_argument on size mismatches, non-finite data, fewer than 30 samples,
/// rank-deficient R, a constant torque or a bad noise_std. Non-convergence is reported, not
/// thrown.
GreyBoxOeFit fit_grey_box_oe(const GreyBoxModel& start,
                             const Eigen::Ref<const Eigen::MatrixXd>& measurements,
                             const Eigen::Ref<const Eigen::MatrixXd>& measurement_rows,
                             const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                             const Eigen::Ref<const Eigen::MatrixXd>& output_rows,
                             const GreyBoxOeOptions& options = {});

/// kUniformBeam: the structured M, K, C closest to a (possibly unstructured) grey-box model, by
/// linear least squares on M g = e1, M H + K = 0 (columns 1, 2) for (m00, rho, kappa) and
/// C = sym(-M J). Throws std::invalid_argument for a nominal mass without coupling.
struct StructuredGreyBox {
  double m00 = 0.0, rho = 0.0, kappa = 0.0;  ///< rho, kappa relative to the nominal shapes.
  Eigen::Matrix3d mass, stiffness, damping;
  GreyBoxModel model;
};
StructuredGreyBox project_to_uniform_beam(const GreyBoxModel& m,
                                          const Eigen::Matrix3d& nominal_mass,
                                          const Eigen::Matrix3d& nominal_stiffness);

/// The weighted residual vector (channel-major: r[c N + k] = w_c (y_k,c - yhat_k,c)) of a model
/// and initial state on data, as minimized by fit_grey_box_oe. Exposed for tests.
Eigen::VectorXd grey_box_oe_residuals(const GreyBoxModel& m,
                                      const Eigen::Ref<const Eigen::VectorXd>& x0,
                                      const Eigen::Ref<const Eigen::MatrixXd>& measurements,
                                      const Eigen::Ref<const Eigen::MatrixXd>& measurement_rows,
                                      const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                                      const Eigen::Ref<const Eigen::VectorXd>& weights);

}  // namespace flexid::ident
