// Output-error refinement of the physical parameters (refine.hpp, docs/refine.md).
#include "flexid/ident/refine.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <map>
#include <mutex>
#include <numbers>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "ceres_support.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::ident {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

enum class Kind {
  kYoungs,
  kDensity,
  kHubInertia,
  kZeta,
  kViscous,
  kCoulomb,
  kStatic,
  kTipMass,
  kTorqueGain,
  kGaugeGain,
  kGaugeOffset,
};

// One free parameter: its physical value is start * exp(z) (log scale, strictly positive
// parameters) or start + typical * z (linear scale, parameters that may be 0 or negative).
// Either way z is dimensionless and a unit change of z is a relative change of order one, so
// the scaled information matrix is well conditioned when the data determine the parameters.
struct Spec {
  std::string name, unit;
  Kind kind;
  int index = 0;  // zeta / gauge index
  bool log_scale = true;
  double start = 0.0, typical = 1.0;
  double lower = -kInf, upper = kInf;  // physical
  double z_lower = -kInf, z_upper = kInf;

  double value(double z) const { return log_scale ? start * std::exp(z) : start + typical * z; }
  double derivative(double z) const { return log_scale ? value(z) : typical; }
  double to_z(double v) const {
    if (log_scale) return v <= 0.0 ? -kInf : std::log(v / start);
    return (v - start) / typical;
  }
};

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t");
  const auto e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

// "gauge2_gain" -> 1 (0-based) with suffix "_gain"; -1 when not of that form.
int gauge_number(const std::string& name, const std::string& suffix) {
  if (name.rfind("gauge", 0) != 0 || name.size() <= 5 + suffix.size()) return -1;
  if (name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) return -1;
  const std::string digits = name.substr(5, name.size() - 5 - suffix.size());
  if (digits.empty() || !std::all_of(digits.begin(), digits.end(), ::isdigit)) return -1;
  const int n = std::stoi(digits);
  return n >= 1 ? n - 1 : -1;
}

double damping_at(const model::PhysicalParams& p, int i) {
  const auto& z = p.modal_damping_ratios;
  if (z.empty()) return 0.0;
  return i < static_cast<int>(z.size()) ? z[i] : z.back();
}

std::vector<double> with_default(std::vector<double> v, std::size_t n, double fill) {
  if (v.size() > n) v.resize(n);
  while (v.size() < n) v.push_back(fill);
  return v;
}

std::string known_names(int gauges, int modes) {
  std::string s;
  for (const auto& n : refine_parameter_names(gauges, modes)) s += (s.empty() ? "" : ", ") + n;
  return s;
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
  if (name == "EI" || name == "youngs_modulus_pa") {
    s.name = "EI";
    positive(Kind::kYoungs, "Pa (E)", p.youngs_modulus_pa);
  } else if (name == "rhoA" || name == "beam_density_kg_m3") {
    s.name = "rhoA";
    positive(Kind::kDensity, "kg/m^3 (rho)", p.beam_density_kg_m3);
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
      case Kind::kYoungs:
        p.youngs_modulus_pa = v;
        break;
      case Kind::kDensity:
        p.beam_density_kg_m3 = v;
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

// --- Logs --------------------------------------------------------------------------------------

double metadata_number(const datasets::Dataset& d, const std::string& key, double fallback) {
  const auto it = d.metadata.find(key);
  if (it == d.metadata.end() || it->second.empty()) return fallback;
  try {
    return std::stod(it->second);
  } catch (const std::exception&) {
    return fallback;
  }
}

std::vector<double> metadata_list(const datasets::Dataset& d, const std::string& key) {
  std::vector<double> v;
  const auto it = d.metadata.find(key);
  if (it == d.metadata.end()) return v;
  std::stringstream ss(it->second);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      v.push_back(std::stod(item));
    } catch (const std::exception&) {
      return {};
    }
  }
  return v;
}

struct PreparedLog {
  std::string name;
  int n = 0;
  double ts = 0.0;
  bool pd = false;
  Eigen::VectorXd input;    // applied torque [N m] or joint reference [rad]
  model::JointPdLoop loop;  // the PD joint loop of a joint-pd log (model/joint_loop.hpp)
  double half_count = 0.0;
  bool exact_encoder = false;
  double theta0 = 0.0;
  std::vector<int> gauge;  // per channel: -1 encoder, else gauge index
  std::vector<std::string> channels;
  Eigen::MatrixXd measured;  // n x channels
  Eigen::VectorXd weight;    // per channel, 1 / noise std
  Eigen::VectorXd signal_std;
  int offset = 0;  // first residual
};

