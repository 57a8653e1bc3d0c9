#pragma once
// Live identification during a rig run, on the samples the loop hands to the writer thread.
// q = [theta, w(L), w'(L)] is reconstructed from the encoder and the gauges (least squares over
// the gauge curvature rows of the N = 1 Hermite model). Two estimators of the seed's grey-box
// parameters H = -M^-1 K, J = -M^-1 C, g = M^-1 e1:
// - kZohArx (default): the ZOH-exact discrete regression of ident/grey_box_zoh.hpp (one
//   Rls<8, 3>), updated one sample behind the loop; no differentiation. The continuous
//   parameters come from its exact ZOH inverse in refresh_modes() (about once a second).
// - kSavitzkyGolay: the seed's continuous regression of eq. (4.50) (ident/grey_box.hpp, one
//   Rls<7, 3>) with q' and q'' by a centred Savitzky-Golay fit, half_window periods behind.
//   Biased on a ZOH-driven arm (q'' jumps at every sample; docs/seed-deviations.md RG1, I6).
// The torque pushed with sample k must be the one held over [t_k, t_k+1) (the loop's torque
// column in torque mode).
#include <array>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "flexid/ident/grey_box.hpp"
#include "flexid/ident/grey_box_zoh.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"

namespace flexid::rig {

enum class LiveRlsMethod { kZohArx, kSavitzkyGolay };

struct LiveRlsOptions {
  LiveRlsMethod method = LiveRlsMethod::kZohArx;
  /// kZohArx: a large prior (regressors are as small as 1e-6; P(0) = 1e8 would shrink them).
  ident::ZohGreyBoxOptions zoh{.rls = {.forgetting_factor = 1.0, .initial_covariance = 1e14,
                                       .max_covariance_trace = 1e20}};
  // kSavitzkyGolay:
  /// Window 2 m + 1 = 7 samples: short against the second mode's period (~27 ms on the IST
  /// arm), so the fitted q'' is not attenuated; order 4 keeps the fit exact for quartics.
  /// (Longer windows bias the estimate: measured 5: ~5-15 %, 8: ~15 %, 12: > 50 %.)
  int half_window = 3;
  int polynomial_order = 4;
  ident::GreyBoxOptions grey_box{.coulomb_friction = false};
};

struct ModalEstimate {
  std::array<double, 2> frequency_rad_s{};  ///< Undamped natural frequencies, ascending.
  std::array<double, 2> damping_ratio{};
};

class LiveRls {
 public:
  LiveRls(const model::PhysicalParams& p, double period_s, const LiveRlsOptions& o = {});
  /// One sample (joint angle, calibrated curvatures, applied torque). No allocation.
  void push(double joint_angle_rad, const std::array<double, 3>& curvature_per_m,
            double torque_n_m);
  long long updates() const;
  double covariance_trace() const;
  /// The continuous estimate (kZohArx: the exact ZOH inverse of the discrete estimate as of the
  /// last refresh_modes()).
  ident::GreyBoxModel model() const;
  /// model().parameters() (7 x 3, seed eq. 4.50 layout).
  Eigen::Matrix<double, 7, 3> parameters() const;
  const ident::ZohGreyBoxRls& zoh_rls() const { return zoh_rls_; }
  const ident::GreyBoxRls& savitzky_golay_rls() const { return rls_; }
  /// Modal frequencies/damping of the current estimate (eigenvalues: allocates; call about
  /// once a second, not per sample).
  ModalEstimate modes() const;
  /// The discrete model (tip output) of the current estimate at the run's period.
  model::LinearModel discrete_model() const;
  /// The regression's true parameters for the linear N = 1 model of p (for tests and reports).
  static Eigen::Matrix<double, 7, 3> model_parameters(const model::PhysicalParams& p);
  /// Column names of per-sample estimates and their values (continuous parameters H, J, g, h
  /// in the layout of seed eq. 4.50 -- for kZohArx as of the last refresh_modes() --, trace of
  /// the RLS covariance, modes).
  static std::vector<std::string> column_names();
  void fill_columns(double* out) const;  ///< column_names().size() values.
  static constexpr int kColumns = 7 * 3 + 1 + 4;

 private:
  LiveRlsOptions options_;
  double period_s_;
  Eigen::Matrix<double, 2, 3> gauge_to_w_;
  Eigen::RowVector3d tip_row_;
  Eigen::VectorXd w0_, w1_, w2_;  // SG weights at the window centre.
  Eigen::Matrix<double, 4, Eigen::Dynamic> window_;  // q (3) and tau, circular.
  int head_ = 0, count_ = 0;
  ident::GreyBoxRls rls_;
  // kZohArx: q_k-1, q_k-2 and tau_k-1, tau_k-2 of the previous pushes.
  ident::ZohGreyBoxRls zoh_rls_;
  Eigen::Vector3d q1_ = Eigen::Vector3d::Zero(), q2_ = Eigen::Vector3d::Zero();
  double tau1_ = 0.0, tau2_ = 0.0;
  Eigen::Matrix<double, 7, 3> zoh_parameters_ = Eigen::Matrix<double, 7, 3>::Zero();
  ModalEstimate last_modes_{};

 public:
  /// Updates the continuous parameters (kZohArx) and the modal columns (call from the consumer
  /// about once a second; allocates). A discrete estimate without a ZOH equivalent (early in a
  /// run) keeps the previous values.
  void refresh_modes();
};

}  // namespace flexid::rig
