#include "flexid/rig/emulated_rig.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>

namespace flexid::rig {

EmulatedRig::EmulatedRig(const EmulatedRigOptions& o)
    : options_(o), sim_(o.params, o.simulator), rng_(o.noise_seed) {
  reset();
}

void EmulatedRig::reset() {
  sim_.reset();
  held_ = {};
  status_ = 0;
  last_command_sequence_ = 0;
  applied_torque_ = 0.0;
  since_command_s_ = 0.0;
  rng_.seed(options_.noise_seed);
  noise_.reset();
  fault_message_[0] = '\0';
}

RawSample EmulatedRig::sample(std::uint64_t sequence) {
  RawSample r;
  r.sequence = sequence;
  r.device_time_s = sim_.time_s();
  const double counts =
      sim_.hub_angle_rad() * options_.scaling.encoder_counts_per_rev / (2.0 * std::numbers::pi);
  // An incremental encoder reports whole counts: floor, not round (the count changes at edges).
  r.encoder_counts = options_.encoder_offset_counts + static_cast<std::int32_t>(std::floor(counts));
  const auto& pos = options_.params.gauge_positions_m;
  for (int g = 0; g < kGaugeCount; ++g) {
    const double kappa = g < static_cast<int>(pos.size()) ? sim_.curvature_per_m(pos[g]) : 0.0;
    double v = kappa * options_.scaling.gauge_gain_per_curvature[g] + options_.gauge_offsets[g];
    if (options_.gauge_noise_std > 0.0) v += options_.gauge_noise_std * noise_(rng_);
    r.gauges[g] = v;
  }
  r.status = status_ | protocol::kStatusSimulated;
  r.applied_torque_n_m = applied_torque_;
  r.tip_truth_m = sim_.tip_displacement_m();
  return r;
}

void EmulatedRig::command(const Command& c, std::uint64_t command_sequence) {
  last_command_sequence_ = command_sequence;
  since_command_s_ = 0.0;
  if (!c.enable) {
    // Disable clears the latched watchdog (like re-enabling a hardware amplifier), never a
    // simulation fault.
    status_ &=
        ~(protocol::kStatusArmed | protocol::kStatusTorqueOn | protocol::kStatusWatchdogTripped);
    held_ = {};
    return;
  }
  if (status_ & (protocol::kStatusWatchdogTripped | protocol::kStatusFault)) return;
  status_ |= protocol::kStatusArmed | protocol::kStatusTorqueOn;
  held_ = c;
}

bool EmulatedRig::advance() {
  const double ts = period_s();
  if ((status_ & protocol::kStatusArmed) && options_.watchdog_s > 0.0) {
    since_command_s_ += ts;
    if (since_command_s_ > options_.watchdog_s + 1e-12) {
      status_ |= protocol::kStatusWatchdogTripped;
      status_ &= ~(protocol::kStatusArmed | protocol::kStatusTorqueOn);
      held_ = {};
    }
  }
  double tau = 0.0;
  if ((status_ & protocol::kStatusTorqueOn) && held_.enable) {
    if (held_.mode == CommandMode::kTorque) {
      tau = held_.value;
    } else {
      tau = options_.joint_servo_kp_n_m_per_rad * (held_.value - sim_.hub_angle_rad()) -
            options_.joint_servo_kd_n_m_s_per_rad * sim_.hub_rate_rad_s();
    }
  }
  if (status_ & protocol::kStatusFault) tau = 0.0;
  try {
    const model::SimStep s = sim_.step(tau);
    applied_torque_ = s.applied_torque_n_m;
    if (s.saturated) {
      status_ |= protocol::kStatusSaturated;
    } else {
      status_ &= ~protocol::kStatusSaturated;
    }
  } catch (const std::exception& e) {
    // The simulator keeps its last valid state; the rig is broken until reset().
    std::snprintf(fault_message_, sizeof fault_message_, "simulated rig: %s", e.what());
    status_ |= protocol::kStatusFault;
    status_ &= ~(protocol::kStatusArmed | protocol::kStatusTorqueOn);
    applied_torque_ = 0.0;
    held_ = {};
    return false;
  }
  return true;
}

}  // namespace flexid::rig