PreparedLog prepare(const RefineLog& in, const model::PhysicalParams& p, int index) {
  PreparedLog L;
  L.name = in.name.empty() ? "log" + std::to_string(index + 1) : in.name;
  const auto& d = in.data;
  if (d.samples() < 2) {
    throw std::invalid_argument("refine: log '" + L.name +
                                "' is empty (it needs at least 2 samples, it has " +
                                std::to_string(d.samples()) + ")");
  }
  L.n = d.samples();
  L.ts = d.sample_period_s();
  auto need = [&](std::string_view col, const std::string& why) {
    if (!d.has(col)) {
      std::string present;
      for (const auto& c : d.names()) present += (present.empty() ? "" : ", ") + c;
      throw std::invalid_argument("refine: log '" + L.name + "' has no column '" +
                                  std::string(col) + "' (" + why + "; columns present: " + present +
                                  ")");
    }
  };
  RefineLoop loop = in.loop;
  if (loop == RefineLoop::kAuto) {
    const auto it = d.metadata.find("controller.type");
    loop = it != d.metadata.end() && it->second == "joint-pd" ? RefineLoop::kJointPd
                                                              : RefineLoop::kTorque;
  }
  L.pd = loop == RefineLoop::kJointPd;
  if (L.pd) {
    need(datasets::columns::kJointReference, "the PD joint loop is driven by the reference");
    L.input = d.column(datasets::columns::kJointReference);
    std::optional<model::JointPdGains> recorded;
    try {
      recorded = datasets::recorded_joint_loop(d.metadata);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("refine: log '" + L.name + "': " + e.what());
    }
    model::JointPdGains g = recorded.value_or(model::JointPdGains{kInf, kInf, 0.0});
    if (!std::isnan(in.kp_n_m_per_rad)) g.kp_n_m_per_rad = in.kp_n_m_per_rad;
    if (!std::isnan(in.kv_n_m_s_per_rad)) g.kv_n_m_s_per_rad = in.kv_n_m_s_per_rad;
    if (!std::isnan(in.velocity_filter_hz)) g.velocity_filter_hz = in.velocity_filter_hz;
    if (!std::isfinite(g.kp_n_m_per_rad) || !std::isfinite(g.kv_n_m_s_per_rad)) {
      throw std::invalid_argument("refine: log '" + L.name +
                                  "' is a joint-pd experiment without PD gains (metadata "
                                  "controller.gains.kp/kv, or set RefineLog::kp/kv)");
    }
    try {
      L.loop = model::JointPdLoop(g, L.ts);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("refine: log '" + L.name + "': " + e.what());
    }
  } else if (d.has(datasets::columns::kTorque)) {
    L.input = d.column(datasets::columns::kTorque);
  } else {
    need(datasets::columns::kTorqueCommand, "an open-loop log needs torque_Nm or torque_cmd_Nm");
    L.input = d.column(datasets::columns::kTorqueCommand);
  }
  const double cpr = std::isnan(in.encoder_counts_per_rev)
                         ? metadata_number(d, "sensors.encoder_counts_per_rev", 0.0)
                         : in.encoder_counts_per_rev;
  L.half_count = cpr > 0.0 ? std::numbers::pi / cpr : 0.0;

  std::vector<std::string> ch = in.channels;
  if (ch.empty()) {
    if (d.has(datasets::columns::kJointAngle)) ch.emplace_back(datasets::columns::kJointAngle);
    for (int g = 1; g <= static_cast<int>(p.gauge_positions_m.size()); ++g) {
      const std::string c = "gauge" + std::to_string(g) + "_per_m";
      if (d.has(c)) ch.push_back(c);
    }
    if (ch.empty()) {
      need(datasets::columns::kJointAngle, "no joint angle or gauge column to fit");
    }
  }
  const auto gauge_noise = metadata_list(d, "sensors.gauge_noise_std_per_m");
  const auto gauge_gain_meta = metadata_list(d, "sensors.gauge_gain");
  L.measured.resize(L.n, static_cast<Eigen::Index>(ch.size()));
  L.weight.resize(static_cast<Eigen::Index>(ch.size()));
  L.signal_std.resize(static_cast<Eigen::Index>(ch.size()));
  for (std::size_t c = 0; c < ch.size(); ++c) {
    int g = -1;
    if (ch[c] != datasets::columns::kJointAngle) {
      g = gauge_number(ch[c], "_per_m");
      if (g < 0) {
        throw std::invalid_argument("refine: log '" + L.name + "': channel '" + ch[c] +
                                    "' is neither joint_angle_rad nor gaugeN_per_m");
      }
      if (g >= static_cast<int>(p.gauge_positions_m.size())) {
        throw std::invalid_argument("refine: log '" + L.name + "': channel '" + ch[c] +
                                    "' has no position in gauge_positions_m (" +
                                    std::to_string(p.gauge_positions_m.size()) + " gauges)");
      }
    }
    need(ch[c], "requested channel");
    L.gauge.push_back(g);
    L.channels.push_back(ch[c]);
    const Eigen::VectorXd y = d.column(ch[c]);
    L.measured.col(static_cast<Eigen::Index>(c)) = y;
    const double sd = std::sqrt((y.array() - y.mean()).square().mean());
    L.signal_std(static_cast<Eigen::Index>(c)) = sd;
    double noise = 0.0;
    if (c < in.noise_std.size()) {
      noise = in.noise_std[c];
    } else if (g < 0 && cpr > 0.0) {
      noise = 2.0 * L.half_count / std::sqrt(12.0);  // uniform quantization error
    } else if (g >= 0 && g < static_cast<int>(gauge_noise.size()) && gauge_noise[g] > 0.0) {
      const double gain = g < static_cast<int>(gauge_gain_meta.size()) && gauge_gain_meta[g] != 0.0
                              ? gauge_gain_meta[g]
                              : 1.0;
      noise = gauge_noise[g] / std::abs(gain);
    }
    if (!(noise > 0.0)) noise = sd > 0.0 ? 0.01 * sd : 1.0;
    L.weight(static_cast<Eigen::Index>(c)) = 1.0 / noise;
  }
  // The rig starts at rest; under the PD loop the hub rests on average half a count above the
  // reading (the floor-quantizing encoder reads half a count low).
  const double enc0 =
      d.has(datasets::columns::kJointAngle) ? d.column(datasets::columns::kJointAngle)(0) : 0.0;
  L.theta0 =
      std::isnan(in.initial_angle_rad) ? enc0 + (L.pd ? L.half_count : 0.0) : in.initial_angle_rad;
  L.exact_encoder = in.exact_encoder;
  if (L.exact_encoder && !(cpr > 0.0)) {
    throw std::invalid_argument("refine: log '" + L.name +
                                "': exact_encoder needs encoder_counts_per_rev");
  }
  return L;
}

