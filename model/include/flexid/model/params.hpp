#pragma once
// Physical parameters of a single-link flexible manipulator, SI units in every name.
#include <cmath>
#include <string>
#include <string_view>
#include <vector>

namespace flexid::model {

enum class DampingModel { kModal, kRayleigh };

struct PhysicalParams {
  double beam_length_m = 0.5;
  double beam_width_m = 0.001;  ///< Thickness in the bending direction (seed Table 2.1 "width").
  double beam_height_m = 0.02;  ///< Extent out of the bending plane.
  double beam_density_kg_m3 = 7850.0;
  double youngs_modulus_pa = 209e9;
  double hub_radius_m = 0.075;
  /// Not in seed Table 2.1: 1.32e-3 kg m^2 reproduces the poles and zeros of seed eq. (3.16).
  double hub_inertia_kg_m2 = 1.32e-3;
  double tip_mass_kg = 0.0;
  double tip_inertia_kg_m2 = 0.0;

  DampingModel damping_model = DampingModel::kModal;
  /// Modal damping ratio per flexible mode, lowest first; the last value is used for the
  /// remaining modes; empty means undamped.
  std::vector<double> modal_damping_ratios;
  double rayleigh_mass_coefficient_per_s = 0.0;   ///< alpha in C = alpha M + beta K.
  double rayleigh_stiffness_coefficient_s = 0.0;  ///< beta.

  double joint_viscous_friction_n_m_s_per_rad = 0.0;
  double joint_coulomb_friction_n_m = 0.0;
  /// Break-away torque; 0 means equal to the Coulomb level.
  double joint_static_friction_n_m = 0.0;
  double torque_limit_n_m = 5.0;

  /// Strain-gauge positions measured along the beam from its root (seed sec. 2.2).
  std::vector<double> gauge_positions_m = {0.045, 0.18, 0.32};

  double cross_section_area_m2() const { return beam_width_m * beam_height_m; }
  double mass_per_length_kg_m() const { return beam_density_kg_m3 * cross_section_area_m2(); }
  double second_moment_of_area_m4() const {
    return beam_height_m * beam_width_m * beam_width_m * beam_width_m / 12.0;
  }
  double flexural_rigidity_n_m2() const { return youngs_modulus_pa * second_moment_of_area_m4(); }
  double beam_mass_kg() const { return mass_per_length_kg_m() * beam_length_m; }
  /// The largest tip target |y| a plan may ask for: the arc y = (r + L) theta (tip_m in
  /// docs/log-format.md) over half a turn of the joint. `design --yf` and scenario files check it.
  double tip_reach_m() const { return M_PI * (hub_radius_m + beam_length_m); }
  /// Rigid-body inertia about the joint: I_H + rho A ((r+L)^3 - r^3)/3 + tip terms.
  double rigid_inertia_kg_m2() const;
};

/// Names accepted by preset(): "ist" (seed Table 2.1, undamped, frictionless: the design model
/// behind seed eqs. (3.16) and (4.23)) and "ist-rig" (the same arm with the damping, joint
/// friction and torque limit of the simulated rig).
std::vector<std::string> preset_names();
/// The one default of every command and file that takes a preset: the rig as it is ("ist-rig");
/// "ist" is asked for by name where the seed's undamped design model is meant.
inline constexpr std::string_view kDefaultPreset = "ist-rig";
/// Throws std::invalid_argument naming the unknown preset and the known ones.
PhysicalParams preset(std::string_view name);

/// Throws std::invalid_argument naming the first bad parameter and what was expected.
void validate(const PhysicalParams& p);

}  // namespace flexid::model
