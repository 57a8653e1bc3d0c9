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
#include "flexid/studies/design_task.hpp"
#include "flexid/studies/design_uncertainty.hpp"

namespace flexid::python {
namespace {

// pybind11 holds controllers as shared_ptr<Controller> (its holder cannot be to const); the
// library hands out shared_ptr<const Controller>, and nothing here mutates one.
using ControllerPtr = std::shared_ptr<control::Controller>;
ControllerPtr held(std::shared_ptr<const control::Controller> c) {
  return std::const_pointer_cast<control::Controller>(std::move(c));
}

/// The options of `flexid design KIND` (flag names without the dashes, - as _) and their
/// defaults: the command's own task aggregate.
using DesignArgs = studies::DesignTask;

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
      {"zd_min_decay", &a.zd_decay},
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

struct DesignResult {
  std::string kind;
  ControllerPtr controller;
  double motion_end_s = 0.0, default_duration_s = 5.0;
  std::vector<std::string> notes;
  std::map<std::string, double> diagnostics;
  model::PhysicalParams rig;  ///< What design --simulate simulates.
  double sample_period_s = 1e-3;
};

// `flexid design` up to the controller, without printing (studies/design_task.hpp); a model
// given as a file object or none (options["preset"]).
DesignResult design(std::string kind, const std::optional<datasets::ModelFile>& model_file,
                    const py::dict& options, const std::string& where_in) {
  DesignArgs a = design_args(options);
  a.kind = kind;
  const studies::DesignOutcome dz = studies::design_from_model(
      model_file ? &*model_file : nullptr, where_in.empty() ? "model" : where_in, a);
  DesignResult res;
  res.rig = dz.rig;
  res.sample_period_s = a.ts;
  res.notes = dz.model.notes;
  res.notes.insert(res.notes.end(), dz.notes.begin(), dz.notes.end());
  res.notes.insert(res.notes.end(), dz.warnings.begin(), dz.warnings.end());
  auto& diag = res.diagnostics;
  if (dz.design.inversion) {
    const control::InversionDesign& d = *dz.design.inversion;
    diag["plan_conditions"] = d.plan.conditions;
    diag["plan_condition_number"] = d.plan.condition_number;
    diag["plan_monomial_condition_number"] = d.plan.monomial_condition_number;
    diag["unstable_mode_residual"] = d.plan.unstable_mode_residual;
    diag["table_samples"] = static_cast<double>(d.u_table.size());
    if (dz.design.kind == "inversion-joint") {
      diag["joint_kp"] = d.joint_gains.kp_n_m_per_rad;
      diag["joint_kv"] = d.joint_gains.kv_n_m_s_per_rad;
    }
  } else if (dz.design.pf_imc) {
    const control::ImcDesign& d = *dz.design.pf_imc;
    diag["care_residual"] = d.care_residual;
    diag["max_regulator_residual"] = d.max_regulator_residual;
    diag["speeds"] = static_cast<double>(d.speeds.size());
  } else if (dz.design.pf_normal) {
    const control::NormalFormDesign& d = *dz.design.pf_normal;
    diag["relative_degree"] = d.scb.relative_degree;
    diag["unstable_zeros"] = d.unstable_zeros;
    diag["leader_zeros"] = d.leader_zeros;
    diag["beta"] = d.scb.beta;
    diag["plan_conditions"] = d.plan.conditions;
    diag["plan_condition_number"] = d.plan.condition_number;
    diag["path_table_rows"] = static_cast<double>(d.path_table.rows());
  }
  res.kind = dz.design.kind;
  res.controller = held(dz.controller);
  res.motion_end_s = dz.motion_end_s;
  res.default_duration_s = dz.default_duration_s;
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

  py::class_<studies::UncertainZero>(m, "_UncertainZero")
      .def_property_readonly("value",
                             [](const studies::UncertainZero& z) { return z.linearized.value; })
      .def_property_readonly(
          "covariance", [](const studies::UncertainZero& z) { return z.linearized.covariance; })
      .def_readonly("sampled_re_std", &studies::UncertainZero::sampled_re_std)
      .def_readonly("sampled_im_std", &studies::UncertainZero::sampled_im_std)
      .def_readonly("sampled", &studies::UncertainZero::sampled);
  py::class_<studies::DesignUncertainty>(m, "_DesignUncertainty")
      .def_readonly("signal", &studies::DesignUncertainty::signal)
      .def_readonly("time_s", &studies::DesignUncertainty::time_s)
      .def_readonly("nominal", &studies::DesignUncertainty::nominal)
      .def_readonly("mean", &studies::DesignUncertainty::mean)
      .def_readonly("std", &studies::DesignUncertainty::std_dev)
      .def_readonly("p2_5", &studies::DesignUncertainty::lower_2_5)
      .def_readonly("p97_5", &studies::DesignUncertainty::upper_97_5)
      .def_readonly("min", &studies::DesignUncertainty::minimum)
      .def_readonly("max", &studies::DesignUncertainty::maximum)
      .def_readonly("nominal_peak", &studies::DesignUncertainty::nominal_peak)
      .def_readonly("peak_mean", &studies::DesignUncertainty::peak_mean)
      .def_readonly("peak_std", &studies::DesignUncertainty::peak_std)
      .def_readonly("samples", &studies::DesignUncertainty::samples)
      .def_readonly("designed", &studies::DesignUncertainty::designed)
      .def_readonly("changed_unstable_zero_count",
                    &studies::DesignUncertainty::changed_unstable_zero_count)
      .def_readonly("unstable_zeros", &studies::DesignUncertainty::unstable_zeros)
      .def_readonly("failures", &studies::DesignUncertainty::failures);
  m.def(
      "_design_uncertainty",
      [](const std::string& kind, const datasets::ModelFile& file, const py::dict& options,
         const std::string& where, int samples, std::uint64_t seed) {
        DesignArgs a = design_args(options);
        a.kind = kind;
        studies::DesignUncertaintyOptions o;
        o.samples = samples;
        o.seed = seed;
        py::gil_scoped_release release;
        return studies::design_uncertainty(file, where.empty() ? "model" : where, a, o);
      },
      py::arg("kind"), py::arg("model"), py::arg("options"), py::arg("where"), py::arg("samples"),
      py::arg("seed"));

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
