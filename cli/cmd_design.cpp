// flexid design: design a controller from a model and write everything the rig needs to run it
// (see control/designs.hpp); --simulate runs it at once on the nonlinear simulated rig.
#include <cstdio>
#include <iostream>
#include <memory>

#include "command.hpp"
#include "flexid/control/closed_loop.hpp"
#include "flexid/control/controller_design.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/reconstruction.hpp"
#include "flexid/model/simulator.hpp"
#include "option_checks.hpp"
#include "output.hpp"

namespace flexid::cli {
namespace {

struct DesignArgs {
  std::string kind;
  std::string model_file, preset, task_file, out, sim_preset{model::kDefaultPreset};
  int elements = 0;  ///< 0: the model file's (1 for a preset).
  int modes = -1;    ///< Flexible modes kept (physical models); -1: all.
  double fast_zero_ratio = 10.0, cancellation_tolerance = 1e-2;
  double joint_kp = NAN, joint_kv = NAN, velocity_filter_hz = NAN;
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
  std::string integrator;  // --simulate
};

// The design model, from a preset or any model file (datasets/model_file.hpp), and the rig
// simulated with --simulate (the physical model's own parameters, else --sim-preset).
ident::DesignModel design_model(const DesignArgs& a, model::PhysicalParams* params) {
  if (!a.preset.empty() && !a.model_file.empty())
    throw UsageError("give --model or --preset, not both");
  datasets::ModelFile file;
  std::string where;
  if (!a.preset.empty()) {
    file.kind = datasets::ModelKind::kPhysical;
    file.params = model::preset(a.preset);
    file.preset = a.preset;
    file.inputs = {std::string(datasets::columns::kTorque)};
    file.outputs = {std::string(datasets::columns::kTip)};
    where = "preset " + a.preset;
  } else {
    if (a.model_file.empty()) throw UsageError("--model FILE or --preset NAME is required");
    file = datasets::load_model_file(a.model_file);
    where = a.model_file;
  }
  if ((a.elements > 0 || a.modes >= 0) && file.kind != datasets::ModelKind::kPhysical) {
    throw UsageError(std::string(a.elements > 0 ? "--elements" : "--modes") +
                     " applies to physical models; " + where + " is a " +
                     datasets::to_string(file.kind) + " model");
  }
  *params = file.kind == datasets::ModelKind::kPhysical ? file.params : model::preset(a.sim_preset);
  ident::DesignConversionOptions co = ident::sampled_design_conversion(a.ts);
  co.elements = a.elements > 0 ? a.elements : (a.preset.empty() ? 0 : 1);
  co.flexible_modes = a.modes;
  co.fast_zero_ratio = a.fast_zero_ratio;
  co.cancellation_tolerance = a.cancellation_tolerance;
  ident::DesignModel dm = ident::design_model(file, co, where);
  print_result("model: %s (%s%s)\n", where.c_str(), datasets::to_string(file.kind).c_str(),
               file.structure.empty() ? "" : (", " + file.structure).c_str());
  for (const auto& n : dm.notes) print_result("  %s\n", n.c_str());
  summary()["model"] = {{"source", where},
                        {"kind", datasets::to_string(file.kind)},
                        {"structure", file.structure},
                        {"notes", dm.notes}};
  return dm;
}

// A model of the PD-closed joint loop (input joint_ref_rad, seed ch. 5) runs under the gains it
// was identified with: from the file's joint_loop, or given.
void joint_loop_options(const DesignArgs& a, const ident::DesignModel& dm,
                        control::InversionDesignOptions& o) {
  const std::string name = a.model_file.empty() ? "the model" : a.model_file;
  if (!a.joint_input) {
    throw UsageError(
        name + ": its input is " + dm.input +
        " (a model of the PD joint loop): plan the joint reference with --joint-input");
  }
  double kp = a.joint_kp, kv = a.joint_kv, filter_hz = a.velocity_filter_hz;
  if (dm.joint_loop) {
    const auto& j = *dm.joint_loop;
    const auto differs = [](double given, double recorded) {
      return std::isfinite(given) && std::abs(given - recorded) > 1e-12 * std::abs(recorded);
    };
    if (differs(kp, j.kp_n_m_per_rad) || differs(kv, j.kv_n_m_s_per_rad)) {
      char text[256];
      std::snprintf(text, sizeof text,
                    "--joint-kp/--joint-kv differ from the gains the model was identified under "
                    "(kp = %.6g, kv = %.6g): the plan assumes the recorded loop",
                    j.kp_n_m_per_rad, j.kv_n_m_s_per_rad);
      warn("design", text);
    }
    if (!std::isfinite(kp)) kp = j.kp_n_m_per_rad;
    if (!std::isfinite(kv)) kv = j.kv_n_m_s_per_rad;
    if (!std::isfinite(filter_hz)) filter_hz = j.velocity_filter_hz;
  }
  if (!std::isfinite(kp) || !std::isfinite(kv)) {
    throw UsageError(name +
                     " records no joint loop (joint_loop: kp, kv): give --joint-kp and "
                     "--joint-kv, the PD gains the model was identified under");
  }
  if (!std::isfinite(filter_hz)) filter_hz = 0.0;
  o.model_is_joint_loop = true;
  o.joint_kp = kp;
  o.joint_kv = kv;
  o.rate_filter_s = model::velocity_filter_time_constant_s(filter_hz, a.ts);
}

void read_task(DesignArgs& a) {
  if (a.task_file.empty()) return;
  const datasets::YamlReader t = datasets::YamlReader::open(a.task_file);
  if (t.has("yf_m")) a.yf = t.number("yf_m");
  if (t.has("tf_s")) a.tf = t.number("tf_s");
  if (t.has("y0_m")) a.y0 = t.number("y0_m");
  if (t.has("path")) a.path = t.text("path");
  for (auto [key, dst] : {std::pair<const char*, double*>{"wd", &a.wd},
                          {"speed", &a.speed},
                          {"a1", &a.a1},
                          {"a2", &a.a2},
                          {"ms", &a.ms}}) {
    if (t.has(key)) *dst = t.number(key);
  }
}

// How the rig reconstructs the tip from its encoder and gauges (one element; the rig's gauges):
// the observer's measurement for a model whose only output is the tip.
Eigen::RowVectorXd tip_weights(const model::PhysicalParams& rig) {
  std::vector<model::GaugeCalibration> gauges;
  for (double x : rig.gauge_positions_m) gauges.push_back({.position_m = x});
  if (gauges.size() != 3) return {};
  return model::tip_reconstruction_weights(model::FlexibleLinkModel(rig, 1), gauges);
}

void run_design(DesignArgs a) {
  // Said before the design is computed, not after (issue 21: it used to plan, print and then
  // say there was nothing to do).
  if (a.out.empty() && !a.simulate) {
    throw UsageError("nothing to do: give --out FILE to write the controller and/or --simulate");
  }
  read_task(a);
  model::PhysicalParams params;
  const ident::DesignModel dm = design_model(a, &params);
  // A tip position the arm cannot reach is a typo, not a plan (1e6 m was planned and written).
  const double reach = params.tip_reach_m();
  if (std::isfinite(a.yf) && std::abs(a.yf) > reach) {
    throw UsageError("--yf " + std::to_string(a.yf) + " m is beyond the arm's reach: |yf| <= " +
                     std::to_string(reach) + " m (half a turn of the " +
                     std::to_string(params.hub_radius_m + params.beam_length_m) + " m arm)");
  }
  if (std::isfinite(a.tf) && !(a.tf > 0.0 && a.tf <= 3600.0)) {
    throw UsageError("--tf " + std::to_string(a.tf) +
                     " s: tf must be > 0 and at most 3600 s (the planned motion's duration)");
  }
  const model::LinearModel& g = dm.model;
  const bool joint_loop_model = dm.input == datasets::columns::kJointReference;
  if (joint_loop_model && a.kind != "inversion") {
    throw UsageError((a.model_file.empty() ? std::string("the model") : a.model_file) +
                     ": its input is joint_ref_rad (a model of the PD joint loop); " + a.kind +
                     " commands torque and needs a torque-input model (torque_Nm)");
  }
  if (!joint_loop_model && dm.input != datasets::columns::kTorque) {
    throw UsageError((a.model_file.empty() ? std::string("the model") : a.model_file) +
                     ": its input is '" + dm.input +
                     "'; a design needs torque_Nm or joint_ref_rad");
  }
  std::shared_ptr<const control::Controller> c;
  double motion_end = 0.0, default_duration = 5.0;
  if (a.kind == "inversion") {
    if (!std::isfinite(a.yf) || !std::isfinite(a.tf))
      throw UsageError("inversion needs --yf and --tf (or --task)");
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
    if (joint_loop_model) joint_loop_options(a, dm, o);
    if (!joint_loop_model && control::find_output(g, "hub") < 0 && (a.kp != 0 || a.kv != 0)) {
      // A tip-only torque model (identified OE): the joint PD (seed sec. 3.3.1) follows the
      // rigid-body angle of the planned tip over the rig's r + L, exact where the beam is at
      // rest, as the observers reconstruct the tip from the rig's encoder and gauges.
      o.rigid_radius_m = params.hub_radius_m + params.beam_length_m;
      char note[512];
      std::snprintf(note, sizeof note,
                    "note: %s has no joint-angle output: the joint PD follows theta_d = y_d / "
                    "(r + L) = y_d / %.4g m (the rig's %s; exact at rest, off by the deflection "
                    "during the motion); --kp 0 --kv 0 for the feedforward torque alone\n",
                    a.model_file.empty() ? "the model" : a.model_file.c_str(), o.rigid_radius_m,
                    a.sim_preset.c_str());
      progress() << note;
    }
    control::ControllerDesignOptions options;
    options.inversion = o;
    const control::ControllerDesign design =
        control::design_controller(a.joint_input ? "inversion-joint" : "inversion", g, options);
    const control::InversionDesign& d = *design.inversion;
    print_result(
        "plan: %d conditions, condition number %.3g (monomials of t: %.3g), "
        "unstable-mode residual %.2g, table %zu samples\n",
        d.plan.conditions, d.plan.condition_number, d.plan.monomial_condition_number,
        d.plan.unstable_mode_residual, static_cast<size_t>(d.u_table.size()));
    if (a.joint_input)
      print_result("joint PD: kp = %.4g N m/rad, kv = %.4g N m s/rad\n",
                   d.joint_gains.kp_n_m_per_rad, d.joint_gains.kv_n_m_s_per_rad);
    summary()["plan"] = {{"conditions", d.plan.conditions},
                         {"condition_number", to_json(d.plan.condition_number)},
                         {"monomial_condition_number", to_json(d.plan.monomial_condition_number)},
                         {"unstable_mode_residual", to_json(d.plan.unstable_mode_residual)},
                         {"table_samples", d.u_table.size()},
                         {"yf_m", a.yf},
                         {"tf_s", a.tf}};
    if (a.joint_input) {
      summary()["joint_pd"] = {{"kp_Nm_per_rad", d.joint_gains.kp_n_m_per_rad},
                               {"kv_Nm_s_per_rad", d.joint_gains.kv_n_m_s_per_rad}};
    }
    c = d.controller;
    motion_end = a.tf;
    default_duration = a.tf + 2.0;
  } else if (a.kind == "pf-imc") {
    control::ImcDesignOptions o;
    if (a.path != "smooth-step" && a.path != "arc")
      throw UsageError("--path must be smooth-step or arc");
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
    o.observer.tip_weights = tip_weights(params);
    control::ControllerDesignOptions options;
    options.pf_imc = o;
    const control::ControllerDesign design = control::design_controller("pf-imc", g, options);
    const control::ImcDesign& d = *design.pf_imc;
    print_result("LQR residual %.2g, regulator residual %.2g over %d speeds in [0, %g]\n",
                 d.care_residual, d.max_regulator_residual, static_cast<int>(d.speeds.size()),
                 a.max_speed);
    summary()["lqr"] = {{"care_residual", to_json(d.care_residual)},
                        {"max_regulator_residual", to_json(d.max_regulator_residual)},
                        {"speeds", d.speeds.size()},
                        {"max_speed", a.max_speed}};
    c = d.controller;
    default_duration = 15.0;
    motion_end = a.path == "arc" ? 12.0 : 5.0;
  } else if (a.kind == "pf-normal") {
    if (!std::isfinite(a.yf) || !std::isfinite(a.tf))
      throw UsageError("pf-normal needs --yf and --tf (or --task)");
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
    o.observer.tip_weights = tip_weights(params);
    control::ControllerDesignOptions options;
    options.pf_normal = o;
    const control::ControllerDesign design = control::design_controller("pf-normal", g, options);
    const control::NormalFormDesign& d = *design.pf_normal;
    print_result(
        "normal form: relative degree %d, %d unstable zero(s) (%d predicted by the "
        "leader), beta %.4g; path plan %d conditions (cond %.3g); path table %zu rows\n",
        d.scb.relative_degree, d.unstable_zeros, d.leader_zeros, d.scb.beta, d.plan.conditions,
        d.plan.condition_number, static_cast<size_t>(d.path_table.rows()));
    print_result("zero dynamics with F:");
    for (Eigen::Index i = 0; i < d.zero_dynamics_poles.size(); ++i)
      print_result(" %.4g%+.4gi", d.zero_dynamics_poles(i).real(), d.zero_dynamics_poles(i).imag());
    print_result("\n");
    nlohmann::json zd = nlohmann::json::array();
    for (Eigen::Index i = 0; i < d.zero_dynamics_poles.size(); ++i) {
      zd.push_back({d.zero_dynamics_poles(i).real(), d.zero_dynamics_poles(i).imag()});
    }
    summary()["normal_form"] = {{"relative_degree", d.scb.relative_degree},
                                {"unstable_zeros", d.unstable_zeros},
                                {"leader_zeros", d.leader_zeros},
                                {"beta", to_json(d.scb.beta)},
                                {"plan_conditions", d.plan.conditions},
                                {"plan_condition_number", to_json(d.plan.condition_number)},
                                {"path_table_rows", d.path_table.rows()},
                                {"zero_dynamics_poles", zd},
                                {"yf_m", a.yf},
                                {"tf_s", a.tf}};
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
    record_written(a.out);
    summary()["controller"] = {{"file", a.out}, {"description", c->description()}};
    print_result("wrote %s (%s)\n", a.out.c_str(), c->description().c_str());
  }
  if (a.simulate) {
    model::SimulatorOptions so;
    so.sample_period_s = a.ts;
    so.method =
        a.integrator.empty() ? model::kDefaultIntegrator : model::parse_integrator(a.integrator);
    model::Simulator sim(params, so);
    control::ClosedLoopOptions co;
    co.duration_s = a.duration > 0 ? a.duration : default_duration;
    co.motion_end_s = motion_end;
    const control::ClosedLoopReport r = control::run_closed_loop(*c, sim, co);
    if (!r.fault.empty()) throw std::runtime_error("simulation stopped: " + r.fault);
    summary()["simulation"] = {{"duration_s", co.duration_s},
                               {"peak_error_m", to_json(r.peak_error_m)},
                               {"stationary_error_m", to_json(r.stationary_error_m)},
                               {"residual_vibration_m", to_json(r.residual_vibration_m)},
                               {"residual_vibration_from_s", motion_end + co.vibration_grace_s},
                               {"peak_torque_Nm", to_json(r.peak_torque_n_m)},
                               {"l2_error_m_s05", to_json(r.l2_error)}};
    print_result("max tracking error     %.4g m\n", r.peak_error_m);
    print_result("stationary error       %.4g m\n", r.stationary_error_m);
    print_result("residual vibration     %.4g m (max |tip deflection| after %.2f s)\n",
                 r.residual_vibration_m, motion_end + co.vibration_grace_s);
    print_result("peak torque            %.4g N m\n", r.peak_torque_n_m);
    print_result("L2 tracking error      %.4g m s^0.5\n", r.l2_error);
  }
}

// A design that fails on a many-mode physical model is usually one a reduced model gets right.
void run(const DesignArgs& a) {
  try {
    run_design(a);
  } catch (const std::domain_error& e) {
    const bool physical_all_modes = a.modes < 0 && a.elements > 1;
    if (!physical_all_modes) throw;
    throw std::domain_error(std::string(e.what()) +
                            "\n  (a physical model designs on all its modes; try the lowest: "
                            "--modes 2 or --modes 1)");
  }
}

void add_common(CLI::App* cmd, std::shared_ptr<DesignArgs> a) {
  cmd->add_option(
      "--model", a->model_file,
      "Model file of any kind (flexid model, identify, greybox, refine, rig --live-rls; "
      "docs/model-format.md)");
  cmd->add_option("--preset", a->preset, "Physical preset (ist, ist-rig) instead of --model");
  cmd->add_option("--elements", a->elements,
                  "Hermite elements for a physical model (default: the file's; 1 for a preset)")
      ->check(CLI::Range(1, model::kMaxElements));
  cmd->add_option("--modes", a->modes,
                  "Physical models: design on the rigid mode and the K lowest flexible modes "
                  "(modal truncation; default: every mode of the elements)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--fast-zero-ratio", a->fast_zero_ratio,
                  "Identified models: drop zeros beyond this multiple of the largest pole modulus")
      ->capture_default_str();
  cmd->add_option("--cancellation-tolerance", a->cancellation_tolerance,
                  "Identified models: drop pole/zero pairs closer than this (relative to |pole|)")
      ->capture_default_str();
  cmd->add_option("--task", a->task_file,
                  "Task YAML (yf_m, tf_s, y0_m; path, wd, speed, a1, a2, ms)");
  cmd->add_option("--yf", a->yf, "Final tip position [m] (yf_m in --task and scenario files)");
  cmd->add_option("--tf", a->tf, "Motion time [s] (tf_s in --task and scenario files)");
  cmd->add_option("--y0", a->y0, "Initial tip position [m]")->capture_default_str();
  cmd->add_option("--ts", a->ts, "Controller sample period [s]")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--out", a->out, "Controller file to write (YAML)");
  cmd->add_flag("--force", a->force, "Replace an existing controller file");
  cmd->add_flag("--simulate", a->simulate, "Run the controller on the nonlinear simulated rig");
  cmd->add_option("--sim-preset", a->sim_preset,
                  "Rig simulated with --simulate when --model is a LinearModel")
      ->capture_default_str();
  cmd->add_option("--duration", a->duration, "Simulation length [s] (default: motion + margin)");
  add_integrator_option(cmd, a->integrator);
}

const bool registered = register_command("design", [](CLI::App& app) {
  CLI::App* design =
      app.add_subcommand("design", "Design a controller from a model and write it for the rig");
  design->require_subcommand(1);
  {
    auto a = std::make_shared<DesignArgs>();
    a->kind = "inversion";
    CLI::App* cmd = design->add_subcommand(
        "inversion", "Stable inversion by output planning + joint PD (seed ch. 3)");
    add_common(cmd, a);
    cmd->add_option("--kp", a->kp, "Joint PD proportional gain on theta_d (seed sec. 3.3.1)")
        ->capture_default_str();
    cmd->add_option("--kv", a->kv, "Joint PD derivative gain")->capture_default_str();
    cmd->add_flag("--joint-input", a->joint_input,
                  "Plan theta_r for a PD joint loop (seed sec. 3.3.2)");
    cmd->add_option("--pole", a->pole, "Joint loop double pole [rad/s] with --joint-input")
        ->capture_default_str();
    cmd->add_option("--joint-kp", a->joint_kp,
                    "Joint-loop model (input joint_ref_rad): PD kp it was identified under "
                    "[N m/rad] (default: the file's joint_loop)");
    cmd->add_option("--joint-kv", a->joint_kv,
                    "Joint-loop model: PD kv [N m s/rad] (default: the file's)");
    cmd->add_option(
        "--velocity-filter-hz", a->velocity_filter_hz,
        "Joint-loop model: the PD's velocity low-pass [Hz] (default: the file's; 0: none)");
    cmd->add_flag("--seed-constraints", a->seed_constraints,
                  "Only the 12 conditions of seed eq. (3.20)");
    cmd->callback([a] { run(*a); });
  }
  {
    auto a = std::make_shared<DesignArgs>();
    a->kind = "pf-imc";
    CLI::App* cmd = design->add_subcommand(
        "pf-imc", "Path following with internal model control (seed sec. 4.1)");
    add_common(cmd, a);
    cmd->add_option("--path", a->path, "smooth-step (seed eq. 4.21) or arc (eq. 4.22)")
        ->capture_default_str();
    cmd->add_option("--wd", a->wd, "eq. (4.21) convergence rate")->capture_default_str();
    cmd->add_option("--speed", a->speed, "eq. (4.21) desired path speed [1/s]")
        ->capture_default_str();
    cmd->add_option("--a1", a->a1, "eq. (4.22) a1")->capture_default_str();
    cmd->add_option("--a2", a->a2, "eq. (4.22) a2")->capture_default_str();
    cmd->add_option("--ms", a->ms, "eq. (4.22) maximum tip speed [m/s]")->capture_default_str();
    cmd->add_option("--q", a->q, "LQR output weight, Q = q C^T C")->capture_default_str();
    cmd->add_option("--r", a->r, "LQR input weight R")->capture_default_str();
    cmd->add_option("--k1", a->k1, "Timing-law gain k1")->capture_default_str();
    cmd->add_option("--k2", a->k2, "Timing-law gain k2")->capture_default_str();
    cmd->add_option("--max-speed", a->max_speed, "L(v) schedule range [1/s]")
        ->capture_default_str();
    cmd->callback([a] { run(*a); });
  }
  {
    auto a = std::make_shared<DesignArgs>();
    a->kind = "pf-normal";
    CLI::App* cmd = design->add_subcommand(
        "pf-normal", "Normal-form path following (seed sec. 4.2; design in docs/control.md)");
    add_common(cmd, a);
    cmd->add_option("--chain-pole", a->chain_pole, "Eigenvalue of A_rm - B_rm k_c (all r) [rad/s]")
        ->capture_default_str();
    cmd->add_option("--zd-min-decay", a->zd_decay,
                    "Least decay rate of the mirrored unstable zeros [rad/s]")
        ->capture_default_str();
    cmd->add_option("--leader-pole", a->leader_pole, "Leader speed filter pole [rad/s]")
        ->capture_default_str();
    cmd->add_option("--leader-horizon", a->leader_horizon, "Leader horizon H of eq. (4.35) [s]")
        ->capture_default_str();
    cmd->add_option("--leader-weight", a->leader_weight,
                    "Leader weight rho (< 0: nominal timing only)")
        ->capture_default_str();
    cmd->add_option("--min-speed", a->min_speed, "Lowest path speed, fraction of 1/tf (R2)")
        ->capture_default_str();
    cmd->add_option("--max-path-speed", a->max_path_speed, "Highest path speed, multiple of 1/tf")
        ->capture_default_str();
    cmd->callback([a] { run(*a); });
  }
});

}  // namespace
}  // namespace flexid::cli
