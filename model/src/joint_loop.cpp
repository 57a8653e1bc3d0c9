#include "flexid/model/joint_loop.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace flexid::model {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("joint PD loop: " + what);
}

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

double velocity_filter_pole(double velocity_filter_hz, double sample_period_s) {
  require(std::isfinite(velocity_filter_hz) && velocity_filter_hz >= 0.0,
          "velocity_filter_hz must be >= 0 Hz, got " + number(velocity_filter_hz));
  require(std::isfinite(sample_period_s) && sample_period_s > 0.0,
          "the sample period must be > 0 s, got " + number(sample_period_s));
  return velocity_filter_hz > 0.0
             ? std::exp(-2.0 * std::numbers::pi * velocity_filter_hz * sample_period_s)
             : 0.0;
}

double velocity_filter_hz_for_time_constant(double time_constant_s, double sample_period_s) {
  require(std::isfinite(time_constant_s) && time_constant_s >= 0.0,
          "the rate filter's time constant must be >= 0 s, got " + number(time_constant_s));
  require(std::isfinite(sample_period_s) && sample_period_s > 0.0,
          "the sample period must be > 0 s, got " + number(sample_period_s));
  if (time_constant_s == 0.0) return 0.0;
  // a = tau / (tau + Ts) = exp(-2 pi f Ts); log1p keeps a near 1 (tau >> Ts) accurate.
  return std::log1p(sample_period_s / time_constant_s) / (2.0 * std::numbers::pi * sample_period_s);
}

double velocity_filter_time_constant_s(double velocity_filter_hz, double sample_period_s) {
  const double a = velocity_filter_pole(velocity_filter_hz, sample_period_s);
  return sample_period_s * a / (1.0 - a);
}

JointPdLoop::JointPdLoop(const JointPdGains& gains, double sample_period_s)
    : gains_(gains), ts_(sample_period_s) {
  require(std::isfinite(gains.kp_n_m_per_rad) && gains.kp_n_m_per_rad >= 0.0,
          "kp must be a finite gain >= 0 N m/rad, got " + number(gains.kp_n_m_per_rad));
  require(std::isfinite(gains.kv_n_m_s_per_rad) && gains.kv_n_m_s_per_rad >= 0.0,
          "kv must be a finite gain >= 0 N m s/rad, got " + number(gains.kv_n_m_s_per_rad));
  a_ = velocity_filter_pole(gains.velocity_filter_hz, sample_period_s);
}

std::string JointPdLoop::describe() const {
  std::ostringstream s;
  s << "kp=" << gains_.kp_n_m_per_rad << " N m/rad, kv=" << gains_.kv_n_m_s_per_rad
    << " N m s/rad, ";
  if (gains_.velocity_filter_hz > 0.0) {
    s << "velocity filter " << gains_.velocity_filter_hz << " Hz";
  } else {
    s << "unfiltered velocity";
  }
  return s.str();
}

}  // namespace flexid::model
