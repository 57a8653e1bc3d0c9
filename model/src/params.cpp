#include "flexid/model/params.hpp"

#include <cmath>
#include <stdexcept>

namespace flexid::model {
namespace {

void require(bool ok, const std::string& name, const std::string& expected, double value) {
  if (!ok) {
    throw std::invalid_argument("parameter '" + name + "': expected " + expected + ", got " +
                                std::to_string(value));
  }
}
void positive(const std::string& name, double v) {
  require(std::isfinite(v) && v > 0.0, name, "a finite number > 0", v);
}
void non_negative(const std::string& name, double v) {
  require(std::isfinite(v) && v >= 0.0, name, "a finite number >= 0", v);
}

}  // namespace

double PhysicalParams::rigid_inertia_kg_m2() const {
  const double r = hub_radius_m, l = beam_length_m, tip = r + l;
  return hub_inertia_kg_m2 + mass_per_length_kg_m() * (tip * tip * tip - r * r * r) / 3.0 +
         tip_mass_kg * tip * tip + tip_inertia_kg_m2;
}

std::vector<std::string> preset_names() { return {"ist", "ist-rig"}; }

PhysicalParams preset(std::string_view name) {
  PhysicalParams p;  // Defaults are seed Table 2.1 with I_H = 1.32e-3 kg m^2.
  if (name == "ist") return p;
  if (name == "ist-rig") {
    // The simulated IST rig: light structural damping, a harmonic drive's joint friction and the
    // amplifier's torque limit. The seed's rig (sec. 4.3, ch. 5) had much larger joint friction;
    // these values keep its identification experiments inside the model's validity.
    p.modal_damping_ratios = {0.01, 0.02};
    p.joint_viscous_friction_n_m_s_per_rad = 2e-3;
    p.joint_coulomb_friction_n_m = 5e-3;
    p.joint_static_friction_n_m = 6e-3;
    p.torque_limit_n_m = 2.0;
    return p;
  }
  std::string known;
  for (const auto& n : preset_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown preset '" + std::string(name) +
                              "' (known presets: " + known + ")");
}

void validate(const PhysicalParams& p) {
  positive("beam_length_m", p.beam_length_m);
  positive("beam_width_m", p.beam_width_m);
  positive("beam_height_m", p.beam_height_m);
  positive("beam_density_kg_m3", p.beam_density_kg_m3);
  positive("youngs_modulus_pa", p.youngs_modulus_pa);
  non_negative("hub_radius_m", p.hub_radius_m);
  non_negative("hub_inertia_kg_m2", p.hub_inertia_kg_m2);
  non_negative("tip_mass_kg", p.tip_mass_kg);
  non_negative("tip_inertia_kg_m2", p.tip_inertia_kg_m2);
  for (std::size_t i = 0; i < p.modal_damping_ratios.size(); ++i) {
    const double z = p.modal_damping_ratios[i];
    require(std::isfinite(z) && z >= 0.0 && z < 1.0,
            "modal_damping_ratios[" + std::to_string(i) + "]", "a ratio in [0, 1)", z);
  }
  non_negative("rayleigh_mass_coefficient_per_s", p.rayleigh_mass_coefficient_per_s);
  non_negative("rayleigh_stiffness_coefficient_s", p.rayleigh_stiffness_coefficient_s);
  non_negative("joint_viscous_friction_n_m_s_per_rad", p.joint_viscous_friction_n_m_s_per_rad);
  non_negative("joint_coulomb_friction_n_m", p.joint_coulomb_friction_n_m);
  non_negative("joint_static_friction_n_m", p.joint_static_friction_n_m);
  if (p.joint_static_friction_n_m > 0.0) {
    require(p.joint_static_friction_n_m >= p.joint_coulomb_friction_n_m,
            "joint_static_friction_n_m", "0 or >= joint_coulomb_friction_n_m",
            p.joint_static_friction_n_m);
  }
  positive("torque_limit_n_m", p.torque_limit_n_m);
  for (std::size_t i = 0; i < p.gauge_positions_m.size(); ++i) {
    const double s = p.gauge_positions_m[i];
    require(std::isfinite(s) && s >= 0.0 && s <= p.beam_length_m,
            "gauge_positions_m[" + std::to_string(i) + "]",
            "a position along the beam in [0, beam_length_m = " + std::to_string(p.beam_length_m) +
                "] m",
            s);
  }
}

}  // namespace flexid::model