// Forward model of one log: samples x channels of predicted measurements.
void simulate_prepared(const model::PhysicalParams& p_in, const RefineCalibration& cal,
                       const PreparedLog& L, const model::SimulatorOptions& so_in,
                       Eigen::MatrixXd& out) {
  model::PhysicalParams p = p_in;
  const double limit = p.torque_limit_n_m;
  p.torque_limit_n_m = 1e12;  // logged torques are already limited; the PD loop clamps below
  model::SimulatorOptions so = so_in;
  so.sample_period_s = L.ts;
  model::Simulator sim(p, so);
  const auto& link = sim.link();
  model::SimState s0;
  s0.q = Eigen::VectorXd::Zero(link.dofs());
  s0.qdot = Eigen::VectorXd::Zero(link.dofs());
  s0.q(0) = L.theta0;
  sim.reset(s0);
  const int nc = static_cast<int>(L.channels.size());
  Eigen::MatrixXd rows(nc, link.dofs());
  Eigen::VectorXd gain(nc), offset(nc);
  for (int c = 0; c < nc; ++c) {
    const int g = L.gauge[c];
    if (g < 0) {
      rows.row(c) = link.hub_angle_row();
      gain(c) = 1.0;
      offset(c) = -L.half_count;
    } else {
      rows.row(c) = link.curvature_row(p.gauge_positions_m[g]);
      gain(c) = cal.gauge_gain[g];
      offset(c) = cal.gauge_offset_per_m[g];
    }
  }
  out.resize(L.n, nc);
  model::JointPdState pd;
  const double quantum = 2.0 * L.half_count;
  auto encoder = [&](double theta) {
    return L.exact_encoder ? std::floor(theta / quantum) * quantum : theta - L.half_count;
  };
  for (int k = 0; k < L.n; ++k) {
    const Eigen::VectorXd& q = sim.state().q;
    for (int c = 0; c < nc; ++c) {
      out(k, c) = L.gauge[c] < 0 ? encoder(q(0)) : gain(c) * rows.row(c).dot(q) + offset(c);
    }
    if (k + 1 == L.n) break;
    double applied = L.input(k);
    if (L.pd) {
      const double enc = encoder(q(0));
      if (k == 0) L.loop.reset(pd, enc);
      applied = std::clamp(L.loop.update(pd, enc, L.input(k)), -limit, limit);
    }
    sim.step(cal.torque_gain * applied);
  }
}

