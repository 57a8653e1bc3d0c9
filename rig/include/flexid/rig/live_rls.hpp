#pragma once
// Live identification during a rig run: the structured grey-box regression of seed eq. (4.50)
// (ident/grey_box.hpp, one Rls<7, 3>) on the samples the loop hands to the writer thread.
// q = [theta, w(L), w'(L)] is reconstructed from the encoder and the gauges (least squares over
// the gauge curvature rows of the N = 1 Hermite model); q' and q'' by a centred Savitzky-Golay
// fit, so each update uses the sample half_window periods back (the estimate lags the loop by
// that much; the loop itself is never delayed).
#include <array>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "flexid/ident/grey_box.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"

namespace flexid::rig {

struct LiveRlsOptions {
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
  long long updates() const { return rls_.updates(); }
  const ident::GreyBoxRls& rls() const { return rls_; }
  ident::GreyBoxModel model() const {
    return ident::GreyBoxModel::from_parameters(rls_.parameters());
  }
  /// Modal frequencies/damping of the current estimate (eigenvalues: allocates; call about
  /// once a second, not per sample).
  ModalEstimate modes() const;
  /// The discrete model (tip output) of the current estimate at the run's period.
  model::LinearModel discrete_model() const;
  /// The regression's true parameters for the linear N = 1 model of p (for tests and reports).
  static Eigen::Matrix<double, 7, 3> model_parameters(const model::PhysicalParams& p);
  /// Column names of per-sample estimates and their values (parameters, trace).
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
  ModalEstimate last_modes_{};
 public:
  /// Updates the modal columns (call from the consumer about once a second).
  void refresh_modes() { last_modes_ = modes(); }
};

}  // namespace flexid::rig
