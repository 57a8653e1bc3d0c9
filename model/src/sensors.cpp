#include "flexid/model/sensors.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace flexid::model {
namespace {
constexpr double kTwoPi = 6.283185307179586476925286766559;
}  // namespace

void GaussianNoise::reseed(std::uint64_t seed) {
  engine_.seed(seed);
  has_spare_ = false;
}

double GaussianNoise::next() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  constexpr double kScale = 1.0 / 9007199254740992.0;                     // 2^-53
  const double u1 = 1.0 - static_cast<double>(engine_() >> 11) * kScale;  // (0, 1]
  const double u2 = static_cast<double>(engine_() >> 11) * kScale;        // [0, 1)
  const double r = std::sqrt(-2.0 * std::log(u1));
  spare_ = r * std::sin(kTwoPi * u2);
  has_spare_ = true;
  return r * std::cos(kTwoPi * u2);
}

SensorSuite::SensorSuite(const FlexibleLinkModel& link, const SensorOptions& o) {
  if (o.encoder_pulses_per_rev < 1 || o.encoder_quadrature < 1) {
    throw std::invalid_argument(
        "sensor option 'encoder_pulses_per_rev' and 'encoder_quadrature': expected integers >= 1, "
        "got " +
        std::to_string(o.encoder_pulses_per_rev) + " and " + std::to_string(o.encoder_quadrature));
  }
  counts_per_rev_ = o.encoder_pulses_per_rev * o.encoder_quadrature;
  gauges_ = o.gauges;
  if (gauges_.empty()) {
    for (double s : link.params().gauge_positions_m) {
      GaugeCalibration g;
      g.position_m = s;
      gauges_.push_back(g);
    }
  }
  const double l = link.params().beam_length_m;
  curvature_rows_.resize(static_cast<Eigen::Index>(gauges_.size()), link.dofs());
  for (std::size_t i = 0; i < gauges_.size(); ++i) {
    const GaugeCalibration& g = gauges_[i];
    const std::string name = "gauges[" + std::to_string(i) + "]";
    if (!(std::isfinite(g.position_m) && g.position_m >= 0.0 && g.position_m <= l)) {
      throw std::invalid_argument("sensor option '" + name +
                                  ".position_m': expected a position in [0, " + std::to_string(l) +
                                  "] m, got " + std::to_string(g.position_m));
    }
    if (!(std::isfinite(g.gain_per_inv_m) && g.gain_per_inv_m != 0.0)) {
      throw std::invalid_argument("sensor option '" + name +
                                  ".gain_per_inv_m': expected a finite nonzero gain");
    }
    if (!(std::isfinite(g.offset))) {
      throw std::invalid_argument("sensor option '" + name + ".offset': expected a finite number");
    }
    if (!(std::isfinite(g.noise_std) && g.noise_std >= 0.0)) {
      throw std::invalid_argument("sensor option '" + name +
                                  ".noise_std': expected a finite number >= 0");
    }
    curvature_rows_.row(static_cast<Eigen::Index>(i)) = link.curvature_row(g.position_m);
  }
  tip_row_ = link.tip_displacement_row();
  noise_.reseed(o.seed);
}

double SensorSuite::encoder_resolution_rad() const { return kTwoPi / counts_per_rev_; }

std::int64_t SensorSuite::encoder_counts(double theta_rad) const {
  // The tiny relative guard keeps exact multiples of the resolution (e.g. theta = 0) on
  // their own count despite rounding in theta * cpr / 2 pi.
  const double c = theta_rad * counts_per_rev_ / kTwoPi;
  return static_cast<std::int64_t>(std::floor(c + 1e-9 * std::max(1.0, std::abs(c))));
}

void SensorSuite::read(const Eigen::Ref<const Eigen::VectorXd>& q, double time_s,
                       SensorReading& out) {
  if (q.size() != curvature_rows_.cols()) {
    throw std::invalid_argument("SensorSuite::read: q has " + std::to_string(q.size()) +
                                " entries, expected " + std::to_string(curvature_rows_.cols()));
  }
  out.time_s = time_s;
  out.encoder_counts = encoder_counts(q(0));
  out.encoder_angle_rad = static_cast<double>(out.encoder_counts) * encoder_resolution_rad();
  if (out.gauges.size() != curvature_rows_.rows()) out.gauges.resize(curvature_rows_.rows());
  for (std::size_t i = 0; i < gauges_.size(); ++i) {
    const GaugeCalibration& g = gauges_[i];
    const double curvature = curvature_rows_.row(static_cast<Eigen::Index>(i)).dot(q);
    const double noise = noise_.next();  // drawn even at zero noise: same sequence alignment
    out.gauges(static_cast<Eigen::Index>(i)) =
        g.gain_per_inv_m * curvature + g.offset + g.noise_std * noise;
  }
  out.tip_truth_m = tip_row_.dot(q);
}

SensorReading SensorSuite::read(const Eigen::Ref<const Eigen::VectorXd>& q, double time_s) {
  SensorReading r;
  read(q, time_s, r);
  return r;
}

}  // namespace flexid::model