// Runs fn(i) for i in [0, count) on up to `threads` threads; rethrows the first exception.
void parallel_for(int count, int threads, const std::function<void(int)>& fn) {
  const int t = std::max(1, std::min(threads, count));
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex m;
  auto worker = [&] {
    for (int i = next++; i < count; i = next++) {
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(m);
        if (!error) error = std::current_exception();
        next = count;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < t; ++i) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace

// --- Problem -----------------------------------------------------------------------------------

struct RefineProblem::Impl {
  model::PhysicalParams start;
  RefineCalibration calibration0;
  std::vector<Spec> specs;
  std::vector<PreparedLog> logs;
  model::SimulatorOptions sim_options;
  int threads = 1;
  int residual_count = 0;
  mutable std::atomic<long> simulations{0};

  void assign(const Eigen::VectorXd& z, model::PhysicalParams& p, RefineCalibration& c) const {
    p = start;
    c = calibration0;
    apply(specs, z, p, c);
  }

  void residual_of(const Eigen::VectorXd& z, int log, Eigen::Ref<Eigen::VectorXd> r) const {
    model::PhysicalParams p;
    RefineCalibration c;
    assign(z, p, c);
    const PreparedLog& L = logs[log];
    Eigen::MatrixXd y;
    simulate_prepared(p, c, L, sim_options, y);
    ++simulations;
    for (Eigen::Index ch = 0; ch < y.cols(); ++ch) {
      r.segment(ch * L.n, L.n) = L.weight(ch) * (y.col(ch) - L.measured.col(ch));
    }
  }

  // Residuals at z (if r) and the central-difference Jacobian (if j): all simulations of all
  // logs and both step signs in one parallel batch.
  void evaluate(const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* j, double h) const {
    const int n = static_cast<int>(specs.size());
    const int points = (r ? 1 : 0) + (j ? 2 * n : 0);
    const int nl = static_cast<int>(logs.size());
    std::vector<Eigen::VectorXd> res(points, Eigen::VectorXd(residual_count));
    parallel_for(points * nl, threads, [&](int task) {
      const int point = task / nl, log = task % nl;
      Eigen::VectorXd zp = z;
      const int d = point - (r ? 1 : 0);
      if (d >= 0) zp(d / 2) += (d % 2 == 0 ? h : -h);
      const PreparedLog& L = logs[log];
      residual_of(zp, log, res[point].segment(L.offset, L.n * static_cast<int>(L.channels.size())));
    });
    if (r) *r = res[0];
    if (j) {
      j->resize(residual_count, n);
      const int b = r ? 1 : 0;
      for (int i = 0; i < n; ++i) j->col(i) = (res[b + 2 * i] - res[b + 2 * i + 1]) / (2.0 * h);
    }
  }
};

namespace {

std::unique_ptr<RefineProblem::Impl> make_impl(const model::PhysicalParams& start,
                                               const std::vector<RefineLog>& logs,
                                               const RefineOptions& o) {
  model::validate(start);
  if (logs.empty()) throw std::invalid_argument("refine: no logs given");
  auto impl = std::make_unique<RefineProblem::Impl>();
  impl->start = start;
  int elements = o.elements;
  if (elements <= 0) {
    elements = static_cast<int>(metadata_number(logs.front().data, "elements", 1.0));
    if (elements <= 0) elements = 1;
  }
  const int gauges = static_cast<int>(start.gauge_positions_m.size());
  const int modes = 2 * elements;
  impl->calibration0.torque_gain = o.torque_gain;
  impl->calibration0.gauge_gain = with_default(o.gauge_gain, gauges, 1.0);
  impl->calibration0.gauge_offset_per_m = with_default(o.gauge_offset_per_m, gauges, 0.0);
  if (!(o.torque_gain > 0.0)) throw std::invalid_argument("refine: torque_gain must be > 0");
  std::map<std::string, bool> seen;
  for (const auto& name : o.free) {
    Spec s = make_spec(name, start, o, gauges, modes);
    if (seen[s.name]) throw std::invalid_argument("refine: parameter '" + s.name + "' given twice");
    seen[s.name] = true;
    impl->specs.push_back(std::move(s));
  }
  if (impl->specs.empty()) throw std::invalid_argument("refine: no free parameters");
  int offset = 0;
  for (std::size_t i = 0; i < logs.size(); ++i) {
    if (logs[i].exact_encoder) {
      throw std::invalid_argument("refine: log '" + logs[i].name +
                                  "': exact_encoder is for simulate_log() only (the quantized "
                                  "prediction is piecewise constant in the parameters)");
    }
    PreparedLog L = prepare(logs[i], start, static_cast<int>(i));
    L.offset = offset;
    offset += L.n * static_cast<int>(L.channels.size());
    impl->logs.push_back(std::move(L));
  }
  impl->residual_count = offset;
  impl->sim_options.elements = elements;
  impl->sim_options.relative_tolerance = o.relative_tolerance;
  impl->sim_options.absolute_tolerance = o.absolute_tolerance;
  impl->sim_options.method = o.method;
  impl->threads = o.threads > 0 ? o.threads : std::max(1u, std::thread::hardware_concurrency());
  return impl;
}

// Caches the residuals and Jacobian at the last point, so that Ceres' per-residual blocks
// (needed for a per-sample robust loss) share one batch of simulations.
class Evaluator {
 public:
  Evaluator(const RefineProblem::Impl& p, double h) : p_(p), h_(h) {}

  bool ensure(const double* x, bool jacobian) {
    const int n = static_cast<int>(p_.specs.size());
    Eigen::Map<const Eigen::VectorXd> xv(x, n);
    if (!valid_ || xv != x_) {
      x_ = xv;
      valid_ = true;
      has_r_ = has_j_ = false;
      failed_ = false;
    }
    if (failed_) return false;
    try {
      const Eigen::VectorXd z = x_.array() - 1.0;
      if (!has_r_ && jacobian) {
        p_.evaluate(z, &r_, &j_, h_);
        has_r_ = has_j_ = true;
      } else if (!has_r_) {
        p_.evaluate(z, &r_, nullptr, h_);
        has_r_ = true;
      } else if (jacobian && !has_j_) {
        p_.evaluate(z, nullptr, &j_, h_);
        has_j_ = true;
      }
    } catch (const model::ValidityError& e) {
      failed_ = true;
      last_failure_ = e.what();
      return false;
    }
    return true;
  }
  double r(int i) const { return r_(i); }
  double j(int i, int k) const { return j_(i, k); }
  const std::string& last_failure() const { return last_failure_; }

 private:
  const RefineProblem::Impl& p_;
  double h_;
  Eigen::VectorXd x_, r_;
  Eigen::MatrixXd j_;
  bool valid_ = false, has_r_ = false, has_j_ = false, failed_ = false;
  std::string last_failure_;
};

class ResidualCost : public ceres::CostFunction {
 public:
  ResidualCost(Evaluator* e, int i, int n) : e_(e), i_(i), n_(n) {
    set_num_residuals(1);
    mutable_parameter_block_sizes()->push_back(n);
  }
  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const bool jac = jacobians != nullptr && jacobians[0] != nullptr;
    if (!e_->ensure(x[0], jac)) return false;
    residuals[0] = e_->r(i_);
    if (jac) {
      for (int k = 0; k < n_; ++k) jacobians[0][k] = e_->j(i_, k);
    }
    return true;
  }

 private:
  Evaluator* e_;
  int i_, n_;
};

class ProgressCallback : public ceres::IterationCallback {
 public:
  ProgressCallback(const RefineOptions& o, int pass, std::chrono::steady_clock::time_point t0)
      : o_(o), pass_(pass), t0_(t0) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (o_.progress) {
      RefineProgress p;
      p.pass = pass_;
      p.iteration = s.iteration;
      p.cost = s.cost;
      p.gradient_max_norm = s.gradient_max_norm;
      p.step_norm = s.step_norm;
      p.trust_region_radius = s.trust_region_radius;
      p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
      o_.progress(p);
    }
    return ceres::SOLVER_CONTINUE;
  }

 private:
  const RefineOptions& o_;
  int pass_;
  std::chrono::steady_clock::time_point t0_;
};

std::string format(double v, int precision = 6) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", precision, v);
  return b;
}

}  // namespace

