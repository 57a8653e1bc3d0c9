// refine()'s free parameters: names, scaling (z), bounds, and writing them into the params.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "flexid/ident/refine.hpp"
#include "refine_internal.hpp"

namespace flexid::ident {
namespace {

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t");
  const auto e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

double damping_at(const model::PhysicalParams& p, int i) {
  const auto& z = p.modal_damping_ratios;
  if (z.empty()) return 0.0;
  return i < static_cast<int>(z.size()) ? z[i] : z.back();
}

std::string known_names(int gauges, int modes) {
  std::string s;
  for (const auto& n : refine_parameter_names(gauges, modes)) s += (s.empty() ? "" : ", ") + n;
  return s;
}

}  // namespace

namespace detail {

// "gauge2_gain" -> 1 (0-based) with suffix "_gain"; -1 when not of that form.
int gauge_number(const std::string& name, const std::string& suffix) {
  if (name.rfind("gauge", 0) != 0 || name.size() <= 5 + suffix.size()) return -1;
  if (name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) return -1;
  const std::string digits = name.substr(5, name.size() - 5 - suffix.size());
  if (digits.empty() || !std::all_of(digits.begin(), digits.end(), ::isdigit)) return -1;
  const int n = std::stoi(digits);
  return n >= 1 ? n - 1 : -1;
}

std::vector<double> with_default(std::vector<double> v, std::size_t n, double fill) {
  if (v.size() > n) v.resize(n);
  while (v.size() < n) v.push_back(fill);
  return v;
}

Spec make_spec(const std::string& raw, const model::PhysicalParams& p, const RefineOptions& o,
               int gauges, int modes) {
  const std::string name = trim(raw);
  Spec s;
  s.name = name;
  auto positive = [&](Kind k, std::string unit, double start) {
    s.kind = k;
    s.unit = std::move(unit);
    s.start = start;
    s.log_scale = start > 0.0;
    s.typical = start > 0.0 ? start : 1.0;
    s.lower = start > 0.0 ? start / 10.0 : 0.0;
    s.upper = start > 0.0 ? start * 10.0 : kInf;
  };
  auto non_negative = [&](Kind k, std::string unit, double start, double typical) {
    s.kind = k;
    s.unit = std::move(unit);
    s.start = start;
    s.log_scale = false;
    s.typical = start > 0.0 ? start : typical;
    s.lower = 0.0;
  };
  if (name == "youngs_modulus_pa" || name == "beam_density_kg_m3") {
    // Not aliases: EI and rhoA are in N m^2 and kg/m, as every summary prints them, so a bound
    // given under the PhysicalParams name (in Pa or kg/m^3) would be read in the wrong unit.
    throw std::invalid_argument(
        "refine: '" + name + "' is refined as " +
        (name[0] == 'y' ? std::string("EI (flexural rigidity E I, N m^2)")
                        : std::string("rhoA (mass per length rho A, kg/m)")) +
        " with the beam's geometry fixed; name it so, with bounds in that unit");
  }
  if (name == "EI") {
    positive(Kind::kFlexuralRigidity, "N m^2", p.flexural_rigidity_n_m2());
  } else if (name == "rhoA") {
    positive(Kind::kMassPerLength, "kg/m", p.mass_per_length_kg_m());
  } else if (name == "hub_inertia" || name == "hub_inertia_kg_m2") {
    s.name = "hub_inertia";
    positive(Kind::kHubInertia, "kg m^2", p.hub_inertia_kg_m2);
    if (s.start == 0.0) s.typical = 1e-3;
  } else if (name == "viscous_friction" || name == "joint_viscous_friction_n_m_s_per_rad") {
    s.name = "viscous_friction";
    non_negative(Kind::kViscous, "N m s/rad", p.joint_viscous_friction_n_m_s_per_rad, 1e-3);
  } else if (name == "coulomb_friction" || name == "joint_coulomb_friction_n_m") {
    s.name = "coulomb_friction";
    non_negative(Kind::kCoulomb, "N m", p.joint_coulomb_friction_n_m, 1e-3);
  } else if (name == "static_friction" || name == "joint_static_friction_n_m") {
    s.name = "static_friction";
    non_negative(Kind::kStatic, "N m", p.joint_static_friction_n_m, 1e-3);
  } else if (name == "tip_mass" || name == "tip_mass_kg") {
    s.name = "tip_mass";
    non_negative(Kind::kTipMass, "kg", p.tip_mass_kg, 1e-2);
  } else if (name == "torque_gain") {
    positive(Kind::kTorqueGain, "-", o.torque_gain);
  } else if (name.rfind("zeta", 0) == 0 && name.size() > 4 &&
             std::all_of(name.begin() + 4, name.end(), ::isdigit)) {
    const int i = std::stoi(name.substr(4)) - 1;
    if (p.damping_model != model::DampingModel::kModal) {
      throw std::invalid_argument("refine: parameter '" + name +
                                  "' needs damping_model modal (the start parameters use Rayleigh "
                                  "damping)");
    }
    if (i < 0 || i >= modes) {
      throw std::invalid_argument("refine: parameter '" + name + "': the model has " +
                                  std::to_string(modes) + " flexible modes (zeta1..zeta" +
                                  std::to_string(modes) + ")");
    }
    non_negative(Kind::kZeta, "-", damping_at(p, i), 0.01);
    s.index = i;
    s.upper = 0.99;
  } else if (int g = gauge_number(name, "_gain"); g >= 0) {
    if (g >= gauges)
      throw std::invalid_argument("refine: parameter '" + name + "': only " +
                                  std::to_string(gauges) + " gauges");
    positive(Kind::kGaugeGain, "-", with_default(o.gauge_gain, gauges, 1.0)[g]);
    if (s.start <= 0.0)
      throw std::invalid_argument("refine: start gain of '" + name + "' must be > 0");
    s.index = g;
  } else if (int g2 = gauge_number(name, "_offset"); g2 >= 0) {
    if (g2 >= gauges)
      throw std::invalid_argument("refine: parameter '" + name + "': only " +
                                  std::to_string(gauges) + " gauges");
    s.kind = Kind::kGaugeOffset;
    s.unit = "1/m";
    s.index = g2;
    s.start = with_default(o.gauge_offset_per_m, gauges, 0.0)[g2];
    s.log_scale = false;
    s.typical = std::max(std::abs(s.start), 1e-3);
  } else {
    throw std::invalid_argument("refine: unknown parameter '" + name +
                                "' (known: " + known_names(gauges, modes) + ")");
  }
  for (const auto& b : o.bounds) {
    if (trim(b.name) != name && trim(b.name) != s.name) continue;
    if (!(b.lower <= b.upper)) {
      throw std::invalid_argument("refine: bounds of '" + name + "': lower > upper");
    }
    s.lower = b.lower;
    s.upper = b.upper;
  }
  if (s.log_scale && s.lower < 0.0) s.lower = 0.0;
  if (!(s.start >= s.lower && s.start <= s.upper)) {
    std::ostringstream m;
    m << "refine: start value " << s.start << " of '" << name << "' is outside its bounds ["
      << s.lower << ", " << s.upper << "]";
    throw std::invalid_argument(m.str());
  }
  s.z_lower = s.to_z(s.lower);
  s.z_upper = s.to_z(s.upper);
  return s;
}

void apply(const std::vector<Spec>& specs, const Eigen::Ref<const Eigen::VectorXd>& z,
           model::PhysicalParams& p, RefineCalibration& c) {
  const double coulomb0 = p.joint_coulomb_friction_n_m, static0 = p.joint_static_friction_n_m;
  bool static_free = false, coulomb_free = false;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const Spec& s = specs[i];
    const double v = s.value(z(static_cast<Eigen::Index>(i)));
    switch (s.kind) {
      case Kind::kFlexuralRigidity:  // EI = E I with I fixed by the beam's geometry
        p.youngs_modulus_pa = v / p.second_moment_of_area_m4();
        break;
      case Kind::kMassPerLength:  // rho A with A fixed
        p.beam_density_kg_m3 = v / p.cross_section_area_m2();
        break;
      case Kind::kHubInertia:
        p.hub_inertia_kg_m2 = std::max(v, 0.0);
        break;
      case Kind::kZeta: {
        auto& zr = p.modal_damping_ratios;
        const double last = zr.empty() ? 0.0 : zr.back();
        while (static_cast<int>(zr.size()) <= s.index) zr.push_back(last);
        zr[s.index] = std::clamp(v, 0.0, 0.999);
        break;
      }
      case Kind::kViscous:
        p.joint_viscous_friction_n_m_s_per_rad = std::max(v, 0.0);
        break;
      case Kind::kCoulomb:
        p.joint_coulomb_friction_n_m = std::max(v, 0.0);
        coulomb_free = true;
        break;
      case Kind::kStatic:
        p.joint_static_friction_n_m = std::max(v, 0.0);
        static_free = true;
        break;
      case Kind::kTipMass:
        p.tip_mass_kg = std::max(v, 0.0);
        break;
      case Kind::kTorqueGain:
        c.torque_gain = v;
        break;
      case Kind::kGaugeGain:
        c.gauge_gain[s.index] = v;
        break;
      case Kind::kGaugeOffset:
        c.gauge_offset_per_m[s.index] = v;
        break;
    }
  }
  // The break-away level keeps its ratio to the Coulomb level (0 means "equal to Coulomb").
  if (coulomb_free && !static_free && static0 > 0.0 && coulomb0 > 0.0) {
    p.joint_static_friction_n_m = static0 * p.joint_coulomb_friction_n_m / coulomb0;
  }
  if (p.joint_static_friction_n_m > 0.0 &&
      p.joint_static_friction_n_m < p.joint_coulomb_friction_n_m) {
    p.joint_static_friction_n_m = p.joint_coulomb_friction_n_m;
  }
}

}  // namespace detail

std::vector<std::string> refine_parameter_names(int gauges, int damped_modes) {
  std::vector<std::string> n = {"EI", "rhoA", "hub_inertia"};
  for (int i = 1; i <= damped_modes; ++i) n.push_back("zeta" + std::to_string(i));
  for (const char* s :
       {"viscous_friction", "coulomb_friction", "static_friction", "tip_mass", "torque_gain"}) {
    n.emplace_back(s);
  }
  for (int g = 1; g <= gauges; ++g) {
    n.push_back("gauge" + std::to_string(g) + "_gain");
    n.push_back("gauge" + std::to_string(g) + "_offset");
  }
  return n;
}

}  // namespace flexid::ident
