// The one closed-loop runner on the simulator and the one definition of its metrics.
#include "flexid/control/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "flexid/model/simulator.hpp"

namespace flexid::control {

ClosedLoopMetrics closed_loop_metrics(const Eigen::Ref<const Eigen::MatrixXd>& log,
                                      const ClosedLoopMetricsOptions& o) {
  if (log.cols() < kLoopJointAngle) {
    throw std::invalid_argument("closed_loop_metrics: expected at least " +
                                std::to_string(static_cast<int>(kLoopJointAngle)) +
                                " columns (t, tip, tip_ref, torque, deflection), got " +
                                std::to_string(log.cols()));
  }
  ClosedLoopMetrics m;
  const Eigen::Index n = log.rows();
  if (n == 0) {
    const double inf = std::numeric_limits<double>::infinity();
    m.rms_error_m = m.peak_error_m = m.l2_error = m.stationary_error_m = inf;
    m.residual_vibration_m = m.peak_torque_n_m = m.settling_time_s = inf;
    return m;
  }
  const auto t = log.col(kLoopTime);
  const auto tip = log.col(kLoopTip);
  const Eigen::VectorXd e = log.col(kLoopTipRef) - tip;
  m.rms_error_m = std::sqrt(e.squaredNorm() / static_cast<double>(n));
  m.peak_error_m = e.cwiseAbs().maxCoeff();
  m.l2_error = std::sqrt(e.squaredNorm() * o.sample_period_s);
  const Eigen::Index tail = std::max<Eigen::Index>(1, n / 10);
  m.stationary_error_m = e.tail(tail).cwiseAbs().mean();
  m.peak_torque_n_m = log.col(kLoopTorque).cwiseAbs().maxCoeff();
  const double vibration_from = std::max(0.0, o.motion_end_s) + o.vibration_grace_s;
  m.residual_vibration_m = 0.0;
  for (Eigen::Index k = 0; k < n; ++k) {
    if (t(k) >= vibration_from) {
      m.residual_vibration_m = std::max(m.residual_vibration_m, std::abs(log(k, kLoopDeflection)));
    }
  }
  const double target = log(n - 1, kLoopTipRef);
  Eigen::Index last_out = -1;
  for (Eigen::Index k = 0; k < n; ++k) {
    if (std::abs(tip(k) - target) > o.settle_band_m) last_out = k;
  }
  if (last_out == n - 1) {
    m.settling_time_s = std::numeric_limits<double>::infinity();
  } else {
    m.settling_time_s = last_out < 0 ? t(0) : t(last_out + 1);
  }
  return m;
}

ClosedLoopReport run_closed_loop(const Controller& c, model::Simulator& sim,
                                 const ClosedLoopOptions& o) {
  const double ts = sim.options().sample_period_s;
  if (std::abs(ts - c.sample_period_s()) > 1e-12) {
    throw std::invalid_argument("run_closed_loop: simulator period " + std::to_string(ts) +
                                " s differs from the controller's " +
                                std::to_string(c.sample_period_s()) + " s");
  }
  const int steps = static_cast<int>(std::lround(o.duration_s / ts));
  const auto& gauges = sim.params().gauge_positions_m;
  auto ws = c.make_workspace();
  ClosedLoopReport r;
  r.log.resize(steps, kLoopColumns);
  Measurement m;
  auto measure = [&](double t) {
    m.time_s = t;
    m.joint_angle_rad = sim.hub_angle_rad();
    for (std::size_t g = 0; g < 3; ++g) {
      m.gauge_curvature_per_m[g] = g < gauges.size() ? sim.curvature_per_m(gauges[g]) : 0.0;
    }
    if (o.measurement_noise) o.measurement_noise(m);
  };
  measure(0.0);
  c.reset(m, *ws);
  int k = 0;
  try {
    for (; k < steps; ++k) {
      const double t = k * ts;
      if (k > 0) measure(t);  // the first tick's sample is the one reset() saw
      double u = c.update(m, *ws);
      if (o.command_noise) u = o.command_noise(u);
      const double dist = o.disturbance_torque ? o.disturbance_torque(t) : 0.0;
      auto row = r.log.row(k);
      row(kLoopTime) = t;
      row(kLoopTip) = sim.tip_displacement_m();
      row(kLoopTipRef) = ws->tip_ref_m;
      row(kLoopDeflection) = sim.tip_deflection_m();
      row(kLoopJointAngle) = sim.hub_angle_rad();
      // A controller without a path variable logs gamma 0 (the log holds no NaN).
      row(kLoopGamma) = std::isfinite(ws->gamma_1) ? ws->gamma_1 : 0.0;
      const model::SimStep st = sim.step(u, dist);
      row(kLoopTorque) = st.applied_torque_n_m;
    }
  } catch (const model::ValidityError& e) {
    r.fault = e.what();
    r.log.conservativeResize(k, Eigen::NoChange);
  }
  ClosedLoopMetricsOptions mo;
  mo.sample_period_s = ts;
  mo.motion_end_s = o.motion_end_s;
  mo.vibration_grace_s = o.vibration_grace_s;
  mo.settle_band_m = o.settle_band_m;
  static_cast<ClosedLoopMetrics&>(r) = closed_loop_metrics(r.log, mo);
  r.final_gamma = std::isfinite(ws->gamma_1) ? ws->gamma_1 : 0.0;
  return r;
}

}  // namespace flexid::control