RefineProblem::RefineProblem(const model::PhysicalParams& start, std::vector<RefineLog> logs,
                             const RefineOptions& options)
    : impl_(make_impl(start, logs, options)) {}
RefineProblem::~RefineProblem() = default;
RefineProblem::RefineProblem(RefineProblem&&) noexcept = default;
RefineProblem& RefineProblem::operator=(RefineProblem&&) noexcept = default;

int RefineProblem::parameters() const { return static_cast<int>(impl_->specs.size()); }
int RefineProblem::residuals() const { return impl_->residual_count; }
Eigen::VectorXd RefineProblem::physical(const Eigen::VectorXd& z) const {
  Eigen::VectorXd v(parameters());
  for (int i = 0; i < parameters(); ++i) v(i) = impl_->specs[i].value(z(i));
  return v;
}
Eigen::VectorXd RefineProblem::residual(const Eigen::VectorXd& z) const {
  Eigen::VectorXd r;
  impl_->evaluate(z, &r, nullptr, 0.0);
  return r;
}
Eigen::MatrixXd RefineProblem::jacobian(const Eigen::VectorXd& z, double h) const {
  Eigen::MatrixXd j;
  impl_->evaluate(z, nullptr, &j, h);
  return j;
}
void RefineProblem::evaluate(const Eigen::VectorXd& z, Eigen::VectorXd& r, Eigen::MatrixXd* j,
                             double h) const {
  impl_->evaluate(z, &r, j, h);
}

RefineLog make_refine_log(datasets::Dataset data, std::string name) {
  RefineLog l;
  l.data = std::move(data);
  l.name = std::move(name);
  return l;
}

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

