#include "flexid/rig/scenario.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "flexid/control/closed_loop.hpp"
#include "flexid/control/controller.hpp"
#include "flexid/control/controller_design.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/params.hpp"
#include "flexid/model/simulator.hpp"
#include "flexid/rig/backend.hpp"
#include "flexid/rig/backend_factory.hpp"
#include "flexid/rig/controller.hpp"
#include "flexid/rig/loop.hpp"
#include "flexid/rig/sim_backend.hpp"
#include "flexid/rig/udp_backend.hpp"

namespace flexid::rig {
namespace {

// Runs per scenario: 1e9 was accepted (2e9 runs, "forever"); 1e5 is hours of campaign already.
constexpr int kMaxRepetitions = 100000;

using datasets::YamlReader;

// Scalar PhysicalParams members a parameter spread may perturb.
const std::vector<std::pair<std::string, double model::PhysicalParams::*>>& spread_members() {
  using P = model::PhysicalParams;
  static const std::vector<std::pair<std::string, double P::*>> m = {
      {"beam_length_m", &P::beam_length_m},
      {"beam_width_m", &P::beam_width_m},
      {"beam_height_m", &P::beam_height_m},
      {"beam_density_kg_m3", &P::beam_density_kg_m3},
      {"youngs_modulus_pa", &P::youngs_modulus_pa},
      {"hub_radius_m", &P::hub_radius_m},
      {"hub_inertia_kg_m2", &P::hub_inertia_kg_m2},
      {"tip_mass_kg", &P::tip_mass_kg},
      {"joint_viscous_friction_n_m_s_per_rad", &P::joint_viscous_friction_n_m_s_per_rad},
      {"joint_coulomb_friction_n_m", &P::joint_coulomb_friction_n_m},
  };
  return m;
}

void require_known_keys(const YamlReader& in, const std::vector<std::string>& known) {
  for (const auto& k : in.keys()) {
    if (std::find(known.begin(), known.end(), k) != known.end()) continue;
    const std::string near = datasets::closest_key(k, known);
    throw std::invalid_argument(in.where(k) + ": unknown key" +
                                (near.empty() ? "" : " (did you mean '" + near + "'?)"));
  }
}

void require_keys(const YamlReader& in, const std::vector<std::string>& required) {
  for (const auto& k : required) {
    if (!in.has(k)) throw std::invalid_argument(in.where(k) + ": missing (required)");
  }
}

double positive(const YamlReader& in, const std::string& key) {
  const double v = in.number(key);
  if (!(v > 0.0) || !std::isfinite(v)) {
    throw std::invalid_argument(in.where(key) + ": must be a positive duration/number, got " +
                                std::to_string(v));
  }
  return v;
}
double non_negative(const YamlReader& in, const std::string& key) {
  const double v = in.number(key);
  if (!(v >= 0.0) || !std::isfinite(v)) {
    throw std::invalid_argument(in.where(key) + ": must be >= 0, got " + std::to_string(v));
  }
  return v;
}
double finite(const YamlReader& in, const std::string& key) {
  const double v = in.number(key);
  if (!std::isfinite(v)) throw std::invalid_argument(in.where(key) + ": must be finite");
  return v;
}

ScenarioController parse_controller(const YamlReader& in, const std::string& name) {
  require_known_keys(in, {"type", "kp", "kv", "joint_pole_rad_s", "q_weight", "r_weight", "k1",
                          "k2", "chain_pole_rad_s"});
  require_keys(in, {"type"});
  ScenarioController c;
  c.name = name;
  c.type = in.text("type");
  const auto& types = scenario_controller_types();
  if (std::find(types.begin(), types.end(), c.type) == types.end()) {
    std::string list;
    for (const auto& t : types) list += (list.empty() ? "" : ", ") + t;
    throw std::invalid_argument(in.where("type") + ": unknown controller type '" + c.type +
                                "' (known: " + list + ")");
  }
  if (in.has("kp")) c.kp = non_negative(in, "kp");
  if (in.has("kv")) c.kv = non_negative(in, "kv");
  if (in.has("joint_pole_rad_s")) {
    c.joint_pole_rad_s = finite(in, "joint_pole_rad_s");
    if (c.joint_pole_rad_s >= 0) {
      throw std::invalid_argument(in.where("joint_pole_rad_s") + ": must be < 0 (stable pole)");
    }
  }
  if (in.has("q_weight")) c.q_weight = positive(in, "q_weight");
  if (in.has("r_weight")) c.r_weight = positive(in, "r_weight");
  if (in.has("k1")) c.k1 = positive(in, "k1");
  if (in.has("k2")) c.k2 = positive(in, "k2");
  if (in.has("chain_pole_rad_s")) {
    c.chain_pole_rad_s = finite(in, "chain_pole_rad_s");
    if (c.chain_pole_rad_s >= 0) {
      throw std::invalid_argument(in.where("chain_pole_rad_s") + ": must be < 0 (stable pole)");
    }
  }
  return c;
}

DisturbanceWindow parse_window(const YamlReader& in) {
  require_known_keys(in, {"start_s", "end_s", "torque_Nm"});
  require_keys(in, {"start_s", "end_s", "torque_Nm"});
  DisturbanceWindow w{non_negative(in, "start_s"), non_negative(in, "end_s"),
                      finite(in, "torque_Nm")};
  if (!(w.end_s > w.start_s)) {
    throw std::invalid_argument(in.where("end_s") + ": must be after start_s (" +
                                std::to_string(w.start_s) + " s)");
  }
  return w;
}

Scenario parse_scenario(const YamlReader& in, const std::string& name) {
  require_known_keys(in, {"disturbance", "disturbance_windows", "step_torque", "white_noise_torque",
                          "measurement_noise", "model_error", "repetitions"});
  Scenario s;
  s.name = name;
  Perturbation& p = s.perturbation;
  if (in.has("disturbance")) p.windows.push_back(parse_window(in.child("disturbance")));
  if (in.has("disturbance_windows")) {
    const YamlReader w = in.child("disturbance_windows");
    for (const auto& k : w.keys()) p.windows.push_back(parse_window(w.child(k)));
  }
  if (in.has("step_torque")) {
    const YamlReader st = in.child("step_torque");
    require_known_keys(st, {"amplitude_Nm", "period_s"});
    require_keys(st, {"amplitude_Nm", "period_s"});
    p.step_torque_n_m = finite(st, "amplitude_Nm");
    p.step_period_s = positive(st, "period_s");
  }
  if (in.has("white_noise_torque")) {
    const YamlReader wn = in.child("white_noise_torque");
    require_known_keys(wn, {"power", "hold_s"});
    require_keys(wn, {"power"});
    p.noise_power = non_negative(wn, "power");
    if (wn.has("hold_s")) p.noise_hold_s = positive(wn, "hold_s");
  }
  if (in.has("measurement_noise")) {
    const YamlReader mn = in.child("measurement_noise");
    require_known_keys(mn, {"fraction"});
    require_keys(mn, {"fraction"});
    p.measurement_noise_fraction = non_negative(mn, "fraction");
  }
  if (in.has("model_error")) {
    const YamlReader me = in.child("model_error");
    require_known_keys(me, {"numerator_scale", "parameter_spread"});
    if (me.has("numerator_scale")) p.numerator_scale = positive(me, "numerator_scale");
    if (me.has("parameter_spread")) {
      const YamlReader ps = me.child("parameter_spread");
      std::vector<std::string> known;
      for (const auto& m : spread_members()) known.push_back(m.first);
      require_known_keys(ps, known);
      for (const auto& k : ps.keys()) p.parameter_spread[k] = non_negative(ps, k);
    }
  }
  if (in.has("repetitions")) {
    s.repetitions = in.integer("repetitions");
    if (s.repetitions < 1 || s.repetitions > kMaxRepetitions) {
      throw std::invalid_argument(in.where("repetitions") + ": must be in [1, " +
                                  std::to_string(kMaxRepetitions) + "], got " +
                                  std::to_string(s.repetitions));
    }
  }
  return s;
}

control::PathSpec parse_path(const YamlReader& in) {
  require_known_keys(in, {"kind", "yf", "wd", "speed", "a1", "a2", "ms"});
  require_keys(in, {"kind", "yf"});
  control::PathSpec p;
  const std::string kind = in.text("kind");
  if (kind == "smooth_step") {
    p.kind = control::PathKind::kSmoothStep;
  } else if (kind == "arc") {
    p.kind = control::PathKind::kArc;
  } else {
    throw std::invalid_argument(in.where("kind") +
                                ": expected smooth_step (seed eq. 4.21) or arc "
                                "(seed eq. 4.22), got '" +
                                kind + "'");
  }
  p.yf = finite(in, "yf");
  if (in.has("wd")) p.wd = positive(in, "wd");
  if (in.has("speed")) p.speed = positive(in, "speed");
  if (in.has("a1")) p.a1 = positive(in, "a1");
  if (in.has("a2")) p.a2 = positive(in, "a2");
  if (in.has("ms")) p.ms = positive(in, "ms");
  return p;
}

// splitmix64: independent, well-mixed seeds from (file seed, controller, scenario, repetition).
std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
std::uint64_t run_seed(std::uint64_t seed, std::size_t c, std::size_t s, int r) {
  return mix(mix(mix(mix(seed) ^ c) ^ (s + 0x1000)) ^ static_cast<std::uint64_t>(r + 0x100000));
}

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
  o.pf_normal.task.yf = f.task.tip_final_m;
  o.pf_normal.chain_pole_rad_s = c.chain_pole_rad_s;
  auto& inv = o.inversion;
  inv.task.tf_s = f.task.tf_s;
  inv.task.yf = f.task.tip_final_m;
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

struct NoiseScales {
  double joint_rad = 0, torque_n_m = 0;
  std::array<double, 3> gauge_per_m{};
};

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
  const RunReport r = run_loop(*backend, c, lo);
  if (!r.clean) status = "fault: " + r.stop_reason;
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

}  // namespace

const std::vector<std::string>& scenario_controller_types() { return control::controller_kinds(); }

ScenarioFile parse_scenario_file(const YamlReader& doc) {
  require_known_keys(doc, {"name", "plant", "design", "task", "controllers", "scenarios", "limits",
                           "monte_carlo", "settle_band_m"});
  require_keys(doc, {"task", "controllers", "scenarios"});
  ScenarioFile f;
  f.name = doc.has("name") ? doc.text("name") : doc.file();
  if (doc.has("plant")) {
    const YamlReader p = doc.child("plant");
    require_known_keys(p, {"preset", "elements", "integrator"});
    if (p.has("preset")) f.plant_preset = p.text("preset");
    if (p.has("elements")) f.elements = p.integer("elements");
    if (p.has("integrator")) {
      try {
        f.integrator = model::parse_integrator(p.text("integrator"));
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(p.where("integrator") + ": " + e.what());
      }
    }
    try {
      model::preset(f.plant_preset);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(p.where("preset") + ": " + e.what());
    }
    if (f.elements < 1 || f.elements > model::kMaxElements) {
      throw std::invalid_argument(p.where("elements") + ": must be in 1.." +
                                  std::to_string(model::kMaxElements));
    }
  }
  if (doc.has("design")) {
    const YamlReader d = doc.child("design");
    require_known_keys(d, {"preset", "model", "elements", "modes"});
    if (d.has("preset") && d.has("model")) {
      throw std::invalid_argument(d.where("model") +
                                  ": give design.preset or design.model, not both");
    }
    if (d.has("preset")) f.design_preset = d.text("preset");
    if (d.has("model")) {
      // Relative to the scenario file, so a study folder can be moved as a whole.
      std::filesystem::path mp = d.text("model");
      if (mp.is_relative()) mp = std::filesystem::path(doc.file()).parent_path() / mp;
      f.design_model_file = mp.string();
      // A physical model file may be designed at other elements, on its lowest modes.
      // Scenario designs run at the controllers' default period (1 ms).
      ident::DesignConversionOptions co =
          ident::sampled_design_conversion(control::InversionDesignOptions{}.sample_period_s);
      if (d.has("elements")) {
        co.elements = d.integer("elements");
        if (co.elements < 1 || co.elements > model::kMaxElements) {
          throw std::invalid_argument(d.where("elements") + ": must be in 1.." +
                                      std::to_string(model::kMaxElements));
        }
      }
      if (d.has("modes")) {
        co.flexible_modes = d.integer("modes");
        if (co.flexible_modes < 0) throw std::invalid_argument(d.where("modes") + ": must be >= 0");
      }
      try {
        const datasets::ModelFile file = datasets::load_model_file(f.design_model_file);
        if ((d.has("elements") || d.has("modes")) && file.kind != datasets::ModelKind::kPhysical) {
          throw std::invalid_argument(
              "design.elements and design.modes apply to physical models, "
              "this is a " +
              datasets::to_string(file.kind) + " model");
        }
        f.design_model = ident::design_model(file, co, f.design_model_file);
      } catch (const std::exception& e) {
        throw std::invalid_argument(d.where("model") + ": " + e.what());
      }
    }
    try {
      model::preset(f.design_preset);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(d.where("preset") + ": " + e.what());
    }
  }
  const YamlReader task = doc.child("task");
  require_known_keys(task, {"tip_final_m", "tf_s", "duration_s", "path"});
  require_keys(task, {"tip_final_m", "tf_s", "duration_s"});
  f.task.tip_final_m = finite(task, "tip_final_m");
  f.task.tf_s = positive(task, "tf_s");
  f.task.duration_s = positive(task, "duration_s");
  // Documented bounds (docs/scenarios.md): an hour per run, and a tip position the plant's
  // arm can reach (half a turn of hub radius + beam), as `flexid design --yf` checks.
  for (const auto& [key, v] : {std::pair<const char*, double>{"tf_s", f.task.tf_s},
                               std::pair<const char*, double>{"duration_s", f.task.duration_s}}) {
    if (v > 3600.0) {
      throw std::invalid_argument(task.where(key) + ": must be at most 3600 s per run, got " +
                                  std::to_string(v));
    }
  }
  {
    const double reach = model::preset(f.plant_preset).tip_reach_m();
    if (std::abs(f.task.tip_final_m) > reach) {
      throw std::invalid_argument(
          task.where("tip_final_m") + ": " + std::to_string(f.task.tip_final_m) +
          " m is beyond the arm's reach: |tip_final_m| <= " + std::to_string(reach) +
          " m (half a turn of the plant's arm)");
    }
  }
  if (task.has("path")) {
    f.task.has_path = true;
    f.task.path = parse_path(task.child("path"));
  }
  const YamlReader cs = doc.child("controllers");
  for (const auto& k : cs.keys()) f.controllers.push_back(parse_controller(cs.child(k), k));
  if (f.controllers.empty()) throw std::invalid_argument(doc.where("controllers") + ": empty");
  for (const auto& c : f.controllers) {
    if (c.type == "pf-imc" && !f.task.has_path) {
      throw std::invalid_argument(cs.where(c.name) + ": type pf-imc needs task.path");
    }
  }
  const YamlReader ss = doc.child("scenarios");
  for (const auto& k : ss.keys()) f.scenarios.push_back(parse_scenario(ss.child(k), k));
  if (f.scenarios.empty()) throw std::invalid_argument(doc.where("scenarios") + ": empty");
  for (const auto& s : f.scenarios) {
    for (const auto& w : s.perturbation.windows) {
      if (w.start_s >= f.task.duration_s) {
        throw std::invalid_argument(ss.where(s.name) + ": disturbance starts at " +
                                    std::to_string(w.start_s) + " s, after task.duration_s");
      }
    }
  }
  if (doc.has("limits")) {
    const YamlReader l = doc.child("limits");
    require_known_keys(l, {"rms_error_m", "peak_error_m", "residual_vibration_m", "peak_torque_Nm",
                           "settling_time_s"});
    if (l.has("rms_error_m")) f.limits.rms_error_m = positive(l, "rms_error_m");
    if (l.has("peak_error_m")) f.limits.peak_error_m = positive(l, "peak_error_m");
    if (l.has("residual_vibration_m")) {
      f.limits.residual_vibration_m = positive(l, "residual_vibration_m");
    }
    if (l.has("peak_torque_Nm")) f.limits.peak_torque_n_m = positive(l, "peak_torque_Nm");
    if (l.has("settling_time_s")) f.limits.settling_time_s = positive(l, "settling_time_s");
  }
  if (doc.has("monte_carlo")) {
    const YamlReader mc = doc.child("monte_carlo");
    require_known_keys(mc, {"seed", "repetitions"});
    if (mc.has("seed")) {
      const int s = mc.integer("seed");
      if (s < 0) throw std::invalid_argument(mc.where("seed") + ": must be >= 0");
      f.seed = static_cast<std::uint64_t>(s);
    }
    if (mc.has("repetitions")) {
      const int r = mc.integer("repetitions");
      if (r < 1 || r > kMaxRepetitions) {
        throw std::invalid_argument(mc.where("repetitions") + ": must be in [1, " +
                                    std::to_string(kMaxRepetitions) + "], got " +
                                    std::to_string(r));
      }
      for (auto& s : f.scenarios) {
        if (!ss.child(s.name).has("repetitions")) s.repetitions = r;
      }
    }
  }
  if (doc.has("settle_band_m")) f.settle_band_m = positive(doc, "settle_band_m");
  return f;
}

ScenarioFile load_scenario_file(const std::string& path) {
  return parse_scenario_file(YamlReader::open(path));
}

std::vector<ScenarioResult> run_scenarios(const ScenarioFile& file, const ScenarioRunOptions& o) {
  ScenarioFile with_integrator;
  if (o.integrator && *o.integrator != file.integrator) {
    with_integrator = file;
    with_integrator.integrator = *o.integrator;
  }
  const ScenarioFile& f = o.integrator && *o.integrator != file.integrator ? with_integrator : file;
  struct Job {
    std::size_t c, s;
    int r;
  };
  std::vector<Job> jobs;
  for (std::size_t c = 0; c < f.controllers.size(); ++c) {
    for (std::size_t s = 0; s < f.scenarios.size(); ++s) {
      for (int r = 0; r < f.scenarios[s].repetitions; ++r) jobs.push_back({c, s, r});
    }
  }
  const model::PhysicalParams plant_params = model::preset(f.plant_preset);
  // Backend runs: everything that cannot work is said before the first run.
  const bool on_backend = !o.backend.empty();
  BackendSpec spec;
  std::filesystem::path log_dir;
  bool remove_log_dir = false;
  if (on_backend) {
    spec = parse_backend_spec(o.backend);
    if (spec.kind == BackendSpec::Kind::kReplay) {
      throw std::invalid_argument(
          "backend " + o.backend +
          ": scenarios need a rig to act on (sim, sim:fast or "
          "udp://HOST:PORT), a replayed log cannot respond to a controller");
    }
    if (spec.kind == BackendSpec::Kind::kUdp) {
      for (const auto& sc : f.scenarios) {
        if (!sc.perturbation.parameter_spread.empty()) {
          throw std::invalid_argument("scenarios." + sc.name + ".parameter_spread: needs the " +
                                      "simulated rig (backend sim or sim:fast), not " + o.backend);
        }
      }
    }
    if (o.log_dir.empty()) {
      log_dir = std::filesystem::temp_directory_path() /
                ("flexid-scenarios-" + std::to_string(::getpid()) + "-" +
                 std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
      remove_log_dir = true;
    } else {
      log_dir = o.log_dir;
    }
    std::filesystem::create_directories(log_dir);
  }
  // Nominal designs first (also checks that every controller can be designed before running).
  std::vector<std::shared_ptr<const control::Controller>> nominal(f.controllers.size());
  const model::LinearModel nominal_model = design_model(f, 1.0);
  for (std::size_t c = 0; c < f.controllers.size(); ++c) {
    try {
      nominal[c] = design(f, f.controllers[c], nominal_model);
    } catch (const std::exception& e) {
      throw std::invalid_argument("controllers." + f.controllers[c].name +
                                  ": cannot design: " + e.what());
    }
  }
  std::vector<ScenarioResult> results(jobs.size());
  std::atomic<std::size_t> next{0};
  std::vector<std::string> errors(jobs.size());
  auto worker = [&] {
    for (std::size_t i; (i = next.fetch_add(1)) < jobs.size();) {
      const Job& j = jobs[i];
      const Scenario& sc = f.scenarios[j.s];
      const Perturbation& p = sc.perturbation;
      ScenarioResult& res = results[i];
      res.controller = f.controllers[j.c].name;
      res.scenario = sc.name;
      res.repetition = j.r;
      res.seed = run_seed(f.seed, j.c, j.s, j.r);
      try {
        std::shared_ptr<const control::Controller> ctrl = nominal[j.c];
        if (p.numerator_scale != 1.0) {
          ctrl = design(f, f.controllers[j.c], design_model(f, p.numerator_scale));
        }
        model::PhysicalParams rig = plant_params;
        std::mt19937_64 prng(mix(res.seed ^ 0x5eed));
        std::normal_distribution<double> gauss(0.0, 1.0);
        for (const auto& [name, rel] : p.parameter_spread) {  // std::map: fixed order
          for (const auto& [member_name, member] : spread_members()) {
            if (member_name == name) rig.*member *= std::max(0.05, 1.0 + rel * gauss(prng));
          }
        }
        NoiseScales noise;
        if (p.measurement_noise_fraction > 0.0) {
          // "1 % of the maximum" of each signal: the maxima of the unperturbed run.
          std::string nominal_status;
          Perturbation clean;
          const Eigen::MatrixXd ref_log =
              simulate(f, *ctrl, plant_params, clean, {}, res.seed, nominal_status);
          const double frac = p.measurement_noise_fraction;
          noise.joint_rad = frac * ref_log.col(5).cwiseAbs().maxCoeff();
          noise.torque_n_m = frac * ref_log.col(3).cwiseAbs().maxCoeff();
          // Gauges: curvature scales with the deflection; the simulator gives it directly.
          const double peak_deflection = ref_log.col(4).cwiseAbs().maxCoeff();
          const double l = plant_params.beam_length_m;
          for (int g = 0; g < 3; ++g) {
            // Static-shape estimate: nu'' ~ 3 nu(L) (L - s) / L^3 for a tip-loaded cantilever.
            const double s = g < static_cast<int>(plant_params.gauge_positions_m.size())
                                 ? plant_params.gauge_positions_m[g]
                                 : 0.0;
            noise.gauge_per_m[g] = frac * 3.0 * peak_deflection * (l - s) / (l * l * l);
          }
        }
        const Eigen::MatrixXd log =
            on_backend ? run_on_backend(f, ctrl, rig, p, noise, res.seed, spec, o,
                                        (log_dir / (res.controller + "-" + res.scenario + "-" +
                                                    std::to_string(res.repetition) + ".csv"))
                                            .string(),
                                        i == 0, res.status)
                       : simulate(f, *ctrl, rig, p, noise, res.seed, res.status);
        // The one metrics definition (control/closed_loop.hpp), residual vibration after tf.
        control::ClosedLoopMetricsOptions mo;
        mo.sample_period_s = ctrl->sample_period_s();
        mo.motion_end_s = f.task.tf_s;
        mo.settle_band_m = f.settle_band_m;
        const control::ClosedLoopMetrics m = control::closed_loop_metrics(log, mo);
        res.rms_error_m = m.rms_error_m;
        res.peak_error_m = m.peak_error_m;
        res.residual_vibration_m = m.residual_vibration_m;
        res.peak_torque_n_m = m.peak_torque_n_m;
        res.settling_time_s = m.settling_time_s;
        std::vector<std::string> failed;
        if (res.status != "ok") failed.push_back("fault");
        if (!(res.rms_error_m <= f.limits.rms_error_m)) failed.push_back("rms_error_m");
        if (!(res.peak_error_m <= f.limits.peak_error_m)) failed.push_back("peak_error_m");
        if (!(res.residual_vibration_m <= f.limits.residual_vibration_m)) {
          failed.push_back("residual_vibration_m");
        }
        if (!(res.peak_torque_n_m <= f.limits.peak_torque_n_m)) failed.push_back("peak_torque_Nm");
        if (!(res.settling_time_s <= f.limits.settling_time_s)) failed.push_back("settling_time_s");
        res.pass = failed.empty();
        for (const auto& s : failed) res.failed += (res.failed.empty() ? "" : ";") + s;
        if (o.keep_logs) res.log = log;
      } catch (const std::exception& e) {
        errors[i] = res.controller + " x " + res.scenario + ": " + e.what();
      }
    }
  };
  // One device serves one session: udp runs go one at a time.
  const int max_jobs = on_backend && spec.kind == BackendSpec::Kind::kUdp ? 1 : o.jobs;
  const int threads = std::max(1, std::min<int>(max_jobs, static_cast<int>(jobs.size())));
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (remove_log_dir) {
    std::error_code ignored;
    std::filesystem::remove_all(log_dir, ignored);
  }
  for (const auto& e : errors) {
    if (!e.empty()) throw std::invalid_argument(e);
  }
  return results;
}

std::string scenario_summary_csv(const std::vector<ScenarioResult>& results) {
  std::ostringstream os;
  os.precision(9);
  os << "controller,scenario,repetition,seed,rms_error_m,peak_error_m,residual_vibration_m,"
        "peak_torque_Nm,settling_time_s,pass,failed,status\n";
  for (const auto& r : results) {
    std::string status = r.status;
    std::replace(status.begin(), status.end(), ',', ';');
    std::replace(status.begin(), status.end(), '\n', ' ');
    os << r.controller << ',' << r.scenario << ',' << r.repetition << ',' << r.seed << ','
       << r.rms_error_m << ',' << r.peak_error_m << ',' << r.residual_vibration_m << ','
       << r.peak_torque_n_m << ',' << r.settling_time_s << ',' << (r.pass ? "pass" : "fail") << ','
       << r.failed << ',' << status << '\n';
  }
  return os.str();
}

}  // namespace flexid::rig
