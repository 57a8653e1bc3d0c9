#include "flexid/rig/controller.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "flexid/control/controller.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/yaml_io.hpp"

namespace flexid::rig {

OpenLoopController::OpenLoopController(datasets::Excitation e, double period_s)
    : e_(std::move(e)), period_s_(period_s) {
  if (e_.target() != datasets::ExcitationTarget::kTorque) {
    throw std::invalid_argument("open-loop controller needs a torque signal, got '" + e_.spec() +
                                "' (joint-* signals run under the joint PD)");
  }
}

void OpenLoopController::start(const SensorSample&) {
  delay_s_ = std::abs(e_.value(0.0)) > 0.0 ? period_s_ : 0.0;
}

double OpenLoopController::update(const SensorSample&, double t_s) {
  return t_s < delay_s_ ? 0.0 : e_.value(t_s - delay_s_);
}

JointPdController::JointPdController(datasets::Excitation reference,
                                     const model::JointPdGains& gains, double period_s)
    : r_(std::move(reference)), loop_(gains, period_s) {}

std::string JointPdController::description() const {
  return "joint PD " + loop_.describe() + ", reference " + r_.spec();
}

std::map<std::string, double> JointPdController::gains() const {
  return datasets::joint_loop_gains(loop_.gains());
}

void JointPdController::start(const SensorSample& s) {
  theta0_ = s.joint_angle_rad;
  loop_.reset(state_, s.joint_angle_rad);
  reference_ = theta0_;
}

double JointPdController::update(const SensorSample& s, double t_s) {
  reference_ = theta0_ + r_.value(t_s);
  return loop_.update(state_, s.joint_angle_rad, reference_);
}

namespace {

// The rig's joint loop: the given gains with the rig's velocity filter (time constant
// rate_filter_s, JointPdController::kDefaultRateFilterS unless a file says otherwise).
model::JointPdGains rig_joint_loop(double kp, double kv, double period_s, double rate_filter_s) {
  return {kp, kv, model::velocity_filter_hz_for_time_constant(rate_filter_s, period_s)};
}

}  // namespace

std::unique_ptr<RigController> make_excitation_controller(const std::string& spec,
                                                          double period_s) {
  datasets::Excitation e = datasets::Excitation::parse(spec);
  if (e.target() == datasets::ExcitationTarget::kJointReference) {
    const auto g = e.joint_pd();
    return std::make_unique<JointPdController>(
        e,
        rig_joint_loop(g.kp_n_m_per_rad, g.kv_n_m_s_per_rad, period_s,
                       JointPdController::kDefaultRateFilterS),
        period_s);
  }
  return std::make_unique<OpenLoopController>(e, period_s);
}

namespace {

// A controller from control/ (a `flexid design` file) on the rig loop.
class DesignedController final : public RigController {
 public:
  explicit DesignedController(std::shared_ptr<const control::Controller> c)
      : c_(std::move(c)), w_(c_->make_workspace()) {}
  std::string type() const override { return c_->type(); }
  std::string description() const override { return c_->description(); }
  void start(const SensorSample& s) override {
    t0_ = s.time_s;
    c_->reset(measurement(s), *w_);
  }
  double update(const SensorSample& s, double) override { return c_->update(measurement(s), *w_); }
  double reference() const override { return w_->joint_reference_rad; }
  double tip_reference() const override { return w_->reference_m; }
  double path_variable() const override {
    return c_->type().rfind("pf-", 0) == 0 ? w_->gamma : std::numeric_limits<double>::quiet_NaN();
  }

 private:
  control::Measurement measurement(const SensorSample& s) const {
    control::Measurement m;
    m.time_s = s.time_s - t0_;
    m.joint_angle_rad = s.joint_angle_rad;
    m.gauge_curvature_per_m = s.curvature_per_m;
    return m;
  }
  std::shared_ptr<const control::Controller> c_;  // const: update() keeps its state in w_.
  std::unique_ptr<control::Workspace> w_;
  double t0_ = 0.0;
};

}  // namespace

std::unique_ptr<RigController> make_designed_controller(
    std::shared_ptr<const control::Controller> c) {
  if (!c) throw std::invalid_argument("make_designed_controller: no controller");
  return std::make_unique<DesignedController>(std::move(c));
}

std::unique_ptr<RigController> load_controller(const std::string& path, double period_s) {
  const auto doc = datasets::YamlReader::open(path);
  if (!doc.has("type")) {
    throw std::invalid_argument(doc.where("type") + ": missing (expected open-loop or joint-pd)");
  }
  const std::string type = doc.text("type");
  if (type == "open-loop") {
    return std::make_unique<OpenLoopController>(datasets::Excitation::parse(doc.text("input")),
                                                period_s);
  }
  if (type == "joint-pd") {
    const std::string ref = doc.has("reference") ? doc.text("reference") : "zero";
    const double kp = doc.number("kp"), kv = doc.number("kv");  // these name file and key
    const double filter_s = doc.has("rate_filter_s") ? doc.number("rate_filter_s")
                                                     : JointPdController::kDefaultRateFilterS;
    datasets::Excitation reference = datasets::Excitation::parse(ref);
    try {
      return std::make_unique<JointPdController>(
          std::move(reference), rig_joint_loop(kp, kv, period_s, filter_s), period_s);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(path + ": " + e.what());  // the loop names the gain
    }
  }
  // Everything else is a designed controller (`flexid design ...`).
  std::unique_ptr<control::Controller> c =
      control::load_controller(control::YamlRecordReader<datasets::YamlReader>(doc));
  if (std::abs(c->sample_period_s() - period_s) > 1e-12 * period_s) {
    throw std::invalid_argument(
        path + ": controller designed for a " + std::to_string(c->sample_period_s()) +
        " s period, the backend runs at " + std::to_string(period_s) + " s");
  }
  return std::make_unique<DesignedController>(std::move(c));
}

}  // namespace flexid::rig
