#include "flexid/rig/safety.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace flexid::rig {

const char* to_string(Trip t) {
  switch (t) {
    case Trip::kNone:
      return "none";
    case Trip::kJointLimit:
      return "joint soft limit";
    case Trip::kTipDeflection:
      return "tip deflection limit";
    case Trip::kSensorTimeout:
      return "sensor timeout";
    case Trip::kBackendFault:
      return "backend fault";
    case Trip::kControllerFault:
      return "controller fault";
    case Trip::kSensorAnomaly:
      return "sensor time anomaly";
    case Trip::kStopRequested:
      return "stop requested";
  }
  return "unknown";
}

Eigen::Vector3d tip_deflection_weights(const model::PhysicalParams& p) {
  if (p.gauge_positions_m.size() != 3) {
    throw std::invalid_argument("tip_deflection_weights: expected 3 gauge positions, got " +
                                std::to_string(p.gauge_positions_m.size()));
  }
  const model::FlexibleLinkModel link(p, 1);
  Eigen::Matrix<double, 3, 2> h;
  for (int g = 0; g < 3; ++g) h.row(g) = link.curvature_row(p.gauge_positions_m[g]).tail(2);
  const Eigen::RowVector2d d = link.deflection_row(p.beam_length_m).tail(2);
  // w = (H^T H)^-1 H^T kappa, nu(L) = d w.
  const Eigen::Matrix<double, 2, 3> pinv = (h.transpose() * h).ldlt().solve(h.transpose());
  return (d * pinv).transpose();
}

SafetySupervisor::SafetySupervisor(const SafetyLimits& limits, const Eigen::Vector3d& tip_weights,
                                   double period_s)
    : limits_(limits), tip_weights_(tip_weights), period_s_(period_s) {
  if (!(limits.torque_limit_n_m > 0.0) || !(limits.torque_rate_limit_n_m_per_s > 0.0) ||
      !(limits.joint_min_rad < limits.joint_max_rad) || !(limits.tip_deflection_limit_m > 0.0) ||
      limits.sensor_timeout_periods < 1 || !(limits.stop_ramp_s >= 0.0) || !(period_s > 0.0)) {
    throw std::invalid_argument(
        "safety limits: need torque_limit > 0, rate limit > 0, joint_min < joint_max, "
        "tip_deflection_limit > 0, sensor_timeout_periods >= 1, stop_ramp >= 0");
  }
}

void SafetySupervisor::trip(Trip t, const char* message) {
  if (trip_ != Trip::kNone || t == Trip::kNone) return;
  trip_ = t;
  std::snprintf(message_, sizeof message_, "%s: %s", to_string(t), message);
  if (t == Trip::kSensorTimeout || t == Trip::kBackendFault || limits_.stop_ramp_s == 0.0) {
    last_torque_ = 0.0;  // State unknown or device gone: no ramp.
  }
  const double ramp_ticks = std::max(1.0, limits_.stop_ramp_s / period_s_);
  ramp_step_ = std::abs(last_torque_) / ramp_ticks;
}

void SafetySupervisor::clear() {
  trip_ = Trip::kNone;
  message_[0] = '\0';
  last_torque_ = 0.0;
}

void SafetySupervisor::check(const SensorSample& s) {
  if (trip_ != Trip::kNone) return;
  char msg[160];
  if (s.joint_angle_rad < limits_.joint_min_rad || s.joint_angle_rad > limits_.joint_max_rad) {
    std::snprintf(msg, sizeof msg, "joint angle %.4f rad outside [%.4f, %.4f] at t = %.3f s",
                  s.joint_angle_rad, limits_.joint_min_rad, limits_.joint_max_rad, s.time_s);
    trip(Trip::kJointLimit, msg);
    return;
  }
  tip_deflection_ = tip_weights_(0) * s.curvature_per_m[0] +
                    tip_weights_(1) * s.curvature_per_m[1] + tip_weights_(2) * s.curvature_per_m[2];
  if (std::abs(tip_deflection_) > limits_.tip_deflection_limit_m) {
    std::snprintf(msg, sizeof msg,
                  "tip deflection %.4f m from the gauges exceeds %.4f m at t = %.3f s",
                  tip_deflection_, limits_.tip_deflection_limit_m, s.time_s);
    trip(Trip::kTipDeflection, msg);
  }
}

double SafetySupervisor::filter_torque(double requested, const SensorSample& s) {
  check(s);
  if (trip_ == Trip::kNone && !std::isfinite(requested)) {
    trip(Trip::kControllerFault, "non-finite torque command");
  }
  if (trip_ != Trip::kNone) {
    // Ramp towards zero at the rate fixed when the trip latched.
    if (std::abs(last_torque_) <= ramp_step_ * (1.0 + 1e-9)) {
      last_torque_ = 0.0;
    } else {
      last_torque_ -= std::copysign(ramp_step_, last_torque_);
    }
    return last_torque_;
  }
  double tau = requested;
  if (std::abs(tau) > limits_.torque_limit_n_m) {
    tau = std::copysign(limits_.torque_limit_n_m, tau);
    ++clamped_;
  }
  const double max_step = limits_.torque_rate_limit_n_m_per_s * period_s_;
  if (std::abs(tau - last_torque_) > max_step) {
    tau = last_torque_ + std::copysign(max_step, tau - last_torque_);
    ++rate_limited_;
  }
  last_torque_ = tau;
  return tau;
}

double SafetySupervisor::filter_reference(double requested, const SensorSample& s) {
  check(s);
  if (trip_ == Trip::kNone && !std::isfinite(requested)) {
    trip(Trip::kControllerFault, "non-finite joint reference");
  }
  if (trip_ != Trip::kNone) return std::numeric_limits<double>::quiet_NaN();
  // Keep the reference 5 % inside the soft limits so the servo's overshoot does not trip them.
  const double margin = 0.05 * (limits_.joint_max_rad - limits_.joint_min_rad);
  return std::clamp(requested, limits_.joint_min_rad + margin, limits_.joint_max_rad - margin);
}

}  // namespace flexid::rig
