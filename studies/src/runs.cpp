// One run of a study: the design, the perturbations, and the closed loop in process
// (control::run_closed_loop) or through the rig loop on a backend.
#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>
#include <thread>

#include "flexid/control/closed_loop.hpp"
#include "flexid/control/controller_design.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/simulator.hpp"
#include "flexid/rig/backend_factory.hpp"
#include "flexid/rig/loop.hpp"
#include "internal.hpp"

namespace flexid::studies::detail {
namespace {

using namespace flexid::rig;

// The disturbance torque of a perturbation at time t from the run's start: windows, the
// periodic step and zero-order-held white noise (seed secs. 3.3, 4.1.3). Call once per tick in
// time order; the noise draws come from the run's generator.
class Disturbance {
 public:
  Disturbance(const Perturbation& p, double ts)
      : p_(p),
        ts_(ts),
        white_std_(p.noise_power > 0 ? std::sqrt(p.noise_power / p.noise_hold_s) : 0.0) {}
  bool any() const { return !p_.windows.empty() || p_.step_torque_n_m != 0.0 || white_std_ > 0.0; }
  double at(double t, std::mt19937_64& rng, std::normal_distribution<double>& gauss) {
    double dist = 0.0;
    for (const auto& w : p_.windows) {
      if (t >= w.start_s && t < w.end_s) dist += w.torque_n_m;
    }
    if (p_.step_torque_n_m != 0.0 && std::fmod(t, p_.step_period_s) < 0.5 * p_.step_period_s) {
      dist += p_.step_torque_n_m;
    }
    if (white_std_ > 0.0) {
      if (t + 0.5 * ts_ >= next_white_s_) {  // zero-order hold of the noise sample
        white_value_ = white_std_ * gauss(rng);
        next_white_s_ += p_.noise_hold_s;
      }
      dist += white_value_;
    }
    return dist;
  }

 private:
  const Perturbation& p_;
  double ts_, white_std_;
  double white_value_ = 0.0, next_white_s_ = 0.0;
};

// A designed controller with a scenario's perturbations, as they can act on a real rig: noise
// on the samples the controller sees, disturbance and noise torques added to its command. Time
// is counted from reset(), like the in-process run. The noise generator and the disturbance's
// state are per run (the workspace); no allocation in update().
class PerturbedController final : public control::Controller {
 public:
  PerturbedController(std::shared_ptr<const control::Controller> inner, const Perturbation& p,
                      const NoiseScales& noise, double ts, std::uint64_t seed)
      : inner_(std::move(inner)), p_(p), noise_(noise), ts_(ts), seed_(seed) {}
  std::string type() const override { return inner_->type(); }
  std::string description() const override { return inner_->description() + ", perturbed"; }
  double sample_period_s() const override { return inner_->sample_period_s(); }
  std::map<std::string, double> gains() const override { return inner_->gains(); }
  std::unique_ptr<control::Workspace> make_workspace() const override {
    return std::make_unique<Ws>(inner_->make_workspace(), p_, ts_, seed_);
  }
  void reset(const control::Measurement& m, control::Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    inner_->reset(m, *ws.inner);
    ws.report_from_inner();
  }
  double update(const control::Measurement& m, control::Workspace& w) const override {
    auto& ws = static_cast<Ws&>(w);
    control::Measurement noisy = m;
    noisy.joint_angle_rad += noise_.joint_rad * ws.gauss(ws.rng);
    for (int g = 0; g < 3; ++g) {
      noisy.gauge_curvature_per_m[g] += noise_.gauge_per_m[g] * ws.gauss(ws.rng);
    }
    const double u = inner_->update(noisy, *ws.inner);
    ws.report_from_inner();
    return u + noise_.torque_n_m * ws.gauss(ws.rng) + ws.disturbance.at(m.time_s, ws.rng, ws.gauss);
  }
  void save(control::RecordWriter& out) const override { inner_->save(out); }

