// Controller design (control/controller_design.hpp) and simulation: the closed loop on the
// nonlinear simulator (control/closed_loop.hpp, `flexid design --simulate`) and open-loop
// experiments (datasets/experiment.hpp, `flexid simulate`). Options have the names of the
// commands' flags (--max-speed: max_speed) and their units and defaults (cli/cmd_design.cpp,
// cmd_simulate.cpp).
#include <cmath>
#include <set>
#include <stdexcept>

#include "bindings.hpp"
#include "flexid/control/closed_loop.hpp"
#include "flexid/control/controller_design.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/datasets/experiment.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/reconstruction.hpp"
#include "flexid/model/simulator.hpp"
#include "flexid/rig/controller.hpp"

namespace flexid::python {
namespace {

// pybind11 holds controllers as shared_ptr<Controller> (its holder cannot be to const); the
// library hands out shared_ptr<const Controller>, and nothing here mutates one.
using ControllerPtr = std::shared_ptr<control::Controller>;
ControllerPtr held(std::shared_ptr<const control::Controller> c) {
  return std::const_pointer_cast<control::Controller>(std::move(c));
}

/// The options of `flexid design KIND` (flag names without the dashes, - as _) and their
/// defaults.
struct DesignArgs {
  std::string preset, sim_preset{model::kDefaultPreset};
  int elements = 0, modes = -1;
  double fast_zero_ratio = 10.0, cancellation_tolerance = 1e-2;
  double joint_kp = NAN, joint_kv = NAN, velocity_filter_hz = NAN;
  double ts = 1e-3;
  double yf = NAN, tf = NAN, y0 = 0.0;
  double kp = 4.0, kv = 0.03, pole = -50.0;
  bool joint_input = false, seed_constraints = false;
  std::string path = "smooth-step";
  double wd = 20, speed = 1.0, a1 = 0.1, a2 = 0.1, ms = 0.1, q = 100, r = 1e-3, k1 = 5, k2 = 5;
  double max_speed = 5.0;
  double chain_pole = -120.0, zd_min_decay = 1.0, leader_pole = -20.0, leader_horizon = 0.1,
         leader_weight = 1.0, min_speed = 0.25, max_path_speed = 2.0;
};

DesignArgs design_args(const py::dict& options) {
  DesignArgs a;
  const std::map<std::string, double*> numbers = {
      {"fast_zero_ratio", &a.fast_zero_ratio},
      {"cancellation_tolerance", &a.cancellation_tolerance},
      {"joint_kp", &a.joint_kp},
      {"joint_kv", &a.joint_kv},
      {"velocity_filter_hz", &a.velocity_filter_hz},
      {"ts", &a.ts},
      {"yf", &a.yf},
      {"tf", &a.tf},
      {"y0", &a.y0},
      {"kp", &a.kp},
      {"kv", &a.kv},
      {"pole", &a.pole},
      {"wd", &a.wd},
      {"speed", &a.speed},
      {"a1", &a.a1},
      {"a2", &a.a2},
      {"ms", &a.ms},
      {"q", &a.q},
      {"r", &a.r},
      {"k1", &a.k1},
      {"k2", &a.k2},
      {"max_speed", &a.max_speed},
      {"chain_pole", &a.chain_pole},
      {"zd_min_decay", &a.zd_min_decay},
      {"leader_pole", &a.leader_pole},
      {"leader_horizon", &a.leader_horizon},
      {"leader_weight", &a.leader_weight},
      {"min_speed", &a.min_speed},
      {"max_path_speed", &a.max_path_speed}};
  const std::map<std::string, int*> integers = {{"elements", &a.elements}, {"modes", &a.modes}};
  const std::map<std::string, bool*> flags = {{"joint_input", &a.joint_input},
                                              {"seed_constraints", &a.seed_constraints}};
  const std::map<std::string, std::string*> texts = {
      {"preset", &a.preset}, {"sim_preset", &a.sim_preset}, {"path", &a.path}};
  for (const auto& [k, v] : options) {
    const std::string key = py::cast<std::string>(k);
    if (v.is_none()) continue;
    try {
      if (auto it = numbers.find(key); it != numbers.end()) {
        *it->second = py::cast<double>(v);
      } else if (auto ii = integers.find(key); ii != integers.end()) {
        *ii->second = py::cast<int>(v);
      } else if (auto fi = flags.find(key); fi != flags.end()) {
        *fi->second = py::cast<bool>(v);
      } else if (auto ti = texts.find(key); ti != texts.end()) {
        *ti->second = py::cast<std::string>(v);
      } else {
        std::string known;
        for (const auto* m : {&numbers}) {
          for (const auto& [n, _] : *m) known += " " + n;
        }
        for (const auto& [n, _] : integers) known += " " + n;
        for (const auto& [n, _] : flags) known += " " + n;
        for (const auto& [n, _] : texts) known += " " + n;
        throw std::invalid_argument("design: unknown option '" + key + "' (known:" + known + ")");
      }
    } catch (const py::cast_error&) {
      throw std::invalid_argument("design: option '" + key + "' has the wrong type");
    }
  }
  if (a.elements < 0) throw std::invalid_argument("design: elements must be >= 1");
  if (!(a.ts > 0.0)) throw std::invalid_argument("design: ts must be > 0 s");
  return a;
}

Eigen::RowVectorXd tip_weights(const model::PhysicalParams& rig) {
  std::vector<model::GaugeCalibration> gauges;
  for (double x : rig.gauge_positions_m) gauges.push_back({.position_m = x});
  if (gauges.size() != 3) return {};
  return model::tip_reconstruction_weights(model::FlexibleLinkModel(rig, 1), gauges);
}

struct DesignResult {
  std::string kind;
  ControllerPtr controller;
  double motion_end_s = 0.0, default_duration_s = 5.0;
  std::vector<std::string> notes;
  std::map<std::string, double> diagnostics;
  model::PhysicalParams rig;  ///< What design --simulate simulates.
  double sample_period_s = 1e-3;
};

// cli/cmd_design.cpp's design_model(), joint_loop_options() and run_design() up to the
// controller, without printing; a model given as a file object or none (options["preset"]).
DesignResult design(std::string kind, const std::optional<datasets::ModelFile>& model_file,
                    const py::dict& options, const std::string& where_in) {
  DesignArgs a = design_args(options);
  if (kind == "inversion-joint") {
    kind = "inversion";
    a.joint_input = true;
  }
  datasets::ModelFile file;
  std::string where = where_in.empty() ? "model" : where_in;
  if (!a.preset.empty() && model_file)
    throw std::invalid_argument("give a model or a preset, not both");
  if (!a.preset.empty()) {
    file.kind = datasets::ModelKind::kPhysical;
    file.params = model::preset(a.preset);
    file.preset = a.preset;
    file.inputs = {std::string(datasets::columns::kTorque)};
    file.outputs = {std::string(datasets::columns::kTip)};
    where = "preset " + a.preset;
  } else {
    if (!model_file)
      throw std::invalid_argument("design: a model or options preset=NAME is required");
    file = *model_file;
  }
  if ((a.elements > 0 || a.modes >= 0) && file.kind != datasets::ModelKind::kPhysical) {
    throw std::invalid_argument(std::string(a.elements > 0 ? "elements" : "modes") +
                                " applies to physical models; " + where + " is a " +
                                datasets::to_string(file.kind) + " model");
  }
  DesignResult res;
  res.rig = file.kind == datasets::ModelKind::kPhysical ? file.params : model::preset(a.sim_preset);
  res.sample_period_s = a.ts;
  ident::DesignConversionOptions co = ident::sampled_design_conversion(a.ts);
  co.elements = a.elements > 0 ? a.elements : (a.preset.empty() ? 0 : 1);
  co.flexible_modes = a.modes;
  co.fast_zero_ratio = a.fast_zero_ratio;
  co.cancellation_tolerance = a.cancellation_tolerance;
  const ident::DesignModel dm = ident::design_model(file, co, where);
  res.notes = dm.notes;
  const model::PhysicalParams& params = res.rig;
  const double reach = params.tip_reach_m();
  if (std::isfinite(a.yf) && std::abs(a.yf) > reach) {
    throw std::invalid_argument("yf " + std::to_string(a.yf) +
                                " m is beyond the arm's reach: |yf| <= " + std::to_string(reach) +
                                " m");
  }
  if (std::isfinite(a.tf) && !(a.tf > 0.0 && a.tf <= 3600.0)) {
    throw std::invalid_argument("tf " + std::to_string(a.tf) +
                                " s: tf must be > 0 and at most 3600 s");
  }
  const model::LinearModel& g = dm.model;
  const bool joint_loop_model = dm.input == datasets::columns::kJointReference;
  if (joint_loop_model && kind != "inversion") {
    throw std::invalid_argument(
        where + ": its input is joint_ref_rad (a model of the PD joint loop); " + kind +
        " commands torque and needs a torque-input model (torque_Nm)");
  }
  if (!joint_loop_model && dm.input != datasets::columns::kTorque) {
    throw std::invalid_argument(where + ": its input is '" + dm.input +
                                "'; a design needs torque_Nm or joint_ref_rad");
  }
  control::ControllerDesignOptions options_all;
  auto& diag = res.diagnostics;
  if (kind == "inversion") {
    if (!std::isfinite(a.yf) || !std::isfinite(a.tf))
      throw std::invalid_argument("inversion needs yf and tf");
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
    if (joint_loop_model) {
      if (!a.joint_input) {
        throw std::invalid_argument(where + ": its input is " + dm.input +
                                    " (a model of the PD joint loop): plan the joint reference "
                                    "with joint_input=True (kind inversion-joint)");
      }
      double kp = a.joint_kp, kv = a.joint_kv, filter_hz = a.velocity_filter_hz;
      if (dm.joint_loop) {
        if (!std::isfinite(kp)) kp = dm.joint_loop->kp_n_m_per_rad;
        if (!std::isfinite(kv)) kv = dm.joint_loop->kv_n_m_s_per_rad;
        if (!std::isfinite(filter_hz)) filter_hz = dm.joint_loop->velocity_filter_hz;
      }
      if (!std::isfinite(kp) || !std::isfinite(kv)) {
        throw std::invalid_argument(where +
                                    " records no joint loop (joint_loop: kp, kv): give joint_kp "
                                    "and joint_kv, the PD gains the model was identified under");
      }
      if (!std::isfinite(filter_hz)) filter_hz = 0.0;
      o.model_is_joint_loop = true;
      o.joint_kp = kp;
      o.joint_kv = kv;
      o.rate_filter_s = model::velocity_filter_time_constant_s(filter_hz, a.ts);
    }
    if (!joint_loop_model && control::find_output(g, "hub") < 0 && (a.kp != 0 || a.kv != 0)) {
      o.rigid_radius_m = params.hub_radius_m + params.beam_length_m;
      res.notes.push_back("no joint-angle output: the joint PD follows theta_d = y_d / (r + L)");
    }
    options_all.inversion = o;
    const control::ControllerDesign d0 =
        control::design_controller(a.joint_input ? "inversion-joint" : "inversion", g, options_all);
    const control::InversionDesign& d = *d0.inversion;
    diag["plan_conditions"] = d.plan.conditions;
    diag["plan_condition_number"] = d.plan.condition_number;
    diag["plan_monomial_condition_number"] = d.plan.monomial_condition_number;
    diag["unstable_mode_residual"] = d.plan.unstable_mode_residual;
    diag["table_samples"] = static_cast<double>(d.u_table.size());
    if (a.joint_input) {
      diag["joint_kp"] = d.joint_gains.kp_n_m_per_rad;
      diag["joint_kv"] = d.joint_gains.kv_n_m_s_per_rad;
    }
    res.kind = d0.kind;
    res.controller = held(d.controller);
    res.motion_end_s = a.tf;
    res.default_duration_s = a.tf + 2.0;
  } else if (kind == "pf-imc") {
    control::ImcDesignOptions o;
    if (a.path != "smooth-step" && a.path != "arc")
      throw std::invalid_argument("path must be smooth-step or arc");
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
    options_all.pf_imc = o;
    const control::ControllerDesign d0 = control::design_controller("pf-imc", g, options_all);
    const control::ImcDesign& d = *d0.pf_imc;
    diag["care_residual"] = d.care_residual;
    diag["max_regulator_residual"] = d.max_regulator_residual;
    diag["speeds"] = static_cast<double>(d.speeds.size());
    res.kind = d0.kind;
    res.controller = held(d.controller);
    res.default_duration_s = 15.0;
    res.motion_end_s = a.path == "arc" ? 12.0 : 5.0;
  } else if (kind == "pf-normal") {
    if (!std::isfinite(a.yf) || !std::isfinite(a.tf))
      throw std::invalid_argument("pf-normal needs yf and tf");
    control::NormalFormDesignOptions o;
    o.task.tf_s = a.tf;
    o.task.yf = a.yf;
    o.task.y0 = a.y0;
    o.sample_period_s = a.ts;
    o.chain_pole_rad_s = a.chain_pole;
    o.zero_dynamics_min_decay_rad_s = a.zd_min_decay;
    o.leader_pole_rad_s = a.leader_pole;
    o.leader_horizon_s = a.leader_horizon;
    o.leader_weight = a.leader_weight;
    o.min_speed = a.min_speed;
    o.max_speed = a.max_path_speed;
    o.observer.tip_weights = tip_weights(params);
    options_all.pf_normal = o;
    const control::ControllerDesign d0 = control::design_controller("pf-normal", g, options_all);
    const control::NormalFormDesign& d = *d0.pf_normal;
    diag["relative_degree"] = d.scb.relative_degree;
    diag["unstable_zeros"] = d.unstable_zeros;
    diag["leader_zeros"] = d.leader_zeros;
    diag["beta"] = d.scb.beta;
    diag["plan_conditions"] = d.plan.conditions;
    diag["plan_condition_number"] = d.plan.condition_number;
    diag["path_table_rows"] = static_cast<double>(d.path_table.rows());
    res.kind = d0.kind;
    res.controller = held(d.controller);
    res.motion_end_s = a.tf;
    res.default_duration_s = a.tf + 2.0;
  } else {
    // The library's message names the known kinds.
    control::design_controller(kind, g, options_all);
    throw std::invalid_argument("unknown design '" + kind + "'");
  }
  return res;
}

std::string controller_yaml(const control::Controller& c) {
  datasets::YamlWriter w;
  control::YamlRecordWriter<datasets::YamlWriter> rec(w);
  c.save(rec);
  return w.str();
}

struct ClosedLoopResult {
  control::ClosedLoopReport report;
  double motion_end_s = 0.0, vibration_grace_s = 0.0, duration_s = 0.0;
};

ClosedLoopResult closed_loop(const ControllerPtr& c, const model::PhysicalParams& rig,
                             double duration_s, double motion_end_s,
                             const std::string& integrator) {
  if (!c) throw std::invalid_argument("simulate_closed_loop: no controller");
  model::SimulatorOptions so;
  so.sample_period_s = c->sample_period_s();
  so.method = integrator.empty() ? model::kDefaultIntegrator : model::parse_integrator(integrator);
  model::Simulator sim(rig, so);
  control::ClosedLoopOptions co;
  co.duration_s = duration_s;
  co.motion_end_s = motion_end_s;
  ClosedLoopResult r;
  r.report = control::run_closed_loop(*c, sim, co);
  r.motion_end_s = motion_end_s;
  r.vibration_grace_s = co.vibration_grace_s;
  r.duration_s = duration_s;
  return r;
}

}  // namespace

void bind_control(py::module_& m) {
  py::class_<model::PhysicalParams>(m, "PhysicalParams",
                                    "Rig parameters (a preset or a parameter file).")
      .def_readonly("beam_length_m", &model::PhysicalParams::beam_length_m)
      .def_readonly("hub_radius_m", &model::PhysicalParams::hub_radius_m)
      .def_readonly("gauge_positions_m", &model::PhysicalParams::gauge_positions_m)
      .def("tip_reach_m", &model::PhysicalParams::tip_reach_m);
  m.def(
      "physical_params",
      [](const std::string& preset, const std::string& params_file) {
        return params_file.empty() ? model::preset(preset) : datasets::load_params(params_file);
      },
      py::arg("preset") = std::string(model::kDefaultPreset), py::arg("params") = std::string(),
      "Rig parameters of a preset (ist, ist-rig) or of a parameter file.");
  m.def("preset_names", &model::preset_names);

  py::class_<control::Controller, ControllerPtr>(m, "Controller",
                                                 "A designed controller, as `flexid design` "
                                                 "writes it and `flexid rig run` runs it.")
      .def_property_readonly("type", &control::Controller::type)
      .def_property_readonly("description", &control::Controller::description)
      .def_property_readonly("sample_period_s", &control::Controller::sample_period_s)
      .def_property_readonly("gains", &control::Controller::gains)
      .def("to_yaml", &controller_yaml, "The controller file's text.")
      .def(
          "save",
          [](const control::Controller& c, const std::string& path, bool overwrite) {
            datasets::YamlWriter w;
            control::YamlRecordWriter<datasets::YamlWriter> rec(w);
            c.save(rec);
            w.save(path, overwrite);
          },
          py::arg("path"), py::arg("overwrite") = false,
          "Writes the controller file (what `flexid design --out` writes).");
  m.def(
      "load_controller",
      [](const std::string& path, double period_s) -> ControllerPtr {
        return ControllerPtr(rig::load_controller(path, period_s));
      },
      py::arg("path"), py::arg("sample_period_s") = 1e-3,
      "Reads a controller file (`flexid design --out`, or the rig's open-loop / joint-pd).");
  m.def("controller_kinds", &control::controller_kinds);

  py::class_<DesignResult>(m, "_DesignResult")
      .def_readonly("kind", &DesignResult::kind)
      .def_readonly("controller", &DesignResult::controller)
      .def_readonly("motion_end_s", &DesignResult::motion_end_s)
      .def_readonly("default_duration_s", &DesignResult::default_duration_s)
      .def_readonly("notes", &DesignResult::notes)
      .def_readonly("diagnostics", &DesignResult::diagnostics)
      .def_readonly("rig", &DesignResult::rig)
      .def_readonly("sample_period_s", &DesignResult::sample_period_s);
  m.def("_design", &design, py::arg("kind"), py::arg("model"), py::arg("options"),
        py::arg("where"));

  py::class_<ClosedLoopResult>(m, "_ClosedLoopResult")
      .def_property_readonly("rms_error_m",
                             [](const ClosedLoopResult& r) { return r.report.rms_error_m; })
      .def_property_readonly("peak_error_m",
                             [](const ClosedLoopResult& r) { return r.report.peak_error_m; })
      .def_property_readonly("l2_error",
                             [](const ClosedLoopResult& r) { return r.report.l2_error; })
      .def_property_readonly("stationary_error_m",
                             [](const ClosedLoopResult& r) { return r.report.stationary_error_m; })
      .def_property_readonly(
          "residual_vibration_m",
          [](const ClosedLoopResult& r) { return r.report.residual_vibration_m; })
      .def_property_readonly("peak_torque_n_m",
                             [](const ClosedLoopResult& r) { return r.report.peak_torque_n_m; })
      .def_property_readonly("settling_time_s",
                             [](const ClosedLoopResult& r) { return r.report.settling_time_s; })
      .def_property_readonly("final_gamma",
                             [](const ClosedLoopResult& r) { return r.report.final_gamma; })
      .def_property_readonly("log", [](const ClosedLoopResult& r) { return r.report.log; })
      .def_property_readonly("fault", [](const ClosedLoopResult& r) { return r.report.fault; })
      .def_readonly("motion_end_s", &ClosedLoopResult::motion_end_s)
      .def_readonly("vibration_grace_s", &ClosedLoopResult::vibration_grace_s)
      .def_readonly("duration_s", &ClosedLoopResult::duration_s);
  m.def("_closed_loop", &closed_loop, py::call_guard<py::gil_scoped_release>(),
        py::arg("controller"), py::arg("rig"), py::arg("duration_s"), py::arg("motion_end_s"),
        py::arg("integrator"));

  m.def(
      "_simulate",
      [](const std::string& input, double duration, const std::string& out,
         const std::string& preset, const std::string& params_file, double ts, int elements,
         std::uint64_t seed, double velocity_filter_hz, const std::string& integrator, bool force) {
        datasets::ExperimentOptions o;
        if (params_file.empty()) {
          o.preset = preset;
          o.params = model::preset(preset);
        } else {
          o.preset.clear();
          o.params = datasets::load_params(params_file);
        }
        o.input = input;
        o.duration_s = duration;
        o.sample_period_s = ts;
        o.elements = elements;
        o.seed = seed;
        o.velocity_filter_hz = velocity_filter_hz;
        if (!integrator.empty()) o.integrator = model::parse_integrator(integrator);
        datasets::LogWriterOptions w;
        w.overwrite = force;
        const datasets::ExperimentSummary s = datasets::run_experiment(o, out, w);
        py::dict d;
        d["samples"] = s.samples;
        d["max_abs_tip_deflection_m"] = s.max_abs_tip_deflection_m;
        d["max_abs_torque_n_m"] = s.max_abs_torque_n_m;
        d["saturated_samples"] = s.saturated_samples;
        d["wall_time_s"] = s.wall_time_s;
        return d;
      },
      py::arg("input"), py::arg("duration"), py::arg("out"), py::arg("preset"), py::arg("params"),
      py::arg("ts"), py::arg("elements"), py::arg("seed"), py::arg("velocity_filter_hz"),
      py::arg("integrator"), py::arg("force"));
}

}  // namespace flexid::python
