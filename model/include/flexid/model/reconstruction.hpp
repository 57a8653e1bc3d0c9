#pragma once
// State reconstruction from the rig's sensors: generalized coordinates q = [theta, w...] from the
// encoder and the strain gauges (weighted least squares over the gauges' curvature rows), and
// q', q'' by Savitzky-Golay differentiation (offline non-causal for logs, causal for live use).
// The RLS of seed eq. (4.50) needs q, q', q'' and tau.
#include <Eigen/Dense>
#include <vector>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/sensors.hpp"

namespace flexid::model {

/// Least-squares map from gauge readings to the elastic coordinates of `link`:
///   readings_i = gain_i * c_i^T w + offset_i + noise_i   (c_i: curvature row at gauge i)
///   w = (H^T W H)^-1 H^T W (readings - offsets),  H_i = gain_i c_i^T,  W = diag(1/sigma_i^2)
/// (unit weights when a gauge has zero noise). Needs at least as many gauges as elastic
/// coordinates (2N): for N = 1, two unknowns from two or three gauges.
class CoordinateReconstructor {
 public:
  /// Throws std::invalid_argument when the gauges cannot determine w (too few, or H rank
  /// deficient), naming the counts.
  CoordinateReconstructor(const FlexibleLinkModel& link,
                          const std::vector<GaugeCalibration>& gauges);

  int dofs() const { return dofs_; }
  /// q from the encoder angle and the gauge readings; does not allocate.
  void reconstruct(double encoder_angle_rad, const Eigen::Ref<const Eigen::VectorXd>& readings,
                   Eigen::Ref<Eigen::VectorXd> q) const;
  Eigen::VectorXd reconstruct(double encoder_angle_rad,
                              const Eigen::Ref<const Eigen::VectorXd>& readings) const;
  /// Covariance of the reconstructed w from the gauge noise: (H^T W H)^-1 (noisy gauges).
  const Eigen::MatrixXd& elastic_covariance() const { return covariance_; }
  /// The (2N x gauges) estimator matrix.
  const Eigen::MatrixXd& estimator() const { return estimator_; }

 private:
  int dofs_;
  Eigen::MatrixXd estimator_, covariance_;
  Eigen::VectorXd offsets_;
};

/// Weights w over [encoder angle, gauge readings...] with tip = w . [theta; readings - offsets]:
/// the tip output row of `link` applied to the reconstructed coordinates (what the rig can
/// measure of the tip: tip_m itself is simulation truth only).
Eigen::RowVectorXd tip_reconstruction_weights(const FlexibleLinkModel& link,
                                              const std::vector<GaugeCalibration>& gauges);

/// Savitzky-Golay: local least-squares polynomial of `polynomial_order` over 2 half_window + 1
/// samples. For order p and window 2m+1 the smoothed value and derivatives are exact for
/// polynomials of degree <= p; noise gain on the k-th derivative scales as 1/(m^(k+1/2) Ts^k).
struct SavitzkyGolayOptions {
  int half_window = 15;
  int polynomial_order = 3;
};

/// Weights w so that sum_j w_j x[i0 + j] (j = 0 .. 2m) is the `derivative`-th derivative (per
/// sample, divide by Ts^derivative) of the polynomial fitted to the window, evaluated at window
/// position `eval_index` (m: centre; 2m: newest sample).
Eigen::VectorXd savitzky_golay_weights(int half_window, int polynomial_order, int derivative,
                                       int eval_index);

struct Derivatives {
  Eigen::MatrixXd value, first, second;  ///< samples x channels
};

/// Offline (non-causal, zero-lag) smoothing and differentiation of each column of x sampled at
/// sample_period_s; the first and last half_window samples use the end windows' polynomials.
/// Throws std::invalid_argument if there are fewer samples than the window.
Derivatives savitzky_golay(const Eigen::Ref<const Eigen::MatrixXd>& x, double sample_period_s,
                           const SavitzkyGolayOptions& options = {});

/// Causal Savitzky-Golay for live use: after each push, value/first/second are the fitted
/// polynomial and its derivatives at the newest sample (delay-free, noisier than the centred
/// fit). Ring buffer preallocated; push() does not allocate.
class CausalSavitzkyGolay {
 public:
  CausalSavitzkyGolay(int channels, double sample_period_s,
                      const SavitzkyGolayOptions& options = {});
  void push(const Eigen::Ref<const Eigen::VectorXd>& x);
  void reset();
  /// True once the window is full (before that, outputs are zero).
  bool ready() const { return count_ >= window_; }
  const Eigen::VectorXd& value() const { return value_; }
  const Eigen::VectorXd& first() const { return first_; }
  const Eigen::VectorXd& second() const { return second_; }

 private:
  int channels_, window_;
  double ts_;
  Eigen::VectorXd w0_, w1_, w2_;
  Eigen::MatrixXd buffer_;  // channels x window, circular
  int head_ = 0, count_ = 0;
  Eigen::VectorXd value_, first_, second_;
};

/// q, q', q'' over a log (rows: samples) from encoder angles and gauge readings: q is the
/// per-sample least-squares reconstruction smoothed by the same Savitzky-Golay fit that gives the
/// derivatives (zero lag; choose the window to pass the highest bending mode of interest).
struct ReconstructedTrajectory {
  Eigen::MatrixXd q, qdot, qddot;  ///< samples x dofs
};
ReconstructedTrajectory reconstruct_trajectory(
    const CoordinateReconstructor& reconstructor,
    const Eigen::Ref<const Eigen::VectorXd>& encoder_angle_rad,
    const Eigen::Ref<const Eigen::MatrixXd>& gauge_readings, double sample_period_s,
    const SavitzkyGolayOptions& options = {});

}  // namespace flexid::model
