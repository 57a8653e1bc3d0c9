// The scenario file: schema, parsing and validation (docs/scenarios.md).
#include "flexid/studies/scenario_file.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "flexid/control/controller_design.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/model/params.hpp"
#include "internal.hpp"

namespace flexid::studies {

namespace detail {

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

}  // namespace detail

namespace {

using detail::spread_members;
// Runs per scenario: 1e9 was accepted (2e9 runs, "forever"); 1e5 is hours of campaign already.
constexpr int kMaxRepetitions = 100000;

using datasets::YamlReader;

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
  if (task.has("tip_final_m")) {
    // One spelling with design's task files and --yf (issue 21); an old file is told the new key.
    throw std::invalid_argument(task.where("tip_final_m") +
                                ": renamed yf_m (the final tip position [m], as in design task "
                                "files and `flexid design --yf`)");
  }
  require_known_keys(task, {"yf_m", "tf_s", "duration_s", "path"});
  require_keys(task, {"yf_m", "tf_s", "duration_s"});
  f.task.yf_m = finite(task, "yf_m");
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
    if (std::abs(f.task.yf_m) > reach) {
      throw std::invalid_argument(task.where("yf_m") + ": " + std::to_string(f.task.yf_m) +
                                  " m is beyond the arm's reach: |yf_m| <= " +
                                  std::to_string(reach) + " m (half a turn of the plant's arm)");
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

}  // namespace flexid::studies
