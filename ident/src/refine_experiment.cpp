// refine()'s experiments: logs prepared for the fit, and the forward model of one log.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "flexid/datasets/log_io.hpp"
#include "flexid/ident/refine.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/simulator.hpp"
#include "refine_internal.hpp"

namespace flexid::ident {
namespace {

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

}  // namespace

namespace detail {

double metadata_number(const datasets::Dataset& d, const std::string& key, double fallback) {
  const auto it = d.metadata.find(key);
  if (it == d.metadata.end() || it->second.empty()) return fallback;
  try {
    return std::stod(it->second);
  } catch (const std::exception&) {
    return fallback;
  }
}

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

}  // namespace detail

using detail::metadata_number;
using detail::prepare;
using detail::PreparedLog;
using detail::simulate_prepared;
using detail::with_default;

RefineLog make_refine_log(datasets::Dataset data, std::string name) {
  RefineLog l;
  l.data = std::move(data);
  l.name = std::move(name);
  return l;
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

}  // namespace flexid::ident
