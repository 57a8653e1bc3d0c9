#include "flexid/datasets/params_io.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>

#include "flexid/datasets/model_file.hpp"

namespace flexid::datasets {

const std::vector<std::string>& params_keys() {
  static const std::vector<std::string> keys = {
      "beam_length_m",
      "beam_width_m",
      "beam_height_m",
      "beam_density_kg_m3",
      "youngs_modulus_pa",
      "hub_radius_m",
      "hub_inertia_kg_m2",
      "tip_mass_kg",
      "tip_inertia_kg_m2",
      "damping_model",
      "modal_damping_ratios",
      "rayleigh_mass_coefficient_per_s",
      "rayleigh_stiffness_coefficient_s",
      "joint_viscous_friction_n_m_s_per_rad",
      "joint_coulomb_friction_n_m",
      "joint_static_friction_n_m",
      "torque_limit_n_m",
      "gauge_positions_m",
  };
  return keys;
}

model::PhysicalParams read_params(const YamlReader& in) {
  const auto& known = params_keys();
  for (const auto& k : in.keys()) {
    if (std::find(known.begin(), known.end(), k) == known.end()) {
      std::string msg = in.where(k) + ": unknown parameter key '" + k + "'";
      const std::string near = closest_key(k, known);
      msg += near.empty() ? " (see docs/log-format.md for the parameter keys)"
                          : " (did you mean '" + near + "'?)";
      throw std::invalid_argument(msg);
    }
  }
  for (const auto& k : known) {
    if (!in.has(k)) {
      throw std::invalid_argument(in.where(k) + ": missing parameter key '" + k + "'");
    }
  }
  model::PhysicalParams p;
  p.beam_length_m = in.number("beam_length_m");
  p.beam_width_m = in.number("beam_width_m");
  p.beam_height_m = in.number("beam_height_m");
  p.beam_density_kg_m3 = in.number("beam_density_kg_m3");
  p.youngs_modulus_pa = in.number("youngs_modulus_pa");
  p.hub_radius_m = in.number("hub_radius_m");
  p.hub_inertia_kg_m2 = in.number("hub_inertia_kg_m2");
  p.tip_mass_kg = in.number("tip_mass_kg");
  p.tip_inertia_kg_m2 = in.number("tip_inertia_kg_m2");
  const std::string damping = in.text("damping_model");
  if (damping == "modal") {
    p.damping_model = model::DampingModel::kModal;
  } else if (damping == "rayleigh") {
    p.damping_model = model::DampingModel::kRayleigh;
  } else {
    throw std::invalid_argument(
        in.where("damping_model") +
        ": parameter 'damping_model': expected 'modal' or 'rayleigh', got '" + damping + "'");
  }
  p.modal_damping_ratios = in.numbers("modal_damping_ratios");
  p.rayleigh_mass_coefficient_per_s = in.number("rayleigh_mass_coefficient_per_s");
  p.rayleigh_stiffness_coefficient_s = in.number("rayleigh_stiffness_coefficient_s");
  p.joint_viscous_friction_n_m_s_per_rad = in.number("joint_viscous_friction_n_m_s_per_rad");
  p.joint_coulomb_friction_n_m = in.number("joint_coulomb_friction_n_m");
  p.joint_static_friction_n_m = in.number("joint_static_friction_n_m");
  p.torque_limit_n_m = in.number("torque_limit_n_m");
  p.gauge_positions_m = in.numbers("gauge_positions_m");
  try {
    model::validate(p);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(in.where() + ": " + e.what());
  }
  // A file's values must also be physically sane (docs/log-format.md, "Parameter files"):
  // generous for any lab arm, but a beam of 1e9 m is a typo, not a rig. (The model itself
  // takes extreme values: tests reach the clamped-hub and rigid limits with them.)
  const auto range = [&](const char* key, double v, double hi, const char* unit) {
    if (!(v <= hi)) {
      std::ostringstream e;
      e << in.where(key) << ": expected at most " << hi << " " << unit << " for a lab rig, got "
        << v;
      throw std::invalid_argument(e.str());
    }
  };
  range("beam_length_m", p.beam_length_m, 20.0, "m");
  range("beam_width_m", p.beam_width_m, 1.0, "m");
  range("beam_height_m", p.beam_height_m, 1.0, "m");
  range("beam_density_kg_m3", p.beam_density_kg_m3, 1e5, "kg/m^3");
  range("youngs_modulus_pa", p.youngs_modulus_pa, 1e13, "Pa");
  range("hub_radius_m", p.hub_radius_m, 10.0, "m");
  range("hub_inertia_kg_m2", p.hub_inertia_kg_m2, 1e4, "kg m^2");
  range("tip_mass_kg", p.tip_mass_kg, 1e4, "kg");
  range("tip_inertia_kg_m2", p.tip_inertia_kg_m2, 1e4, "kg m^2");
  range("rayleigh_mass_coefficient_per_s", p.rayleigh_mass_coefficient_per_s, 1e4, "1/s");
  range("rayleigh_stiffness_coefficient_s", p.rayleigh_stiffness_coefficient_s, 1.0, "s");
  range("joint_viscous_friction_n_m_s_per_rad", p.joint_viscous_friction_n_m_s_per_rad, 1e4,
        "N m s/rad");
  range("joint_coulomb_friction_n_m", p.joint_coulomb_friction_n_m, 1e4, "N m");
  range("joint_static_friction_n_m", p.joint_static_friction_n_m, 1e4, "N m");
  // 1e12 N m is what refine writes for "no amplifier limit" (logged torques are limited).
  range("torque_limit_n_m", p.torque_limit_n_m, 1e12, "N m");
  return p;
}

void write_params(YamlWriter& out, const model::PhysicalParams& p, std::string_view key) {
  model::validate(p);
  if (!key.empty()) out.begin_map(key);
  out.write("beam_length_m", p.beam_length_m);
  out.write("beam_width_m", p.beam_width_m);
  out.write("beam_height_m", p.beam_height_m);
  out.write("beam_density_kg_m3", p.beam_density_kg_m3);
  out.write("youngs_modulus_pa", p.youngs_modulus_pa);
  out.write("hub_radius_m", p.hub_radius_m);
  out.write("hub_inertia_kg_m2", p.hub_inertia_kg_m2);
  out.write("tip_mass_kg", p.tip_mass_kg);
  out.write("tip_inertia_kg_m2", p.tip_inertia_kg_m2);
  out.write("damping_model", p.damping_model == model::DampingModel::kModal ? "modal" : "rayleigh");
  out.write("modal_damping_ratios", p.modal_damping_ratios);
  out.write("rayleigh_mass_coefficient_per_s", p.rayleigh_mass_coefficient_per_s);
  out.write("rayleigh_stiffness_coefficient_s", p.rayleigh_stiffness_coefficient_s);
  out.write("joint_viscous_friction_n_m_s_per_rad", p.joint_viscous_friction_n_m_s_per_rad);
  out.write("joint_coulomb_friction_n_m", p.joint_coulomb_friction_n_m);
  out.write("joint_static_friction_n_m", p.joint_static_friction_n_m);
  out.write("torque_limit_n_m", p.torque_limit_n_m);
  out.write("gauge_positions_m", p.gauge_positions_m);
  if (!key.empty()) out.end_map();
}

model::PhysicalParams load_params(const std::string& path) {
  const YamlReader doc = YamlReader::open(path);
  if (doc.is_text("format") && doc.text("format") == "flexid-model") {
    // A physical model file (flexid model, flexid refine) holds its parameters under physical.
    const ModelFile m = read_model_file(doc);
    if (m.kind != ModelKind::kPhysical) {
      throw std::invalid_argument(path + ": a " + to_string(m.kind) +
                                  " model holds no physical parameters (expected a parameter "
                                  "file or a physical model file)");
    }
    return m.params;
  }
  return read_params(doc);
}

void save_params(const std::string& path, const model::PhysicalParams& p, bool overwrite) {
  YamlWriter w;
  write_params(w, p);
  w.save(path, overwrite);
}

}  // namespace flexid::datasets