std::pair<double, double> RefinedParameter::confidence_interval(double level) const {
  const double z = normal_quantile(1.0 - (1.0 - level) / 2.0);
  return {value - z * standard_deviation, value + z * standard_deviation};
}

const RefinedParameter& RefineResult::parameter(const std::string& name) const {
  for (const auto& p : parameters) {
    if (p.name == name) return p;
  }
  throw std::invalid_argument("refine result: no free parameter '" + name + "'");
}

Eigen::MatrixXd simulate_log(const model::PhysicalParams& p, const RefineCalibration& c,
                             const RefineLog& log, const RefineOptions& o) {
  model::validate(p);
  const int gauges = static_cast<int>(p.gauge_positions_m.size());
  RefineCalibration cal = c;
  cal.gauge_gain = with_default(cal.gauge_gain, gauges, 1.0);
  cal.gauge_offset_per_m = with_default(cal.gauge_offset_per_m, gauges, 0.0);
  const PreparedLog L = prepare(log, p, 0);
  model::SimulatorOptions so;
  so.elements = o.elements > 0
                    ? o.elements
                    : std::max(1, static_cast<int>(metadata_number(log.data, "elements", 1.0)));
  so.relative_tolerance = o.relative_tolerance;
  so.absolute_tolerance = o.absolute_tolerance;
  so.method = o.method;
  Eigen::MatrixXd y;
  simulate_prepared(p, cal, L, so, y);
  return y;
}

