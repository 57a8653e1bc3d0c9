#pragma once
// Sensor models of the IST rig (seed sec. 2.2): an incremental joint encoder and strain-gauge
// bridges on the beam, plus a 'truth' tip channel for simulation only. Noise is reproducible
// from a seed on every platform: std::mt19937_64 (fully specified by the standard) and our own
// Box-Muller transform (std::normal_distribution is not portable across standard libraries).
#include <Eigen/Dense>
#include <cstdint>
#include <random>
#include <vector>

#include "flexid/model/flexible_link.hpp"

namespace flexid::model {

/// Standard normal variates: std::mt19937_64 + Box-Muller (both variates of each pair used).
/// u1 in (0, 1] and u2 in [0, 1) from the top 53 bits of one engine draw each.
class GaussianNoise {
 public:
  explicit GaussianNoise(std::uint64_t seed = 1) { reseed(seed); }
  void reseed(std::uint64_t seed);
  double next();

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

struct GaugeCalibration {
  double position_m = 0.0;      ///< Along the beam from its root.
  double gain_per_inv_m = 1.0;  ///< Bridge output per unit curvature nu'' [reading / (1/m)].
  double offset = 0.0;          ///< Bridge output at zero curvature [reading].
  /// Standard deviation of the additive white Gaussian noise [reading]. 1e-3 1/m of curvature is
  /// 0.5 microstrain on the 1 mm IST beam (strain = nu'' * width / 2).
  double noise_std = 1e-3;
};

struct SensorOptions {
  /// Encoder lines per revolution; with x4 quadrature decoding (both edges of both channels)
  /// the counter advances encoder_quadrature * pulses per revolution: 2000 * 4 = 8000
  /// counts/rev, a resolution of 2 pi / 8000 = 7.85e-4 rad.
  int encoder_pulses_per_rev = 2000;
  int encoder_quadrature = 4;
  /// Empty: one gauge per params.gauge_positions_m with the defaults of GaugeCalibration.
  std::vector<GaugeCalibration> gauges;
  std::uint64_t seed = 1;
};

/// One sample of every sensor. gauges has one entry per gauge.
struct SensorReading {
  double time_s = 0.0;
  std::int64_t encoder_counts = 0;
  double encoder_angle_rad = 0.0;  ///< encoder_counts * 2 pi / counts_per_rev.
  Eigen::VectorXd gauges;
  double tip_truth_m = 0.0;  ///< (r + L) theta + nu(L), simulation only.
};

class SensorSuite {
 public:
  /// Throws std::invalid_argument for non-positive encoder settings, gauges off the beam,
  /// negative noise or zero gains.
  SensorSuite(const FlexibleLinkModel& link, const SensorOptions& options = {});

  int counts_per_rev() const { return counts_per_rev_; }
  double encoder_resolution_rad() const;
  const std::vector<GaugeCalibration>& gauges() const { return gauges_; }
  /// Rows mapping q to the curvature at each gauge (gauges x dofs).
  const Eigen::MatrixXd& curvature_rows() const { return curvature_rows_; }

  /// Incremental encoder count for a joint angle: floor(theta * counts_per_rev / 2 pi) (the
  /// counter changes at each edge, so the count is the last edge passed; zero at theta = 0).
  std::int64_t encoder_counts(double theta_rad) const;

  /// Samples all sensors at state q (size dofs). Does not allocate when out.gauges already has
  /// the right size. Each call consumes one noise draw per gauge.
  void read(const Eigen::Ref<const Eigen::VectorXd>& q, double time_s, SensorReading& out);
  SensorReading read(const Eigen::Ref<const Eigen::VectorXd>& q, double time_s);

  /// Restarts the noise sequence.
  void reseed(std::uint64_t seed) { noise_.reseed(seed); }

 private:
  int counts_per_rev_;
  std::vector<GaugeCalibration> gauges_;
  Eigen::MatrixXd curvature_rows_;
  Eigen::RowVectorXd tip_row_;
  GaussianNoise noise_;
};

}  // namespace flexid::model
