// flexid design: design a controller from a model and write everything the rig needs to run it
// (see control/designs.hpp); --simulate runs it at once on the nonlinear simulated rig.
#include <cstdio>
#include <iostream>
#include <memory>

#include "command.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::cli {
namespace {

struct DesignArgs {
  std::string kind;
  std::string model_file, preset, task_file, out, sim_preset = "ist-rig";
  int elements = 1;
  double ts = 1e-3;
  double yf = NAN, tf = NAN, y0 = 0.0;
  // inversion
  double kp = 4.0, kv = 0.03, pole = -50.0;
  bool joint_input = false, seed_constraints = false;
  // pf-imc
  std::string path = "smooth-step";
  double wd = 20, speed = 1.0, a1 = 0.1, a2 = 0.1, ms = 0.1, q = 100, r = 1e-3, k1 = 5, k2 = 5;
  double max_speed = 5.0;
  // pf-normal
  double chain_pole = -120.0, zd_decay = 1.0, leader_pole = -20.0, leader_horizon = 0.1,
         leader_weight = 1.0, min_speed = 0.25, max_path_speed = 2.0;
  bool simulate = false, force = false;
  double duration = 0.0;
};

model::LinearModel design_model(const DesignArgs& a, model::PhysicalParams* params) {
  using model::OutputChannel;
  const std::vector<OutputChannel> outs = {OutputChannel::kTip, OutputChannel::kHub,
                                           OutputChannel::kGauge1, OutputChannel::kGauge2,
                                           OutputChannel::kGauge3};
  if (!a.preset.empty() && !a.model_file.empty()) throw UsageError("give --model or --preset, not both");
  if (!a.preset.empty()) {
    *params = model::preset(a.preset);
    return model::FlexibleLinkModel(*params, a.elements).state_space(outs);
  }
  if (a.model_file.empty()) throw UsageError("--model FILE or --preset NAME is required");
  const datasets::YamlReader doc = datasets::YamlReader::open(a.model_file);
  if (doc.has("A")) {
    *params = model::preset(a.sim_preset);
    return datasets::read_linear_model(doc);
  }
  *params = datasets::load_params(a.model_file);
  return model::FlexibleLinkModel(*params, a.elements).state_space(outs);
}

void read_task(DesignArgs& a) {
  if (a.task_file.empty()) return;
  const datasets::YamlReader t = datasets::YamlReader::open(a.task_file);
  if (t.has("yf_m")) a.yf = t.number("yf_m");
  if (t.has("tf_s")) a.tf = t.number("tf_s");
  if (t.has("y0_m")) a.y0 = t.number("y0_m");
  if (t.has("path")) a.path = t.text("path");
  for (auto [key, dst] : {std::pair<const char*, double*>{"wd", &a.wd}, {"speed", &a.speed},
                          {"a1", &a.a1}, {"a2", &a.a2}, {"ms", &a.ms}}) {
    if (t.has(key)) *dst = t.number(key);
  }
}

void run(DesignArgs a) {
  read_task(a);
  model::PhysicalParams params;
  const model::LinearModel g = design_model(a, &params);
  std::shared_ptr<const control::Controller> c;
  double motion_end = 0.0, default_duration = 5.0;
  if (a.kind == "inversion") {
    if (!std::isfinite(a.yf) || !std::isfinite(a.tf)) throw UsageError("inversion needs --yf and --tf (or --task)");
    control::InversionDesignOptions o;
    o.task = a.seed_constraints ? control::seed_eq320_task(a.tf, a.yf) : control::InversionTask{};
    o.task.tf_s = a.tf;
    o.task.yf = a.yf;
    o.task.y0 = a.y0;
    o.sample_period_s = a.ts;
    o.kp = a.kp;
    o.kv = a.kv;
    o.joint_input = a.joint_input;
    o.joint_pole_rad_s = a.pole;
    const control::InversionDesign d = control::design_inversion(g, o);
    std::fprintf(stderr,
                 "plan: %d conditions, condition number %.3g (monomials of t: %.3g), "
                 "unstable-mode residual %.2g, table %zu samples\n",
                 d.plan.conditions, d.plan.condition_number, d.plan.monomial_condition_number,
                 d.plan.unstable_mode_residual, static_cast<size_t>(d.u_table.size()));
    if (a.joint_input) std::fprintf(stderr, "joint PD: kp = %.4g N m/rad, kv = %.4g N m s/rad\n", d.joint_gains.kp, d.joint_gains.kv);
    c = d.controller;
    motion_end = a.tf;
    default_duration = a.tf + 2.0;
  } else if (a.kind == "pf-imc") {
    control::ImcDesignOptions o;
    if (a.path != "smooth-step" && a.path != "arc") throw UsageError("--path must be smooth-step or arc");
    o.path.kind = a.path == "arc" ? control::PathKind::kArc : control::PathKind::kSmoothStep;
    o.path.yf = std::isfinite(a.yf) ? a.yf : (a.path == "arc" ? 0.575 * M_PI / 2 : M_PI / 8);
    o.path.wd = a.wd;
    o.path.speed = a.speed;
    o.path.a1 = a.a1;
    o.path.a2 = a.a2;
    o.path.ms = a.ms;
    o.q_weight = a.q;
    o.r_weight = a.r;
    o.k1 = a.k1;
    o.k2 = a.k2;
    o.max_speed = a.max_speed;
    o.sample_period_s = a.ts;
    const control::ImcDesign d = control::design_pf_imc(g, o);
    std::fprintf(stderr, "LQR residual %.2g, regulator residual %.2g over %d speeds in [0, %g]\n",
                 d.care_residual, d.max_regulator_residual, static_cast<int>(d.speeds.size()), a.max_speed);
    c = d.controller;
    default_duration = 15.0;
    motion_end = a.path == "arc" ? 12.0 : 5.0;
  } else if (a.kind == "pf-normal") {
    if (!std::isfinite(a.yf) || !std::isfinite(a.tf)) throw UsageError("pf-normal needs --yf and --tf (or --task)");
    control::NormalFormDesignOptions o;
    o.task.tf_s = a.tf;
    o.task.yf = a.yf;
    o.task.y0 = a.y0;
    o.sample_period_s = a.ts;
    o.chain_pole_rad_s = a.chain_pole;
    o.zero_dynamics_min_decay_rad_s = a.zd_decay;
    o.leader_pole_rad_s = a.leader_pole;
    o.leader_horizon_s = a.leader_horizon;
    o.leader_weight = a.leader_weight;
    o.min_speed = a.min_speed;
    o.max_speed = a.max_path_speed;
    const control::NormalFormDesign d = control::design_pf_normal(g, o);
    std::fprintf(stderr,
                 "normal form: relative degree %d, %d unstable zero(s), beta %.4g; path plan %d "
                 "conditions (cond %.3g); path table %zu rows\n",
                 d.scb.relative_degree, d.unstable_zeros, d.scb.beta, d.plan.conditions,
                 d.plan.condition_number, static_cast<size_t>(d.path_table.rows()));
    std::fprintf(stderr, "zero dynamics with F:");
    for (Eigen::Index i = 0; i < d.zero_dynamics_poles.size(); ++i)
      std::fprintf(stderr, " %.4g%+.4gi", d.zero_dynamics_poles(i).real(), d.zero_dynamics_poles(i).imag());
    std::fprintf(stderr, "\n");
    c = d.controller;
    motion_end = a.tf;
    default_duration = a.tf + 2.0;
  } else {
    throw UsageError("unknown design '" + a.kind + "'");
  }
  if (!a.out.empty()) {
    datasets::YamlWriter w;
    control::YamlRecordWriter<datasets::YamlWriter> rec(w);
    c->save(rec);
    w.save(a.out, a.force);
    std::fprintf(stderr, "wrote %s (%s)\n", a.out.c_str(), c->description().c_str());
  }
  if (a.simulate) {
    model::SimulatorOptions so;
    so.sample_period_s = a.ts;
    model::Simulator sim(params, so);
    control::ClosedLoopOptions co;
    co.duration_s = a.duration > 0 ? a.duration : default_duration;
    co.motion_end_s = motion_end;
    const control::ClosedLoopReport r = control::run_closed_loop(*c, sim, co);
    std::printf("max tracking error     %.4g m\n", r.max_tracking_error_m);
    std::printf("stationary error       %.4g m\n", r.stationary_error_m);
    std::printf("residual vibration     %.4g m (max |tip deflection| after %.2f s)\n",
                r.residual_vibration_m, motion_end + 0.5);
    std::printf("peak torque            %.4g N m\n", r.peak_torque_n_m);
    std::printf("L2 tracking error      %.4g m s^0.5\n", r.l2_error);
  }
  if (a.out.empty() && !a.simulate) throw UsageError("nothing to do: give --out and/or --simulate");
}

void add_common(CLI::App* cmd, std::shared_ptr<DesignArgs> a) {
  cmd->add_option("--model", a->model_file, "LinearModel YAML (outputs tip, hub, gauge1..3) or physical-parameter YAML");
  cmd->add_option("--preset", a->preset, "Physical preset (ist, ist-rig) instead of --model");
  cmd->add_option("--elements", a->elements, "Hermite elements for a physical model")->capture_default_str();
  cmd->add_option("--task", a->task_file, "Task YAML (yf_m, tf_s, y0_m; path, wd, speed, a1, a2, ms)");
  cmd->add_option("--yf", a->yf, "Final tip position [m]");
  cmd->add_option("--tf", a->tf, "Motion time [s]");
  cmd->add_option("--y0", a->y0, "Initial tip position [m]")->capture_default_str();
  cmd->add_option("--ts", a->ts, "Controller sample period [s]")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--out", a->out, "Controller file to write (YAML)");
  cmd->add_flag("--force", a->force, "Replace an existing controller file");
  cmd->add_flag("--simulate", a->simulate, "Run the controller on the nonlinear simulated rig");
  cmd->add_option("--sim-preset", a->sim_preset, "Rig simulated with --simulate when --model is a LinearModel")->capture_default_str();
  cmd->add_option("--duration", a->duration, "Simulation length [s] (default: motion + margin)");
}

const bool registered = register_command("design", [](CLI::App& app) {
  CLI::App* design = app.add_subcommand("design", "Design a controller from a model and write it for the rig");
  design->require_subcommand(1);
  {
    auto a = std::make_shared<DesignArgs>();
    a->kind = "inversion";
    CLI::App* cmd = design->add_subcommand("inversion", "Stable inversion by output planning + joint PD (seed ch. 3)");
    add_common(cmd, a);
    cmd->add_option("--kp", a->kp, "Joint PD proportional gain on theta_d (seed sec. 3.3.1)")->capture_default_str();
    cmd->add_option("--kv", a->kv, "Joint PD derivative gain")->capture_default_str();
    cmd->add_flag("--joint-input", a->joint_input, "Plan theta_r for a PD joint loop (seed sec. 3.3.2)");
    cmd->add_option("--pole", a->pole, "Joint loop double pole [rad/s] with --joint-input")->capture_default_str();
    cmd->add_flag("--seed-constraints", a->seed_constraints, "Only the 12 conditions of seed eq. (3.20)");
    cmd->callback([a] { run(*a); });
  }
  {
    auto a = std::make_shared<DesignArgs>();
    a->kind = "pf-imc";
    CLI::App* cmd = design->add_subcommand("pf-imc", "Path following with internal model control (seed sec. 4.1)");
    add_common(cmd, a);
    cmd->add_option("--path", a->path, "smooth-step (seed eq. 4.21) or arc (eq. 4.22)")->capture_default_str();
    cmd->add_option("--wd", a->wd, "eq. (4.21) convergence rate")->capture_default_str();
    cmd->add_option("--speed", a->speed, "eq. (4.21) desired path speed [1/s]")->capture_default_str();
    cmd->add_option("--a1", a->a1, "eq. (4.22) a1")->capture_default_str();
    cmd->add_option("--a2", a->a2, "eq. (4.22) a2")->capture_default_str();
    cmd->add_option("--ms", a->ms, "eq. (4.22) maximum tip speed [m/s]")->capture_default_str();
    cmd->add_option("--q", a->q, "LQR output weight, Q = q C^T C")->capture_default_str();
    cmd->add_option("--r", a->r, "LQR input weight R")->capture_default_str();
    cmd->add_option("--k1", a->k1, "Timing-law gain k1")->capture_default_str();
    cmd->add_option("--k2", a->k2, "Timing-law gain k2")->capture_default_str();
    cmd->add_option("--max-speed", a->max_speed, "L(v) schedule range [1/s]")->capture_default_str();
    cmd->callback([a] { run(*a); });
  }
  {
    auto a = std::make_shared<DesignArgs>();
    a->kind = "pf-normal";
    CLI::App* cmd = design->add_subcommand(
        "pf-normal", "Normal-form path following (seed sec. 4.2; design in docs/control.md)");
    add_common(cmd, a);
    cmd->add_option("--chain-pole", a->chain_pole, "Eigenvalue of A_rm - B_rm k_c (all r) [rad/s]")->capture_default_str();
    cmd->add_option("--zd-min-decay", a->zd_decay, "Least decay rate of the mirrored unstable zeros [rad/s]")->capture_default_str();
    cmd->add_option("--leader-pole", a->leader_pole, "Leader speed filter pole [rad/s]")->capture_default_str();
    cmd->add_option("--leader-horizon", a->leader_horizon, "Leader horizon H of eq. (4.35) [s]")->capture_default_str();
    cmd->add_option("--leader-weight", a->leader_weight, "Leader weight rho (< 0: nominal timing only)")->capture_default_str();
    cmd->add_option("--min-speed", a->min_speed, "Lowest path speed, fraction of 1/tf (R2)")->capture_default_str();
    cmd->add_option("--max-path-speed", a->max_path_speed, "Highest path speed, multiple of 1/tf")->capture_default_str();
    cmd->callback([a] { run(*a); });
  }
});

}  // namespace
}  // namespace flexid::cli
