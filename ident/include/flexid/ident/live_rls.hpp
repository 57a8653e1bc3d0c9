#pragma once
// Live identification during a rig run, on the samples the loop hands to the writer thread.
// It lives in ident/ (an estimator on in-memory samples); rig/'s loop feeds it from its writer
// thread. q = [theta, w(L), w'(L)] is reconstructed from the encoder and the calibrated gauges by
// model::CoordinateReconstructor (least squares over the gauge curvature rows of the N = 1
// Hermite model), as the offline grey-box fit does. Two estimators of the seed's grey-box
// parameters H = -M^-1 K, J = -M^-1 C, g = M^-1 e1:
// - kZohArx (default): the ZOH-exact discrete regression of ident/grey_box_zoh.hpp (one
//   Rls<8, 3>), updated one sample behind the loop; no differentiation. All signals pass one
//   50 Hz low-pass first (removes encoder quantization, keeps the equation exact), and a
//   recursive IV (ident::ZohGreyBoxRiv, delayed regressors as instruments) runs alongside. The
//   continuous parameters come from the exact ZOH inverse in refresh_modes() (about once a
//   second).
// - kSavitzkyGolay: the seed's continuous regression of eq. (4.50) (ident/grey_box.hpp, one
//   Rls<7, 3>) with q' and q'' by a centred Savitzky-Golay fit, half_window periods behind.
//   Biased on a ZOH-driven arm (q'' jumps at every sample; docs/seed-deviations.md RG1, I6).
// The torque pushed with sample k must be the one held over [t_k, t_k+1) (the loop's torque
// column in torque mode).
#include <Eigen/Dense>
#include <array>
#include <string>
#include <vector>

#include "flexid/ident/grey_box.hpp"
#include "flexid/ident/grey_box_zoh.hpp"
#include "flexid/ident/refine.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"

namespace flexid::ident {

enum class LiveRlsMethod { kZohArx, kSavitzkyGolay };

struct LiveRlsOptions {
  LiveRlsMethod method = LiveRlsMethod::kZohArx;
  /// kZohArx: a large prior (regressors are as small as 1e-6; P(0) = 1e8 would shrink them).
  ident::ZohGreyBoxOptions zoh{
      .rls = {.forgetting_factor = 1.0, .initial_covariance = 1e14, .max_covariance_trace = 1e20}};
  /// kZohArx: 4th-order Butterworth low-pass at this corner (Hz; 0: none) applied alike to
  /// theta, w and tau before the regression. Filtering every signal of the linear difference
  /// equation with one LTI filter leaves it exact, while it removes the encoder quantization
  /// (0.785 mrad at 8000 counts/rev) where the arm has no signal: the regressor dq_k differences
  /// the noise, so its noise power sits near Nyquist. 50 Hz passes both IST modes (7.8 and
  /// 37 Hz). Measured on the simulated IST arm (kp = 600 PRBS, 8000 counts, gauge noise 1e-3):
  /// without it the second rigid pole lands at z = -0.09 (no ZOH equivalent); with it H and g
  /// within ~1-2 % (docs/seed-deviations.md RG1).
  double prefilter_hz = 50.0;
  /// kZohArx: > 0 adds a recursive instrumental-variable estimate (ident::ZohGreyBoxRiv) with
  /// the (prefiltered) regressors of this many samples earlier as instruments, used for the
  /// continuous parameters when solvable (else the least-squares one). The equation error of
  /// row k holds the noise of samples k-1 .. k+1 (and the joint PD feeds it into tau_k), so a
  /// delay of 3 keeps the instruments clear of it beyond the filter's memory of that noise.
  /// 0: least squares only.
  int instrument_delay = 3;
  // kSavitzkyGolay:
  /// Window 2 m + 1 = 7 samples: short against the second mode's period (~27 ms on the IST
  /// arm), so the fitted q'' is not attenuated; order 4 keeps the fit exact for quartics.
  /// (Longer windows bias the estimate: measured 5: ~5-15 %, 8: ~15 %, 12: > 50 %.)
  int half_window = 3;
  int polynomial_order = 4;
  ident::GreyBoxOptions grey_box{.coulomb_friction = false};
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
  /// The recursive IV estimator (kZohArx with instrument_delay > 0).
  const ident::ZohGreyBoxRiv& zoh_riv() const { return zoh_riv_; }
  const ident::GreyBoxRls& savitzky_golay_rls() const { return rls_; }
  /// Modal frequencies/damping of the current estimate's complex pole pairs, ascending, and the
  /// rigid inertia from its rigid mode (ident::ModalEstimate, as refine reads off an identified
  /// transfer function). Eigenvalues: allocates; call about once a second, not per sample.
  ModalEstimate modes() const;
  /// The discrete model of the current estimate at the run's period, outputs tip, hub and
  /// gauge1..3 (the rig's measurable channels: a design can observe it, as a grey-box model).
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
  // w = E kappa: the estimator of model::CoordinateReconstructor for the three calibrated gauges,
  // held at its fixed size (at dynamic size a push took 200 ns instead of 182, BM_LiveRlsPush/1).
  Eigen::Matrix<double, 2, 3> gauge_to_w_;
  Eigen::Matrix<double, 5, 3> output_rows_;          // tip, hub, gauge1..3 over q
  Eigen::VectorXd w0_, w1_, w2_;                     // SG weights at the window centre.
  Eigen::Matrix<double, 4, Eigen::Dynamic> window_;  // q (3) and tau, circular.
  int head_ = 0, count_ = 0;
  ident::GreyBoxRls rls_;
  // kZohArx: q_k-1, q_k-2 and tau_k-1, tau_k-2 of the previous pushes.
  ident::ZohGreyBoxRls zoh_rls_;
  ident::ZohGreyBoxRiv zoh_riv_;
  Eigen::Vector3d q1_ = Eigen::Vector3d::Zero(), q2_ = Eigen::Vector3d::Zero();
  double tau1_ = 0.0, tau2_ = 0.0;
  // Prefilter: two biquad sections (b0, b1, b2, a1, a2) and, per signal (theta, w1, w2, tau)
  // and section, the state (x1, x2, y1, y2).
  std::array<std::array<double, 5>, 2> biquad_{};
  std::array<std::array<std::array<double, 4>, 2>, 4> filter_state_{};
  bool prefilter_ = false;
  // Last regressors, circular, for the IV instruments.
  static constexpr int kMaxInstrumentDelay = 16;
  std::array<ident::ZohGreyBoxRegressor, kMaxInstrumentDelay> phi_history_{};
  int phi_head_ = 0;
  long long rows_ = 0;
  double filter(int signal, double x);
  Eigen::Matrix<double, 7, 3> zoh_parameters_ = Eigen::Matrix<double, 7, 3>::Zero();
  // The modal columns as of the last refresh_modes() (0 for a mode the estimate lacks).
  std::array<double, 4> last_modes_{};

 public:
  /// Updates the continuous parameters (kZohArx) and the modal columns (call from the consumer
  /// about once a second; allocates). A discrete estimate without a ZOH equivalent (early in a
  /// run) keeps the previous values.
  void refresh_modes();
};

/// "7.81 Hz (zeta 0.0100), 37.0 Hz (zeta 0.0200)": the modes of an estimate as the live progress
/// line and the run summary print them ("no complex pole pair yet" without one).
std::string describe_modes(const ModalEstimate& modes);

}  // namespace flexid::ident
