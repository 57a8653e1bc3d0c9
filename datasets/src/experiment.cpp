#include "flexid/datasets/experiment.hpp"

#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "flexid/model/sensors.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::datasets {

std::vector<std::string> experiment_columns(const ExperimentOptions& o, const Excitation& e) {
  std::vector<std::string> c = {std::string(columns::kTime), std::string(columns::kTorqueCommand),
                                std::string(columns::kTorque)};
  if (e.target() == ExcitationTarget::kJointReference) {
    c.emplace_back(columns::kJointReference);
    c.emplace_back("ctrl_velocity_estimate_rad_s");
  }
  c.emplace_back(columns::kJointAngle);
  for (std::size_t g = 0; g < o.params.gauge_positions_m.size(); ++g) {
    c.push_back("gauge" + std::to_string(g + 1) + "_per_m");
  }
  c.emplace_back(columns::kTip);
  return c;
}

ExperimentSummary run_experiment(const ExperimentOptions& o, const std::string& log_path,
                                 const LogWriterOptions& writer) {
  if (!(o.duration_s > 0.0) || !std::isfinite(o.duration_s)) {
    throw std::invalid_argument("duration must be > 0 s");
  }
  if (!(o.sample_period_s > 0.0) || !std::isfinite(o.sample_period_s)) {
    throw std::invalid_argument("sample period must be > 0 s");
  }
  if (o.velocity_filter_hz < 0.0) throw std::invalid_argument("velocity filter must be >= 0 Hz");
  const Excitation e = Excitation::parse(o.input);
  const bool joint = e.target() == ExcitationTarget::kJointReference;
  // The one joint loop (model/joint_loop.hpp): the spec's gains, this experiment's filter.
  model::JointPdGains loop_gains = e.joint_pd();
  loop_gains.velocity_filter_hz = o.velocity_filter_hz;
  const model::JointPdLoop pd =
      joint ? model::JointPdLoop(loop_gains, o.sample_period_s) : model::JointPdLoop();
  model::JointPdState pd_state;

  model::SimulatorOptions so;
  so.elements = o.elements;
  so.sample_period_s = o.sample_period_s;
  so.method = o.integrator;
  model::Simulator sim(o.params, so);
  sim.reset();
  model::SensorOptions sens_opt;
  sens_opt.seed = o.seed;
  model::SensorSuite sensors(sim.link(), sens_opt);

  LogMetadata meta;
  meta.sample_period_s = o.sample_period_s;
  meta.source = "simulation";
  meta.columns = experiment_columns(o, e);
  meta.preset = o.preset;
  meta.has_params = true;
  meta.params = o.params;
  meta.elements = o.elements;
  meta.input = e.spec();
  meta.seed = std::to_string(o.seed);
  meta.extra["simulator_integrator"] = model::integrator_name(o.integrator);
  meta.sensors.encoder_counts_per_rev = sensors.counts_per_rev();
  for (const auto& g : sensors.gauges()) {
    meta.sensors.gauge_positions_m.push_back(g.position_m);
    meta.sensors.gauge_gain.push_back(g.gain_per_inv_m);
    meta.sensors.gauge_offset_per_m.push_back(g.offset);
    meta.sensors.gauge_noise_std_per_m.push_back(g.noise_std);
  }
  if (joint) {
    meta.controller.type = "joint-pd";
    meta.controller.description =
        "tau = kp (joint_ref - joint_angle) - kv * velocity estimate (seed eq. 3.22); the "
        "estimate is the encoder's backward difference through a first-order low-pass";
    meta.controller.gains = joint_loop_gains(loop_gains);
  } else {
    meta.controller.type = "none";
    meta.controller.description = "open-loop torque";
  }
  meta.extra["simulator"] = "nonlinear, torque held over each sample period";

  const auto t_start = std::chrono::steady_clock::now();
  LogWriter log(log_path, meta, writer);
  const long n = static_cast<long>(std::floor(o.duration_s / o.sample_period_s + 1e-9)) + 1;
  const std::size_t ng = sensors.gauges().size();
  std::vector<double> row(meta.columns.size());
  model::SensorReading reading;
  ExperimentSummary summary;
  long next_report = 0;
  for (long k = 0; k < n; ++k) {
    // Sample instants on a nanosecond grid so the log's time column reads as round numbers.
    const double t = std::round(k * o.sample_period_s * 1e9) / 1e9;
    sensors.read(sim.state().q, t, reading);
    double command = 0.0, reference = 0.0;
    if (joint) {
      reference = e.value(t);
      if (k == 0) pd.reset(pd_state, reading.encoder_angle_rad);
      command = pd.update(pd_state, reading.encoder_angle_rad, reference);
    } else {
      command = e.value(t);
    }
    const double applied =
        std::clamp(command, -o.params.torque_limit_n_m, o.params.torque_limit_n_m);
    std::size_t j = 0;
    row[j++] = t;
    row[j++] = command;
    row[j++] = applied;
    if (joint) {
      row[j++] = reference;
      row[j++] = pd_state.velocity_rad_s;
    }
    row[j++] = reading.encoder_angle_rad;
    for (std::size_t g = 0; g < ng; ++g) {
      const auto& cal = sensors.gauges()[g];
      row[j++] = (reading.gauges(static_cast<Eigen::Index>(g)) - cal.offset) / cal.gain_per_inv_m;
    }
    row[j++] = reading.tip_truth_m;
    log.append(row);
    summary.samples = k + 1;
    summary.max_abs_tip_deflection_m =
        std::max(summary.max_abs_tip_deflection_m, std::abs(sim.tip_deflection_m()));
    summary.max_abs_torque_n_m = std::max(summary.max_abs_torque_n_m, std::abs(applied));
    if (applied != command) ++summary.saturated_samples;
    if (k + 1 < n) {
      try {
        sim.step(command);
      } catch (const model::ValidityError& err) {
        log.close();
        throw model::ValidityError(std::string(err.what()) + " (log '" + log_path + "' kept with " +
                                   std::to_string(k + 1) +
                                   " samples up to t = " + std::to_string(t) + " s)");
      }
    }
    if (o.progress && k >= next_report) {
      o.progress(static_cast<double>(k) / n);
      next_report += std::max(1L, n / 100);
    }
  }
  log.close();
  if (o.progress) o.progress(1.0);
  summary.excitation = e;
  summary.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return summary;
}

}  // namespace flexid::datasets