RefineResult refine(const model::PhysicalParams& start, const std::vector<RefineLog>& logs,
                    const RefineOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  auto impl_owner = make_impl(start, logs, o);
  RefineProblem::Impl& P = *impl_owner;
  const int n = static_cast<int>(P.specs.size());
  const int m = P.residual_count;
  if (m <= n) {
    throw std::invalid_argument("refine: " + std::to_string(m) + " residuals for " +
                                std::to_string(n) + " free parameters");
  }
  RefineResult out;
  out.report.method = "output error (nonlinear simulator, Ceres LM, central differences)";
  for (const auto& s : P.specs)
    out.report.structure += (out.report.structure.empty() ? "" : ",") + s.name;
  Eigen::VectorXd x = Eigen::VectorXd::Ones(n);  // x = 1 + z: relative parameter tolerance
  double initial_cost = -1.0;
  int iterations = 0;
  ceres::Solver::Summary summary;
  const int passes = o.reweight_channels ? 2 : 1;
  for (int pass = 1; pass <= passes; ++pass) {
    Evaluator ev(P, o.difference_step);
    ceres::Problem::Options po;
    ceres::Problem problem(po);
    problem.AddParameterBlock(x.data(), n);
    for (int i = 0; i < m; ++i) {
      ceres::LossFunction* loss = nullptr;
      if (o.loss == RobustLoss::kHuber) loss = new ceres::HuberLoss(o.loss_scale);
      if (o.loss == RobustLoss::kCauchy) loss = new ceres::CauchyLoss(o.loss_scale);
      problem.AddResidualBlock(new ResidualCost(&ev, i, n), loss, x.data());
    }
    for (int i = 0; i < n; ++i) {
      if (std::isfinite(P.specs[i].z_lower))
        problem.SetParameterLowerBound(x.data(), i, 1.0 + P.specs[i].z_lower);
      if (std::isfinite(P.specs[i].z_upper))
        problem.SetParameterUpperBound(x.data(), i, 1.0 + P.specs[i].z_upper);
    }
    ceres::Solver::Options so = detail::dense_lm_options(
        o.max_iterations, o.function_tolerance, o.parameter_tolerance, o.gradient_tolerance);
    ProgressCallback cb(o, pass, t0);
    so.callbacks.push_back(&cb);
    so.update_state_every_iteration = false;
    ceres::Solve(so, &problem, &summary);
    if (initial_cost < 0.0) initial_cost = summary.initial_cost;
    iterations += static_cast<int>(summary.iterations.size()) - 1;
    if (pass == passes) break;
    // Re-estimate each channel's noise level from its residual at this optimum.
    Eigen::VectorXd r;
    try {
      P.evaluate(x.array() - 1.0, &r, nullptr, 0.0);
    } catch (const model::ValidityError&) {
      break;
    }
    bool changed = false;
    for (auto& L : P.logs) {
      for (Eigen::Index c = 0; c < L.weight.size(); ++c) {
        const Eigen::VectorXd e = r.segment(L.offset + c * L.n, L.n) / L.weight(c);
        const double rms = std::sqrt(e.squaredNorm() / L.n);
        const double floor = 1e-9 * std::max(L.signal_std(c), 1e-300) + 1e-300;
        const double w = 1.0 / std::max(rms, floor);
        if (std::abs(w / L.weight(c) - 1.0) > 0.05) changed = true;
        L.weight(c) = w;
      }
    }
    if (!changed) break;
  }
  const Eigen::VectorXd z = x.array() - 1.0;

  // Covariance from the Jacobian at the optimum, scaled by the residual variance.
  Eigen::VectorXd r;
  Eigen::MatrixXd j;
  bool have_j = true;
  try {
    P.evaluate(z, &r, &j, o.difference_step);
  } catch (const model::ValidityError& e) {
    have_j = false;
    out.warnings.push_back(
        std::string("no covariance: the optimum is outside the model's validity: ") + e.what());
  }
  {
    model::PhysicalParams p;
    RefineCalibration c;
    P.assign(z, p, c);
    out.params = p;
    out.torque_gain = c.torque_gain;
    out.gauge_gain = c.gauge_gain;
    out.gauge_offset_per_m = c.gauge_offset_per_m;
  }
  out.residuals = m;
  out.residual_variance = have_j ? r.squaredNorm() / (m - n) : 0.0;
  out.covariance = Eigen::MatrixXd::Constant(n, n, std::numeric_limits<double>::quiet_NaN());
  out.correlation = out.covariance;
  out.weakest_direction = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd deriv(n);
  for (int i = 0; i < n; ++i) deriv(i) = P.specs[i].derivative(z(i));
  if (have_j) {
    out.information = j.transpose() * j;
    // Column-normalized information: its condition number measures collinearity only.
    Eigen::VectorXd d = out.information.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd normalized = d.asDiagonal() * out.information * d.asDiagonal();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(normalized);
    const Eigen::VectorXd lam = es.eigenvalues();
    const double lmax = std::max(lam.maxCoeff(), 1e-300);
    const double lmin = lam.minCoeff();
    out.condition_number = lmin > 0.0 ? lmax / lmin : kInf;
    Eigen::VectorXd w = d.asDiagonal() * es.eigenvectors().col(0);
    out.weakest_direction = w / w.norm();
    // Inverse with eigenvalues floored at 1e-14 lmax: an undetermined direction gets a huge
    // (not infinite) variance, so the correlations still show which parameters it couples.
    Eigen::VectorXd inv = lam.unaryExpr([&](double l) { return 1.0 / std::max(l, 1e-14 * lmax); });
    const Eigen::MatrixXd cov_z =
        out.residual_variance * d.asDiagonal() *
        (es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose()) * d.asDiagonal();
    out.covariance = deriv.asDiagonal() * cov_z * deriv.asDiagonal();
    const Eigen::VectorXd sd = cov_z.diagonal().cwiseMax(0.0).cwiseSqrt();
    for (int a = 0; a < n; ++a) {
      for (int b = 0; b < n; ++b) out.correlation(a, b) = cov_z(a, b) / (sd(a) * sd(b));
    }
  }
  for (int i = 0; i < n; ++i) {
    const Spec& s = P.specs[i];
    RefinedParameter rp;
    rp.name = s.name;
    rp.unit = s.unit;
    rp.start = s.start;
    rp.value = s.value(z(i));
    rp.standard_deviation = have_j ? std::sqrt(std::max(out.covariance(i, i), 0.0)) : kInf;
    rp.lower = s.lower;
    rp.upper = s.upper;
    rp.at_bound = (std::isfinite(s.z_lower) && z(i) - s.z_lower < 1e-6) ||
                  (std::isfinite(s.z_upper) && s.z_upper - z(i) < 1e-6);
    out.parameters.push_back(rp);
  }

  // Identifiability report.
  if (have_j) {
    if (out.condition_number > o.condition_warning) {
      std::ostringstream w;
      w << "not identifiable: the information matrix is near-singular (condition number "
        << format(out.condition_number, 3) << "); the data do not determine the combination";
      for (int i = 0; i < n; ++i) {
        if (std::abs(out.weakest_direction(i)) > 0.05) {
          w << " " << (out.weakest_direction(i) >= 0 ? "+" : "-")
            << format(std::abs(out.weakest_direction(i)), 2)
            << (P.specs[i].log_scale ? " log " : " ") << P.specs[i].name;
        }
      }
      w << " (fix one of them, or add an experiment that separates them)";
      out.warnings.push_back(w.str());
      out.identifiable = false;
    }
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        if (std::abs(out.correlation(a, b)) > o.correlation_warning) {
          out.warnings.push_back("strongly correlated: " + P.specs[a].name + " and " +
                                 P.specs[b].name + " (correlation " +
                                 format(out.correlation(a, b), 4) + ")");
          out.identifiable = false;
        }
      }
    }
    for (const auto& p : out.parameters) {
      if (p.standard_deviation > std::abs(p.value)) {
        out.warnings.push_back("poorly determined: " + p.name + " = " + format(p.value) + " +- " +
                               format(p.standard_deviation, 3) +
                               " (standard deviation larger than the value)");
        out.identifiable = false;
      }
    }
  }
  for (const auto& p : out.parameters) {
    if (p.at_bound)
      out.warnings.push_back("at its bound: " + p.name + " = " + format(p.value) +
                             " (the standard deviation assumes an interior optimum)");
  }

  // Fit per channel (unweighted, measured units).
  if (have_j) {
    for (const auto& L : P.logs) {
      for (Eigen::Index c = 0; c < L.weight.size(); ++c) {
        ChannelFit f;
        f.log = L.name;
        f.channel = L.channels[c];
        f.samples = L.n;
        f.weight = L.weight(c);
        const Eigen::VectorXd e = r.segment(L.offset + c * L.n, L.n) / L.weight(c);
        f.residual_rms = std::sqrt(e.squaredNorm() / L.n);
        const Eigen::VectorXd y = L.measured.col(c);
        const double denom = (y.array() - y.mean()).matrix().norm();
        f.fit_percent = denom > 0.0 ? 100.0 * (1.0 - e.norm() / denom) : 0.0;
        out.fits.push_back(f);
      }
    }
  }

  out.ceres_brief = summary.BriefReport();
  out.ceres_full = summary.FullReport();
  out.report.termination =
      detail::termination_from_ceres(summary.termination_type, summary.message);
  out.report.message = summary.message;
  out.report.iterations = iterations;
  out.report.initial_cost = initial_cost;
  out.report.final_cost = summary.final_cost;
  out.report.samples = m;
  out.report.parameters = n;
  if (!out.fits.empty()) out.report.simulation_fit = Fit{out.fits.front().fit_percent, 0};
  out.report.loss = have_j ? r.squaredNorm() / m : 0.0;
  if (!out.report.converged()) {
    out.warnings.push_back("did not converge: " + summary.message);
  }
  out.report.warnings = out.warnings;
  out.simulations = static_cast<int>(P.simulations.load());
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::string RefineResult::brief() const {
  std::ostringstream s;
  s << "refine: " << to_string(report.termination) << " after " << report.iterations
    << " iterations, cost " << format(report.initial_cost, 4) << " -> "
    << format(report.final_cost, 4) << ", " << simulations << " simulations, " << format(seconds, 3)
    << " s";
  for (const auto& f : fits)
    s << "; " << f.log << ":" << f.channel << " fit " << format(f.fit_percent, 4) << " %";
  if (!warnings.empty()) s << "; " << warnings.size() << " warning(s)";
  return s.str();
}

