// flexid design: design a controller from a model and write everything the rig needs to run it
// (see control/designs.hpp); --simulate runs it at once on the nonlinear simulated rig.
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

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
#include "flexid/studies/design_task.hpp"
#include "flexid/studies/design_uncertainty.hpp"
#include "option_checks.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {
namespace {

struct DesignArgs {
  studies::DesignTask t;  ///< Everything the design takes (studies/design_task.hpp).
  std::string model_file, task_file, out;
  bool simulate = false, force = false;
  double duration = 0.0;
  std::string integrator;  // --simulate
  int uncertainty = 0;     // --uncertainty: sampled models (0: off)
  std::uint64_t uncertainty_seed = 1;
  std::string uncertainty_out;
};

// The envelope of the planned input over the sampled designs (docs/cli.md, "design
// --uncertainty"): one row per table sample.
std::string envelope_csv(const studies::DesignUncertainty& u) {
  std::ostringstream os;
  os.precision(10);
  os << "t_s,nominal,mean,std,p2_5,p97_5,min,max\n";
  for (Eigen::Index k = 0; k < u.time_s.size(); ++k) {
    os << u.time_s(k) << "," << u.nominal(k) << "," << u.mean(k) << "," << u.std_dev(k) << ","
       << u.lower_2_5(k) << "," << u.upper_97_5(k) << "," << u.minimum(k) << "," << u.maximum(k)
       << "\n";
  }
  return os.str();
}

void report_uncertainty(const DesignArgs& a, const datasets::ModelFile& file) {
  studies::DesignUncertaintyOptions o;
  o.samples = a.uncertainty;
  o.seed = a.uncertainty_seed;
  int shown = 0;
  o.progress = [&](int done, int total) {
    if (done * 10 / total > shown || done == total) {
      shown = done * 10 / total;
      progress() << "uncertainty: " << done << " of " << total << " sampled designs\n";
    }
  };
  const studies::DesignUncertainty u = studies::design_uncertainty(file, a.model_file, a.t, o);
  const char* unit = u.signal == "torque_Nm" ? "N m" : "rad";
  print_result(
      "uncertainty: %d models drawn from the parameter covariance (seed %llu), %d "
      "designed\n",
      u.samples, static_cast<unsigned long long>(a.uncertainty_seed), u.designed);
  nlohmann::json zeros = nlohmann::json::array();
  for (const auto& z : u.unstable_zeros) {
    const double sr = std::sqrt(z.linearized.covariance(0, 0)),
                 si = std::sqrt(z.linearized.covariance(1, 1));
    print_result(
        "  unstable zero %.5g%+.5gi rad/s: +-%.3g%+.3gi (first order), +-%.3g%+.3gi "
        "(%d sampled designs)\n",
        z.linearized.value.real(), z.linearized.value.imag(), sr, si, z.sampled_re_std,
        z.sampled_im_std, z.sampled);
    zeros.push_back({{"re", z.linearized.value.real()},
                     {"im", z.linearized.value.imag()},
                     {"re_std", to_json(sr)},
                     {"im_std", to_json(si)},
                     {"sampled_re_std", to_json(z.sampled_re_std)},
                     {"sampled_im_std", to_json(z.sampled_im_std)},
                     {"sampled", z.sampled}});
  }
  double widest = 0.0;
  Eigen::Index at = 0;
  for (Eigen::Index k = 0; k < u.time_s.size(); ++k) {
    if (u.upper_97_5(k) - u.lower_2_5(k) > widest) {
      widest = u.upper_97_5(k) - u.lower_2_5(k);
      at = k;
    }
  }
  print_result(
      "  planned %s: peak %.4g %s nominal, %.4g +- %.3g over the samples (max %.4g); "
      "95 %% envelope widest %.3g %s at t = %.3f s\n",
      u.signal.c_str(), u.nominal_peak, unit, u.peak_mean, u.peak_std, u.peak_max, widest, unit,
      u.time_s.size() > 0 ? u.time_s(at) : 0.0);
  if (u.changed_unstable_zero_count > 0) {
    warn("design", std::to_string(u.changed_unstable_zero_count) + " of " +
                       std::to_string(u.designed) +
                       " sampled models have another number of unstable zeros than the nominal "
                       "one: the plan's structure is not determined by these data");
  }
  for (const auto& f : u.failures) warn("design", "sampled design failed: " + f);
  summary()["uncertainty"] = {{"samples", u.samples},
                              {"seed", a.uncertainty_seed},
                              {"designed", u.designed},
                              {"signal", u.signal},
                              {"nominal_peak", to_json(u.nominal_peak)},
                              {"peak_mean", to_json(u.peak_mean)},
                              {"peak_std", to_json(u.peak_std)},
                              {"peak_max", to_json(u.peak_max)},
                              {"envelope95_widest", to_json(widest)},
                              {"changed_unstable_zero_count", u.changed_unstable_zero_count},
                              {"unstable_zeros", zeros},
                              {"failures", u.failures}};
  if (!a.uncertainty_out.empty()) {
    write_output_file(a.uncertainty_out, envelope_csv(u), a.force);
    record_written(a.uncertainty_out);
    print_result("wrote %s (envelope of the planned %s)\n", a.uncertainty_out.c_str(),
                 u.signal.c_str());
  }
}

void read_task(DesignArgs& a) {
  if (a.task_file.empty()) return;
  const datasets::YamlReader t = datasets::YamlReader::open(a.task_file);
  if (t.has("yf_m")) a.t.yf = t.number("yf_m");
  if (t.has("tf_s")) a.t.tf = t.number("tf_s");
  if (t.has("y0_m")) a.t.y0 = t.number("y0_m");
  if (t.has("path")) a.t.path = t.text("path");
  for (auto [key, dst] : {std::pair<const char*, double*>{"wd", &a.t.wd},
                          {"speed", &a.t.speed},
                          {"a1", &a.t.a1},
                          {"a2", &a.t.a2},
                          {"ms", &a.t.ms}}) {
    if (t.has(key)) *dst = t.number(key);
  }
}

void run_design(DesignArgs a) {
  // Said before the design is computed, not after (issue 21: it used to plan, print and then
  // say there was nothing to do).
  if (a.out.empty() && !a.simulate && a.uncertainty == 0) {
    throw UsageError(
        "nothing to do: give --out FILE to write the controller, --simulate and/or "
        "--uncertainty N");
  }
  if (!a.uncertainty_out.empty() && a.uncertainty == 0) {
    throw UsageError("--uncertainty-out needs --uncertainty N (the number of sampled models)");
  }
  read_task(a);
  std::optional<datasets::ModelFile> file;
  if (!a.model_file.empty()) {
    if (!a.t.preset.empty()) throw UsageError("give --model or --preset, not both");
    file = datasets::load_model_file(a.model_file);
  }
  const studies::DesignOutcome dz =
      studies::design_from_model(file ? &*file : nullptr, a.model_file, a.t);
  const model::PhysicalParams& params = dz.rig;
  print_result("model: %s (%s%s)\n", dz.where.c_str(), datasets::to_string(dz.model_kind).c_str(),
               dz.model_structure.empty() ? "" : (", " + dz.model_structure).c_str());
  for (const auto& n : dz.model.notes) print_result("  %s\n", n.c_str());
  summary()["model"] = {{"source", dz.where},
                        {"kind", datasets::to_string(dz.model_kind)},
                        {"structure", dz.model_structure},
                        {"notes", dz.model.notes}};
  for (const auto& w : dz.warnings) warn("design", w);
  for (const auto& n : dz.notes) progress() << "note: " << n << "\n";
  if (dz.design.inversion) {
    const control::InversionDesign& d = *dz.design.inversion;
    print_result(
        "plan: %d conditions, condition number %.3g (monomials of t: %.3g), "
        "unstable-mode residual %.2g, table %zu samples\n",
        d.plan.conditions, d.plan.condition_number, d.plan.monomial_condition_number,
        d.plan.unstable_mode_residual, static_cast<size_t>(d.u_table.size()));
    const bool joint_input = dz.design.kind == "inversion-joint";
    if (joint_input) {
      print_result("joint PD: kp = %.4g N m/rad, kv = %.4g N m s/rad\n",
                   d.joint_gains.kp_n_m_per_rad, d.joint_gains.kv_n_m_s_per_rad);
    }
    summary()["plan"] = {{"conditions", d.plan.conditions},
                         {"condition_number", to_json(d.plan.condition_number)},
                         {"monomial_condition_number", to_json(d.plan.monomial_condition_number)},
                         {"unstable_mode_residual", to_json(d.plan.unstable_mode_residual)},
                         {"table_samples", d.u_table.size()},
                         {"yf_m", a.t.yf},
                         {"tf_s", a.t.tf}};
    if (joint_input) {
      summary()["joint_pd"] = {{"kp_Nm_per_rad", d.joint_gains.kp_n_m_per_rad},
                               {"kv_Nm_s_per_rad", d.joint_gains.kv_n_m_s_per_rad}};
    }
  } else if (dz.design.pf_imc) {
    const control::ImcDesign& d = *dz.design.pf_imc;
    print_result("LQR residual %.2g, regulator residual %.2g over %d speeds in [0, %g]\n",
                 d.care_residual, d.max_regulator_residual, static_cast<int>(d.speeds.size()),
                 a.t.max_speed);
    summary()["lqr"] = {{"care_residual", to_json(d.care_residual)},
                        {"max_regulator_residual", to_json(d.max_regulator_residual)},
                        {"speeds", d.speeds.size()},
                        {"max_speed", a.t.max_speed}};
  } else if (dz.design.pf_normal) {
    const control::NormalFormDesign& d = *dz.design.pf_normal;
    print_result(
        "normal form: relative degree %d, %d unstable zero(s) (%d predicted by the "
        "leader), beta %.4g; path plan %d conditions (cond %.3g); path table %zu rows\n",
        d.scb.relative_degree, d.unstable_zeros, d.leader_zeros, d.scb.beta, d.plan.conditions,
        d.plan.condition_number, static_cast<size_t>(d.path_table.rows()));
    print_result("zero dynamics with F:");
    nlohmann::json zd = nlohmann::json::array();
    for (Eigen::Index i = 0; i < d.zero_dynamics_poles.size(); ++i) {
      print_result(" %.4g%+.4gi", d.zero_dynamics_poles(i).real(), d.zero_dynamics_poles(i).imag());
      zd.push_back({d.zero_dynamics_poles(i).real(), d.zero_dynamics_poles(i).imag()});
    }
    print_result("\n");
    summary()["normal_form"] = {{"relative_degree", d.scb.relative_degree},
                                {"unstable_zeros", d.unstable_zeros},
                                {"leader_zeros", d.leader_zeros},
                                {"beta", to_json(d.scb.beta)},
                                {"plan_conditions", d.plan.conditions},
                                {"plan_condition_number", to_json(d.plan.condition_number)},
                                {"path_table_rows", d.path_table.rows()},
                                {"zero_dynamics_poles", zd},
                                {"yf_m", a.t.yf},
                                {"tf_s", a.t.tf}};
  }
  if (a.uncertainty > 0) {
    if (!file)
      throw UsageError("--uncertainty needs --model FILE (an identified polynomial model)");
    report_uncertainty(a, *file);
  }
  const std::shared_ptr<const control::Controller>& c = dz.controller;
  const double motion_end = dz.motion_end_s, default_duration = dz.default_duration_s;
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
    so.sample_period_s = a.t.ts;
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
    const bool physical_all_modes = a.t.modes < 0 && a.t.elements > 1;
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
  cmd->add_option("--preset", a->t.preset, "Physical preset (ist, ist-rig) instead of --model");
  cmd->add_option("--elements", a->t.elements,
                  "Hermite elements for a physical model (default: the file's; 1 for a preset)")
      ->check(CLI::Range(1, model::kMaxElements));
  cmd->add_option("--modes", a->t.modes,
                  "Physical models: design on the rigid mode and the K lowest flexible modes "
                  "(modal truncation; default: every mode of the elements)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--fast-zero-ratio", a->t.fast_zero_ratio,
                  "Identified models: drop zeros beyond this multiple of the largest pole modulus")
      ->capture_default_str();
  cmd->add_option("--cancellation-tolerance", a->t.cancellation_tolerance,
                  "Identified models: drop pole/zero pairs closer than this (relative to |pole|)")
      ->capture_default_str();
  cmd->add_option("--task", a->task_file,
                  "Task YAML (yf_m, tf_s, y0_m; path, wd, speed, a1, a2, ms)");
  cmd->add_option("--yf", a->t.yf, "Final tip position [m] (yf_m in --task and scenario files)");
  cmd->add_option("--tf", a->t.tf, "Motion time [s] (tf_s in --task and scenario files)");
  cmd->add_option("--y0", a->t.y0, "Initial tip position [m]")->capture_default_str();
  cmd->add_option("--ts", a->t.ts, "Controller sample period [s]")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--out", a->out, "Controller file to write (YAML)");
  cmd->add_flag("--force", a->force, "Replace an existing controller file");
  cmd->add_flag("--simulate", a->simulate, "Run the controller on the nonlinear simulated rig");
  cmd->add_option("--sim-preset", a->t.sim_preset,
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
    a->t.kind = "inversion";
    CLI::App* cmd = design->add_subcommand(
        "inversion", "Stable inversion by output planning + joint PD (seed ch. 3)");
    add_common(cmd, a);
    cmd->add_option("--kp", a->t.kp, "Joint PD proportional gain on theta_d (seed sec. 3.3.1)")
        ->capture_default_str();
    cmd->add_option("--kv", a->t.kv, "Joint PD derivative gain")->capture_default_str();
    cmd->add_flag("--joint-input", a->t.joint_input,
                  "Plan theta_r for a PD joint loop (seed sec. 3.3.2)");
    cmd->add_option("--pole", a->t.pole, "Joint loop double pole [rad/s] with --joint-input")
        ->capture_default_str();
    cmd->add_option("--joint-kp", a->t.joint_kp,
                    "Joint-loop model (input joint_ref_rad): PD kp it was identified under "
                    "[N m/rad] (default: the file's joint_loop)");
    cmd->add_option("--joint-kv", a->t.joint_kv,
                    "Joint-loop model: PD kv [N m s/rad] (default: the file's)");
    cmd->add_option(
        "--velocity-filter-hz", a->t.velocity_filter_hz,
        "Joint-loop model: the PD's velocity low-pass [Hz] (default: the file's; 0: none)");
    cmd->add_flag("--seed-constraints", a->t.seed_constraints,
                  "Only the 12 conditions of seed eq. (3.20)");
    cmd->add_option("--uncertainty", a->uncertainty,
                    "Design on N models drawn from the identified model's parameter covariance: "
                    "confidence of the unstable zeros and the envelope of the planned input")
        ->check(CLI::Range(2, 10000));
    cmd->add_option("--uncertainty-seed", a->uncertainty_seed, "Seed of the sampled models")
        ->capture_default_str();
    cmd->add_option(
        "--uncertainty-out", a->uncertainty_out,
        "CSV of the planned input's envelope (t_s,nominal,mean,std,p2_5,p97_5,min,max)");
    cmd->callback([a] { run(*a); });
  }
  {
    auto a = std::make_shared<DesignArgs>();
    a->t.kind = "pf-imc";
    CLI::App* cmd = design->add_subcommand(
        "pf-imc", "Path following with internal model control (seed sec. 4.1)");
    add_common(cmd, a);
    cmd->add_option("--path", a->t.path, "smooth-step (seed eq. 4.21) or arc (eq. 4.22)")
        ->capture_default_str();
    cmd->add_option("--wd", a->t.wd, "eq. (4.21) convergence rate")->capture_default_str();
    cmd->add_option("--speed", a->t.speed, "eq. (4.21) desired path speed [1/s]")
        ->capture_default_str();
    cmd->add_option("--a1", a->t.a1, "eq. (4.22) a1")->capture_default_str();
    cmd->add_option("--a2", a->t.a2, "eq. (4.22) a2")->capture_default_str();
    cmd->add_option("--ms", a->t.ms, "eq. (4.22) maximum tip speed [m/s]")->capture_default_str();
    cmd->add_option("--q", a->t.q, "LQR output weight, Q = q C^T C")->capture_default_str();
    cmd->add_option("--r", a->t.r, "LQR input weight R")->capture_default_str();
    cmd->add_option("--k1", a->t.k1, "Timing-law gain k1")->capture_default_str();
    cmd->add_option("--k2", a->t.k2, "Timing-law gain k2")->capture_default_str();
    cmd->add_option("--max-speed", a->t.max_speed, "L(v) schedule range [1/s]")
        ->capture_default_str();
    cmd->callback([a] { run(*a); });
  }
  {
    auto a = std::make_shared<DesignArgs>();
    a->t.kind = "pf-normal";
    CLI::App* cmd = design->add_subcommand(
        "pf-normal", "Normal-form path following (seed sec. 4.2; design in docs/control.md)");
    add_common(cmd, a);
    cmd->add_option("--chain-pole", a->t.chain_pole,
                    "Eigenvalue of A_rm - B_rm k_c (all r) [rad/s]")
        ->capture_default_str();
    cmd->add_option("--zd-min-decay", a->t.zd_decay,
                    "Least decay rate of the mirrored unstable zeros [rad/s]")
        ->capture_default_str();
    cmd->add_option("--leader-pole", a->t.leader_pole, "Leader speed filter pole [rad/s]")
        ->capture_default_str();
    cmd->add_option("--leader-horizon", a->t.leader_horizon, "Leader horizon H of eq. (4.35) [s]")
        ->capture_default_str();
    cmd->add_option("--leader-weight", a->t.leader_weight,
                    "Leader weight rho (< 0: nominal timing only)")
        ->capture_default_str();
    cmd->add_option("--min-speed", a->t.min_speed, "Lowest path speed, fraction of 1/tf (R2)")
        ->capture_default_str();
    cmd->add_option("--max-path-speed", a->t.max_path_speed, "Highest path speed, multiple of 1/tf")
        ->capture_default_str();
    cmd->callback([a] { run(*a); });
  }
});

}  // namespace
}  // namespace flexid::cli
