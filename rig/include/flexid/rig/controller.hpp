#pragma once
// The rig's own controllers, on the one controller interface (control::Controller: immutable,
// per-run state in a Workspace made once before the loop, no allocation in reset()/update()):
// the open-loop excitation (torque signals) and the host-side joint PD of seed eq. (3.22) for
// joint-angle references. The loop runs these and every controller `flexid design` writes alike.
#include <memory>
#include <string>

#include "flexid/control/controller.hpp"
#include "flexid/datasets/excitation.hpp"
#include "flexid/model/joint_loop.hpp"

namespace flexid::rig {

/// Torque = excitation(t) (zero before its start; the first tick is at t = 0 where every
/// signal with start = 0 other than step/pulse is 0 -- a step starting at 0 would be a bump, so
/// open-loop signals are delayed by one period when they are nonzero at t = 0).
class OpenLoopController final : public control::Controller {
 public:
  /// Throws std::invalid_argument for a joint-* signal (those run under the joint PD).
  OpenLoopController(datasets::Excitation e, double period_s);
  std::string type() const override { return "open-loop"; }
  std::string description() const override { return "torque " + e_.spec(); }
  double sample_period_s() const override { return period_s_; }
  std::unique_ptr<control::Workspace> make_workspace() const override;
  void reset(const control::Measurement& m, control::Workspace& w) const override;
  double update(const control::Measurement& m, control::Workspace& w) const override;
  /// type, sample_period_s and input (the excitation spec): what load_controller reads.
  void save(control::RecordWriter& out) const override;

 private:
  datasets::Excitation e_;
  double period_s_;
};

/// tau = kp (theta_ref - theta) - kv v with theta_ref = theta_0 + r(t) (bumpless): the one joint
/// loop of model/joint_loop.hpp (seed eq. 3.22), v the encoder's filtered backward difference.
/// Reports joint_ref_rad.
class JointPdController final : public control::Controller {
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
  double sample_period_s() const override { return loop_.sample_period_s(); }
  std::map<std::string, double> gains() const override;
  std::unique_ptr<control::Workspace> make_workspace() const override;
  void reset(const control::Measurement& m, control::Workspace& w) const override;
  double update(const control::Measurement& m, control::Workspace& w) const override;
  /// type, sample_period_s, kp, kv, rate_filter_s and reference: what load_controller reads.
  void save(control::RecordWriter& out) const override;

 private:
  datasets::Excitation r_;
  model::JointPdLoop loop_;
};

/// From an excitation spec: torque signals -> OpenLoopController, joint-* -> JointPdController
/// with the spec's gains.
std::unique_ptr<control::Controller> make_excitation_controller(const std::string& spec,
                                                                double period_s);
/// The same from an excitation already parsed (rig excite checks it first).
std::unique_ptr<control::Controller> make_excitation_controller(const datasets::Excitation& e,
                                                                double period_s);

/// Loads a controller file (YAML with `type`): "open-loop" (key input: excitation spec),
/// "joint-pd" (kp, kv, reference: spec, rate_filter_s), or any controller written by `flexid
/// design` (control::load_controller). A period in the file (sample_period_s) must equal
/// period_s. Throws std::invalid_argument naming the file and key.
std::unique_ptr<control::Controller> load_controller(const std::string& path, double period_s);

}  // namespace flexid::rig
