#pragma once
// Safety supervisor of the rig loop: torque limit (clamp) and rate limit (slew), joint-angle
// soft limits, a tip-deflection limit estimated from the strain gauges, the sensor-timeout
// watchdog, and stop requests (SIGINT/SIGTERM). Every trip latches until clear(): the torque
// goes to zero (ramped over stop_ramp_s, or at once for a sensor timeout, when the state is
// unknown) and the loop stops. filter() is real-time safe.
#include <Eigen/Dense>
#include <array>
#include <cstdint>

#include "flexid/model/flexible_link.hpp"
#include "flexid/rig/backend.hpp"

namespace flexid::rig {

struct SafetyLimits {
  double torque_limit_n_m = 2.0;               ///< |tau| clamped to this.
  double torque_rate_limit_n_m_per_s = 400.0;  ///< |dtau/dt| clamped to this.
  double joint_min_rad = -1.8;                 ///< Soft limits: trip outside [min, max].
  double joint_max_rad = 1.8;
  /// |nu(L)| from the gauges; trip above. 45 mm: 90 % of the 10 %-of-L validity bound of the
  /// quadratic model (model/simulator.hpp), about what the 1 mm IST beam bears elastically.
  double tip_deflection_limit_m = 0.045;
  int sensor_timeout_periods = 2;  ///< No fresh sample within this many periods.
  double stop_ramp_s = 0.05;       ///< Ramp to zero after a trip or stop request.
};

enum class Trip {
  kNone,
  kJointLimit,
  kTipDeflection,
  kSensorTimeout,
  kBackendFault,
  kControllerFault,  ///< Non-finite command.
  kSensorAnomaly,    ///< A sample the loop rejected (device time not increasing).
  kStopRequested,    ///< SIGINT/SIGTERM or the requested duration is over... (not a fault)
};
const char* to_string(Trip t);

/// Tip deflection nu(L) = w . curvature from the gauges: least-squares elastic coordinates of
/// the N = 1 Hermite model from the gauge curvature rows, then the deflection row at L.
Eigen::Vector3d tip_deflection_weights(const model::PhysicalParams& p);

class SafetySupervisor {
 public:
  SafetySupervisor(const SafetyLimits& limits, const Eigen::Vector3d& tip_weights, double period_s);

  /// Torque command -> torque to send, given this tick's sample. Checks the soft limits and
  /// the deflection, applies clamp and slew, and after a trip the ramp to zero.
  double filter_torque(double requested_n_m, const SensorSample& s);
  /// Joint-reference command: clamped into the soft limits (minus a margin), checks the same
  /// trips; after a trip returns NaN (the caller sends torque off).
  double filter_reference(double requested_rad, const SensorSample& s);

  /// Latches a trip (first one wins). message is copied into a fixed buffer.
  void trip(Trip t, const char* message);
  void clear();
  Trip tripped() const { return trip_; }
  const char* message() const { return message_; }
  /// True once a trip latched and the output has ramped to zero: the loop may stop.
  bool stopped() const { return trip_ != Trip::kNone && last_torque_ == 0.0; }
  double estimated_tip_deflection_m() const { return tip_deflection_; }
  std::uint64_t clamped_ticks() const { return clamped_; }
  std::uint64_t rate_limited_ticks() const { return rate_limited_; }
  const SafetyLimits& limits() const { return limits_; }
  double last_torque_n_m() const { return last_torque_; }

 private:
  void check(const SensorSample& s);
  SafetyLimits limits_;
  Eigen::Vector3d tip_weights_;
  double period_s_;
  Trip trip_ = Trip::kNone;
  char message_[200] = {};
  double last_torque_ = 0.0;
  double ramp_step_ = 0.0;
  double tip_deflection_ = 0.0;
  std::uint64_t clamped_ = 0, rate_limited_ = 0;
};

}  // namespace flexid::rig
