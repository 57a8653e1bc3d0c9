#pragma once
// The simulated rig as a device: the nonlinear simulator (model/simulator.hpp) plus the IST
// rig's sensors (2000-line quadrature encoder, three strain-gauge bridges with offsets and
// noise), the target's joint servo for joint-reference commands, and a hardware-style command
// watchdog. One class serves both the in-process `sim` backend and `flexid rig-emulator`, so the
// two produce the same trajectories for the same commands (up to the emulator's timing noise).
//
// Tick semantics (both uses): sample() gives y_k at t_k; the command answering it is held over
// [t_k, t_{k+1}) by advance(). No allocation after construction.
#include <array>
#include <cstdint>
#include <random>

#include "flexid/model/params.hpp"
#include "flexid/model/simulator.hpp"
#include "flexid/rig/backend.hpp"

namespace flexid::rig {

struct EmulatedRigOptions {
  model::PhysicalParams params = model::preset("ist-rig");
  model::SimulatorOptions simulator;  ///< sample_period_s is the device period.
  SensorScaling scaling;
  /// Raw reading at zero curvature (what calibrate() must remove), per gauge.
  std::array<double, kGaugeCount> gauge_offsets{0.012, -0.008, 0.005};
  /// White noise on each raw gauge reading (standard deviation, raw units); 0: none.
  double gauge_noise_std = 0.0;
  std::uint64_t noise_seed = 1;
  /// Encoder reading at theta = 0 (incremental encoders start anywhere).
  std::int32_t encoder_offset_counts = 1234;
  /// Joint servo of the target for CommandMode::kJointReference: tau = kp e - kd theta'.
  double joint_servo_kp_n_m_per_rad = 2.0;
  double joint_servo_kd_n_m_s_per_rad = 0.2;
  /// Torque off (and the watchdog status bit, latched until a disable command) when no valid
  /// command arrived for this long while armed; 0 disables.
  double watchdog_s = 0.02;
};

class EmulatedRig {
 public:
  explicit EmulatedRig(const EmulatedRigOptions& o = {});

  /// Back to rest at time 0, torque off, watchdog cleared.
  void reset();
  /// Sensors at the current instant, with the given sequence number.
  RawSample sample(std::uint64_t sequence);
  /// A command arrived (sets the held command, feeds the watchdog). enable=false disarms and
  /// clears a watchdog trip.
  void command(const Command& c, std::uint64_t command_sequence);
  /// One device period with the held command (watchdog checked first). Returns false and sets
  /// the fault status when the simulator left its validity (torque is then off for good).
  bool advance();

  double time_s() const { return sim_.time_s(); }
  double period_s() const { return options_.simulator.sample_period_s; }
  std::uint32_t status() const { return status_; }
  bool watchdog_tripped() const { return status_ & protocol::kStatusWatchdogTripped; }
  double applied_torque_n_m() const { return applied_torque_; }
  std::uint64_t last_command_sequence() const { return last_command_sequence_; }
  const model::Simulator& simulator() const { return sim_; }
  const EmulatedRigOptions& options() const { return options_; }
  const char* fault_message() const { return fault_message_; }

 private:
  EmulatedRigOptions options_;
  model::Simulator sim_;
  Command held_;
  std::uint32_t status_ = 0;
  std::uint64_t last_command_sequence_ = 0;
  double applied_torque_ = 0.0;
  double since_command_s_ = 0.0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  char fault_message_[160] = {};
};

}  // namespace flexid::rig
