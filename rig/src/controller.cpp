#include "flexid/rig/controller.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "flexid/control/controller.hpp"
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

JointPdController::JointPdController(datasets::Excitation reference, double kp, double kv,
                                     double period_s, double filter_s)
    : r_(std::move(reference)), kp_(kp), kv_(kv), period_s_(period_s), filter_s_(filter_s) {
  if (!(kp >= 0.0) || !(kv >= 0.0) || !(filter_s >= 0.0)) {
    throw std::invalid_argument("joint-pd: kp, kv and filter time must be >= 0");
  }
}

std::string JointPdController::description() const {
  std::ostringstream s;
  s << "joint PD kp=" << kp_ << " N m/rad, kv=" << kv_ << " N m s/rad, reference " << r_.spec();
  return s.str();
}

void JointPdController::start(const SensorSample& s) {
  theta0_ = s.joint_angle_rad;
  last_theta_ = s.joint_angle_rad;
  rate_ = 0.0;
  reference_ = theta0_;
}

double JointPdController::update(const SensorSample& s, double t_s) {
  const double raw_rate = (s.joint_angle_rad - last_theta_) / period_s_;
  last_theta_ = s.joint_angle_rad;
  const double a = filter_s_ > 0.0 ? period_s_ / (filter_s_ + period_s_) : 1.0;
  rate_ += a * (raw_rate - rate_);
  reference_ = theta0_ + r_.value(t_s);
  return kp_ * (reference_ - s.joint_angle_rad) - kv_ * rate_;
}

std::unique_ptr<RigController> make_excitation_controller(const std::string& spec,
                                                          double period_s) {
  datasets::Excitation e = datasets::Excitation::parse(spec);
  if (e.target() == datasets::ExcitationTarget::kJointReference) {
    const auto g = e.joint_pd();
    return std::make_unique<JointPdController>(e, g.kp_n_m_per_rad, g.kv_n_m_s_per_rad, period_s);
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
    return std::make_unique<JointPdController>(datasets::Excitation::parse(ref),
                                               doc.number("kp"), doc.number("kv"), period_s,
                                               doc.has("rate_filter_s") ? doc.number("rate_filter_s")
                                                                        : 0.002);
  }
  // Everything else is a designed controller (`flexid design ...`).
  std::unique_ptr<control::Controller> c =
      control::load_controller(control::YamlRecordReader<datasets::YamlReader>(doc));
  if (std::abs(c->sample_period_s() - period_s) > 1e-12 * period_s) {
    throw std::invalid_argument(path + ": controller designed for a " +
                                std::to_string(c->sample_period_s()) + " s period, the backend runs at " +
                                std::to_string(period_s) + " s");
  }
  return std::make_unique<DesignedController>(std::move(c));
}

}  // namespace flexid::rig
