#pragma once
// What the rig loop runs each tick. RigController is the loop-side interface (no allocation
// in start()/update()); the built-in ones are the open-loop excitation (torque signals) and the
// host-side joint PD of seed eq. (3.22) for joint-angle references. Controllers from control/
// plug in through the same interface.
#include <map>
#include <memory>
#include <string>

#include "flexid/datasets/excitation.hpp"
#include "flexid/rig/backend.hpp"

namespace flexid::control {
class Controller;
}

namespace flexid::rig {

class RigController {
 public:
  virtual ~RigController() = default;
  /// "open-loop", "joint-pd", ...: recorded in the log.
  virtual std::string type() const = 0;
  virtual std::string description() const = 0;
  /// Gains recorded in the log's controller.gains (typed; a joint-PD controller records kp, kv
  /// and velocity_filter_hz, so `flexid refine` can replay its loop). Empty: none.
  virtual std::map<std::string, double> gains() const { return {}; }
  virtual CommandMode mode() const { return CommandMode::kTorque; }
  /// First sample after arming: initialize so that the first command matches the current
  /// state (bumpless): a reference is offset to start at the measured angle.
  virtual void start(const SensorSample& s) = 0;
  /// Command value (torque [N m] or joint reference [rad]) for this tick. No allocation.
  virtual double update(const SensorSample& s, double t_s) = 0;
  /// The reference signal of this tick for the log (joint_ref_rad), NaN when none.
  virtual double reference() const { return std::numeric_limits<double>::quiet_NaN(); }
  /// The planned / path tip position y_d of this tick for the log (tip_ref_m), NaN when none.
  virtual double tip_reference() const { return std::numeric_limits<double>::quiet_NaN(); }
  /// The path variable gamma of this tick (path-following controllers), NaN when none.
  virtual double path_variable() const { return std::numeric_limits<double>::quiet_NaN(); }
};

/// Torque = excitation(t) (zero before its start; the first tick is at t = 0 where every
/// signal with start = 0 other than step/pulse is 0 — a step starting at 0 would be a bump, so
/// open-loop signals are delayed by one period when they are nonzero at t = 0).
class OpenLoopController final : public RigController {
 public:
  explicit OpenLoopController(datasets::Excitation e, double period_s);
  std::string type() const override { return "open-loop"; }
  std::string description() const override { return "torque " + e_.spec(); }
  void start(const SensorSample& s) override;
  double update(const SensorSample& s, double t_s) override;

 private:
  datasets::Excitation e_;
  double delay_s_ = 0.0;
  double period_s_;
};

/// tau = kp (theta_ref - theta) - kv v with theta_ref = theta_0 + r(t) (bumpless): the one joint
/// loop of model/joint_loop.hpp (seed eq. 3.22), v the encoder's filtered backward difference.
class JointPdController final : public RigController {
 public:
  /// The rig's velocity filter unless a controller file says otherwise: time constant 2 ms
  /// (rate_filter_s), i.e. model::velocity_filter_hz_for_time_constant(2e-3, Ts) (64.5 Hz at
  /// 1 kHz).
  static constexpr double kDefaultRateFilterS = 0.002;
  /// Throws std::invalid_argument naming the gain (model::JointPdLoop).
  JointPdController(datasets::Excitation reference, const model::JointPdGains& gains,
                    double period_s);
  std::string type() const override { return "joint-pd"; }
  std::string description() const override;
  std::map<std::string, double> gains() const override;
  void start(const SensorSample& s) override;
  double update(const SensorSample& s, double t_s) override;
  double reference() const override { return reference_; }

 private:
  datasets::Excitation r_;
  model::JointPdLoop loop_;
  model::JointPdState state_;
  double theta0_ = 0.0, reference_ = 0.0;
};

/// From an excitation spec: torque signals -> OpenLoopController, joint-* -> JointPdController
/// with the spec's gains.
std::unique_ptr<RigController> make_excitation_controller(const std::string& spec, double period_s);

/// A controller designed by control/ on the loop (its workspace allocated here, once).
std::unique_ptr<RigController> make_designed_controller(
    std::shared_ptr<const control::Controller> c);

/// Loads a controller file (YAML with `type`): "open-loop" (key input: excitation spec),
/// "joint-pd" (kp, kv, reference: spec), or any controller written by `flexid design`
/// (control::load_controller; its period must equal period_s). Throws std::invalid_argument
/// naming the file and key.
std::unique_ptr<RigController> load_controller(const std::string& path, double period_s);

}  // namespace flexid::rig
