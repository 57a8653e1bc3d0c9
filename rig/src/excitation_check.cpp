#include "flexid/rig/excitation_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "flexid/control/designs.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::rig {

ExcitationCheck check_excitation(const datasets::Excitation& e, const model::PhysicalParams& p,
                                 const SafetyLimits& limits, const ExcitationCheckOptions& o) {
  if (!(o.sample_period_s > 0.0) || !(o.duration_s > 0.0)) {
    throw std::invalid_argument("check_excitation: expected a sample period and duration > 0");
  }
  ExcitationCheck c;
  c.joint_reference = e.target() == datasets::ExcitationTarget::kJointReference;
  c.peak_command = e.peak();
  // Outputs: the deflection at the beam's end, tip - (r + L) theta (what the supervisor
  // estimates from the gauges), the hub angle, and its rate C_hub A x (a position output has
  // C_hub B = 0), from which the PD's torque follows.
  const model::LinearModel g =
      model::FlexibleLinkModel(p, std::max(1, o.elements))
          .state_space({model::OutputChannel::kTip, model::OutputChannel::kHub});
  const Eigen::RowVectorXd c_hub = g.c().row(1);
  Eigen::MatrixXd c_out(3, g.a().cols());
  c_out << g.c().row(0) - (p.hub_radius_m + p.beam_length_m) * c_hub, c_hub, c_hub * g.a();
  model::LinearModel plant(g.a(), g.b(), c_out, Eigen::MatrixXd::Zero(3, 1));
  plant.output_names = {"deflection", "hub", "hub_rate"};
  // Under the joint PD: the one closed loop of the design code (control::joint_closed_loop).
  const model::JointPdGains pd = e.joint_pd();
  const model::LinearModel d = model::c2d(
      c.joint_reference ? control::joint_closed_loop(plant, pd) : plant, o.sample_period_s);
  const double simulated = std::min(o.duration_s, o.max_duration_s);
  const long n = std::max(1L, std::lround(simulated / o.sample_period_s));
  c.simulated_s = static_cast<double>(n) * o.sample_period_s;
  const std::vector<double> u = datasets::sample_excitation(e, o.sample_period_s, n);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(d.a().cols()), next(d.a().cols());
  Eigen::Vector3d y;
  double peak_def = 0.0, peak_tau = 0.0, th_min = 0.0, th_max = 0.0;
  for (long k = 0; k < n; ++k) {
    const double uk = u[static_cast<std::size_t>(k)];
    y.noalias() = d.c() * x;
    const double tau =
        c.joint_reference ? pd.kp_n_m_per_rad * (uk - y(1)) - pd.kv_n_m_s_per_rad * y(2) : uk;
    peak_def = std::max(peak_def, std::abs(y(0)));
    peak_tau = std::max(peak_tau, std::abs(tau));
    th_min = std::min(th_min, y(1));
    th_max = std::max(th_max, y(1));
    next.noalias() = d.a() * x + d.b().col(0) * uk;
    x.swap(next);
  }
  c.predicted_peak_torque_n_m = peak_tau;
  c.predicted_peak_tip_deflection_m = peak_def;
  c.predicted_joint_min_rad = th_min;
  c.predicted_joint_max_rad = th_max;
  char text[400];
  if (!c.joint_reference && c.peak_command > limits.torque_limit_n_m) {
    std::snprintf(text, sizeof text,
                  "the excitation's peak torque %.4g N m exceeds the torque limit %.4g N m: the "
                  "supervisor would clamp it (lower amplitude, or raise --torque-limit)",
                  c.peak_command, limits.torque_limit_n_m);
    c.violations.push_back(text);
  }
  if (c.joint_reference && peak_tau > limits.torque_limit_n_m) {
    std::snprintf(text, sizeof text,
                  "the joint PD is predicted to need %.4g N m, beyond the torque limit %.4g N m "
                  "(linear model of the rig's parameters): lower the reference's amplitude or "
                  "the gains",
                  peak_tau, limits.torque_limit_n_m);
    c.violations.push_back(text);
  }
  if (peak_def > limits.tip_deflection_limit_m) {
    std::snprintf(text, sizeof text,
                  "the tip deflection is predicted to reach %.4g m, beyond the limit %.4g m "
                  "(linear model of the rig's parameters over %.4g s): the supervisor would trip; "
                  "lower the amplitude or move the band off the resonances",
                  peak_def, limits.tip_deflection_limit_m, c.simulated_s);
    c.violations.push_back(text);
  }
  if (th_min < limits.joint_min_rad || th_max > limits.joint_max_rad) {
    std::snprintf(text, sizeof text,
                  "the joint is predicted to move over [%.4g, %.4g] rad, beyond the soft limits "
                  "[%.4g, %.4g] rad (linear model, no Coulomb friction: on a free hub the drift "
                  "may be smaller)",
                  th_min, th_max, limits.joint_min_rad, limits.joint_max_rad);
    c.warnings.push_back(text);
  }
  return c;
}

}  // namespace flexid::rig