std::string RefineResult::table() const {
  std::ostringstream s;
  char line[256];
  std::snprintf(line, sizeof line, "%-18s %14s %14s %12s %8s  %-27s %s\n", "parameter", "start",
                "refined", "std", "std %", "99 % interval", "unit");
  s << line;
  for (const auto& p : parameters) {
    const auto ci = p.confidence_interval(0.99);
    std::snprintf(line, sizeof line, "%-18s %14.6g %14.6g %12.3g %8.3g  [%12.6g, %12.6g] %s%s\n",
                  p.name.c_str(), p.start, p.value, p.standard_deviation,
                  p.value != 0.0 ? 100.0 * p.standard_deviation / std::abs(p.value) : kInf,
                  ci.first, ci.second, p.unit.c_str(), p.at_bound ? " (at bound)" : "");
    s << line;
  }
  if (parameters.size() > 1 && correlation.size() > 0) {
    s << "correlation:\n";
    for (std::size_t a = 0; a < parameters.size(); ++a) {
      std::snprintf(line, sizeof line, "  %-18s", parameters[a].name.c_str());
      s << line;
      for (std::size_t b = 0; b <= a; ++b) {
        std::snprintf(line, sizeof line, " %7.3f",
                      correlation(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)));
        s << line;
      }
      s << "\n";
    }
  }
  s << "fit per channel:\n";
  for (const auto& f : fits) {
    std::snprintf(line, sizeof line, "  %-24s %-16s %8.3f %%   residual rms %.3g\n", f.log.c_str(),
                  f.channel.c_str(), f.fit_percent, f.residual_rms);
    s << line;
  }
  s << "termination: " << to_string(report.termination) << " (" << report.message << "), "
    << report.iterations << " iterations, cost " << format(report.initial_cost, 4) << " -> "
    << format(report.final_cost, 4) << ", condition " << format(condition_number, 3) << ", "
    << simulations << " simulations, " << format(seconds, 3) << " s\n";
  for (const auto& w : warnings) s << "warning: " << w << "\n";
  return s.str();
}

}  // namespace flexid::ident
