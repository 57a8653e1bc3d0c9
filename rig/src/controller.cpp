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

namespace {

struct OpenLoopWorkspace final : control::Workspace {
  double delay_s = 0.0;
};
struct JointPdWorkspace final : control::Workspace {
  model::JointPdState state;
  double theta0_rad = 0.0;
};

}  // namespace

std::unique_ptr<control::Workspace> OpenLoopController::make_workspace() const {
  return std::make_unique<OpenLoopWorkspace>();
}

void OpenLoopController::reset(const control::Measurement&, control::Workspace& w) const {
  auto& ws = static_cast<OpenLoopWorkspace&>(w);
  ws.delay_s = std::abs(e_.value(0.0)) > 0.0 ? period_s_ : 0.0;
  ws.ticks = 0;
}

double OpenLoopController::update(const control::Measurement& m, control::Workspace& w) const {
  auto& ws = static_cast<OpenLoopWorkspace&>(w);
  ++ws.ticks;
  return m.time_s < ws.delay_s ? 0.0 : e_.value(m.time_s - ws.delay_s);
}

void OpenLoopController::save(control::RecordWriter& out) const {
  out.text("type", type());
  out.number("sample_period_s", period_s_);
  out.text("input", e_.spec());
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

std::unique_ptr<control::Workspace> JointPdController::make_workspace() const {
  return std::make_unique<JointPdWorkspace>();
}

void JointPdController::reset(const control::Measurement& m, control::Workspace& w) const {
  auto& ws = static_cast<JointPdWorkspace&>(w);
  ws.theta0_rad = m.joint_angle_rad;
  loop_.reset(ws.state, m.joint_angle_rad);
  ws.joint_ref_rad = ws.theta0_rad;
  ws.ticks = 0;
}

double JointPdController::update(const control::Measurement& m, control::Workspace& w) const {
  auto& ws = static_cast<JointPdWorkspace&>(w);
  ++ws.ticks;
  ws.joint_ref_rad = ws.theta0_rad + r_.value(m.time_s);
  return loop_.update(ws.state, m.joint_angle_rad, ws.joint_ref_rad);
}

void JointPdController::save(control::RecordWriter& out) const {
  out.text("type", type());
  out.number("sample_period_s", loop_.sample_period_s());
  out.number("kp", loop_.gains().kp_n_m_per_rad);
  out.number("kv", loop_.gains().kv_n_m_s_per_rad);
  out.number("rate_filter_s", model::velocity_filter_time_constant_s(
                                  loop_.gains().velocity_filter_hz, loop_.sample_period_s()));
  out.text("reference", r_.spec());
}

namespace {

// The rig's joint loop: the given gains with the rig's velocity filter (time constant
// rate_filter_s, JointPdController::kDefaultRateFilterS unless a file says otherwise).
model::JointPdGains rig_joint_loop(double kp, double kv, double period_s, double rate_filter_s) {
  return {kp, kv, model::velocity_filter_hz_for_time_constant(rate_filter_s, period_s)};
}

}  // namespace

std::unique_ptr<control::Controller> make_excitation_controller(const std::string& spec,
                                                                double period_s) {
  return make_excitation_controller(datasets::Excitation::parse(spec), period_s);
}

std::unique_ptr<control::Controller> make_excitation_controller(const datasets::Excitation& e,
                                                                double period_s) {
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

std::unique_ptr<control::Controller> load_controller(const std::string& path, double period_s) {
  const auto doc = datasets::YamlReader::open(path);
  if (!doc.has("type")) {
    throw std::invalid_argument(doc.where("type") + ": missing (expected open-loop or joint-pd)");
  }
  const std::string type = doc.text("type");
  if ((type == "open-loop" || type == "joint-pd") && doc.has("sample_period_s")) {
    const double file_ts = doc.number("sample_period_s");
    if (std::abs(file_ts - period_s) > 1e-12 * period_s) {
      throw std::invalid_argument(doc.where("sample_period_s") + ": " + std::to_string(file_ts) +
                                  " s, but the backend runs at " + std::to_string(period_s) + " s");
    }
  }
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
  return c;
}

}  // namespace flexid::rig