 private:
  struct Ws final : control::Workspace {
    Ws(std::unique_ptr<control::Workspace> w, const Perturbation& p, double ts, std::uint64_t seed)
        : inner(std::move(w)), disturbance(p, ts), rng(seed) {}
    // What the loop logs is the inner controller's.
    void report_from_inner() {
      tip_ref_m = inner->tip_ref_m;
      joint_ref_rad = inner->joint_ref_rad;
      gamma_1 = inner->gamma_1;
      gamma_rate_per_s = inner->gamma_rate_per_s;
      gamma_ref_1 = inner->gamma_ref_1;
      estimated_tip_m = inner->estimated_tip_m;
      ticks = inner->ticks;
    }
    std::unique_ptr<control::Workspace> inner;
    Disturbance disturbance;
    std::mt19937_64 rng;
    std::normal_distribution<double> gauss{0.0, 1.0};
  };
  std::shared_ptr<const control::Controller> inner_;
  const Perturbation& p_;
  NoiseScales noise_;
  double ts_;
  std::uint64_t seed_;
};

}  // namespace

// The design model: the scenario file's model file, else the design preset's physical model.
model::LinearModel design_model(const ScenarioFile& f, double numerator_scale) {
  using model::OutputChannel;
  model::LinearModel m =
      f.design_model
          ? f.design_model->model
          : model::FlexibleLinkModel(model::preset(f.design_preset), 1)
                .state_space({OutputChannel::kTip, OutputChannel::kHub, OutputChannel::kGauge1,
                              OutputChannel::kGauge2, OutputChannel::kGauge3});
  if (numerator_scale != 1.0) {
    const int tip = control::find_output(m, "tip");
    Eigen::MatrixXd c = m.c();
    c.row(tip) *= numerator_scale;  // every tip numerator coefficient scaled: seed eq. 3.21's words
    const auto names = m.output_names;
    m = m.with_output(c, m.d());
    m.output_names = names;
  }
  return m;
}

// The scenario's controller entry as options of the one design dispatch
// (control::design_controller, as `flexid design`).
std::shared_ptr<const control::Controller> design(const ScenarioFile& f,
                                                  const ScenarioController& c,
                                                  const model::LinearModel& plant) {
  if (c.type == "pf-imc" && !f.task.has_path) {
    throw std::invalid_argument("controllers." + c.name +
                                ": type pf-imc needs task.path (the path to follow)");
  }
  control::ControllerDesignOptions o;
  o.pf_imc.path = f.task.path;
  o.pf_imc.q_weight = c.q_weight;
  o.pf_imc.r_weight = c.r_weight;
  o.pf_imc.k1 = c.k1;
  o.pf_imc.k2 = c.k2;
  o.pf_normal.task.tf_s = f.task.tf_s;
  o.pf_normal.task.yf = f.task.yf_m;
  o.pf_normal.chain_pole_rad_s = c.chain_pole_rad_s;
  auto& inv = o.inversion;
  inv.task.tf_s = f.task.tf_s;
  inv.task.yf = f.task.yf_m;
  inv.kp = c.kp;
  inv.kv = c.kv;
  inv.joint_pole_rad_s = c.joint_pole_rad_s;
  if (f.design_model && f.design_model->input == datasets::columns::kJointReference) {
    // A model of the PD joint loop (seed ch. 5): plan the joint reference on it directly, under
    // the gains it was identified with.
    if (c.type != "inversion-joint" || !f.design_model->joint_loop) {
      throw std::invalid_argument(
          "the design model " + f.design_model_file + " is a joint-loop model (input " +
          "joint_ref_rad)" + (c.type == "inversion-joint" ? " without joint_loop gains" : "") +
          ": only type inversion-joint runs on it, under the PD gains recorded in the file");
    }
    const auto& j = *f.design_model->joint_loop;
    inv.model_is_joint_loop = true;
    inv.joint_kp = j.kp_n_m_per_rad;
    inv.joint_kv = j.kv_n_m_s_per_rad;
    inv.rate_filter_s =
        model::velocity_filter_time_constant_s(j.velocity_filter_hz, inv.sample_period_s);
  }
  return control::design_controller(c.type, plant, o).controller;
}

// One closed-loop run on the nonlinear simulator (control::run_closed_loop) with the
// perturbations: noise on what the controller measures and on its command, the disturbance
// torque beside it; the noise draws in that order each tick from the run's generator. Returns
// the per-tick log (control::ClosedLoopColumn layout).
Eigen::MatrixXd simulate(const ScenarioFile& f, const control::Controller& ctrl,
                         const model::PhysicalParams& rig, const Perturbation& p,
                         const NoiseScales& noise, std::uint64_t seed, std::string& status) {
  model::SimulatorOptions so;
  so.elements = f.elements;
  so.sample_period_s = ctrl.sample_period_s();
  so.method = f.integrator;
  model::Simulator sim(rig, so);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  Disturbance disturbance(p, so.sample_period_s);
  control::ClosedLoopOptions co;
  // One row per tick from 0 to the duration inclusive.
  co.duration_s = (std::llround(f.task.duration_s / so.sample_period_s) + 1) * so.sample_period_s;
  co.motion_end_s = f.task.tf_s;
  co.vibration_grace_s = 0.0;
  co.settle_band_m = f.settle_band_m;
  co.measurement_noise = [&](control::Measurement& m) {
    m.joint_angle_rad += noise.joint_rad * gauss(rng);
    for (int g = 0; g < 3; ++g) m.gauge_curvature_per_m[g] += noise.gauge_per_m[g] * gauss(rng);
  };
  co.command_noise = [&](double u) { return u + noise.torque_n_m * gauss(rng); };
  co.disturbance_torque = [&](double t) { return disturbance.at(t, rng, gauss); };
  control::ClosedLoopReport r = control::run_closed_loop(ctrl, sim, co);
  if (!r.fault.empty()) status = "fault: " + r.fault;
  return std::move(r.log);
}

// One run through the rig loop on a backend; returns the same per-tick log as simulate(),
// read back from the run's log file (tip: the simulated truth when the backend reports it,
// else (r + L) theta + the gauges' deflection estimate).
Eigen::MatrixXd run_on_backend(const ScenarioFile& f,
                               const std::shared_ptr<const control::Controller>& ctrl,
                               const model::PhysicalParams& rig, const Perturbation& p,
                               const NoiseScales& noise, std::uint64_t seed,
                               const BackendSpec& spec, const ScenarioRunOptions& o,
                               const std::string& log_path, bool first_run, std::string& status) {
  const double ts = ctrl->sample_period_s();
  if (spec.kind == BackendSpec::Kind::kUdp && !first_run && o.settle_s > 0.0) {
    std::this_thread::sleep_for(std::chrono::duration<double>(o.settle_s));
  }
  BackendOptions bo;
  bo.period_s = ts;
  bo.sim.params = rig;
  bo.sim.simulator.elements = f.elements;
  bo.sim.simulator.method = f.integrator;
  bo.sim.noise_seed = seed;
  bo.udp = o.link;
  const std::unique_ptr<Backend> backend = make_backend(spec, bo);
  const PerturbedController c(ctrl, p, noise, ts, seed);
  LoopOptions lo;
  lo.duration_s = f.task.duration_s;
  lo.limits = o.limits;
  lo.realtime = o.realtime && (spec.kind == BackendSpec::Kind::kUdp || spec.realtime);
  lo.log_path = log_path;
  lo.overwrite = o.overwrite_logs || o.log_dir.empty();
  // The platform is measured once per campaign, not once per run.
  lo.platform_check_s = first_run ? LoopOptions{}.platform_check_s : 0.0;
  lo.metadata.has_params = true;
  lo.metadata.params = rig;
  lo.metadata.extra["scenario_file"] = f.name;
  lo.metadata.extra["scenario_seed"] = std::to_string(seed);
  lo.stop_request = o.stop_request;
  const RunReport r = run_loop(*backend, c, lo);
  if (!r.clean) status = "fault: " + r.stop_reason;
  if (r.clean && o.stop_request && o.stop_request->load()) status = "interrupted";
  if (r.rows_logged == 0) return Eigen::MatrixXd::Zero(0, 7);  // e.g. a fault latched in the device
  datasets::LogReadOptions ro;
  ro.allow_missing_samples = true;  // udp: superseded or lost sensor packets
  const datasets::Dataset d = datasets::read_log(log_path, ro);
  // The loop logs its stop ramp after the task's duration too; the metrics cover the task.
  const Eigen::VectorXd t_all = d.column(datasets::columns::kTime);
  Eigen::Index n = 0;
  while (n < t_all.size() && t_all(n) - t_all(0) <= f.task.duration_s + 1e-9) ++n;
  Eigen::MatrixXd log = Eigen::MatrixXd::Zero(n, 7);
  if (n == 0) return log;
  namespace col = datasets::columns;
  auto column = [&](std::string_view name) -> Eigen::VectorXd { return d.column(name).head(n); };
  const Eigen::VectorXd theta = column(col::kJointAngle);
  const Eigen::VectorXd deflection = column("ctrl_tip_deflection_m");
  log.col(0) = t_all.head(n).array() - t_all(0);
  // The task is a motion from where the run starts: on a device that keeps its state between
  // runs (the emulator, a real arm) the encoder is zeroed by calibration, and the simulated
  // tip truth is made relative to the start the same way.
  log.col(1) = d.has(col::kTip)
                   ? Eigen::VectorXd(column(col::kTip).array() - d.column(col::kTip)(0))
                   : Eigen::VectorXd((rig.hub_radius_m + rig.beam_length_m) * theta + deflection);
  if (d.has(col::kTipReference)) log.col(2) = column(col::kTipReference);
  log.col(3) = column(col::kTorque);
  log.col(4) = deflection;
  log.col(5) = theta;
  if (d.has("ctrl_gamma_1")) log.col(6) = column("ctrl_gamma_1");
  return log;
}

}  // namespace flexid::studies::detail
