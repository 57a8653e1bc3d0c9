#pragma once
// A simulated experiment on the IST rig, written as a flexid log: the excitation (torque, or a
// joint-angle reference under the PD joint loop of seed sec. 3.3.2), the nonlinear simulator of
// model/simulator.hpp and the sensor models of model/sensors.hpp. `flexid simulate` and the
// shipped datasets (scripts/make-datasets.sh) run through here, so a test can regenerate any
// shipped log bit for bit.
#include <cstdint>
#include <functional>
#include <string>

#include "flexid/datasets/excitation.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/model/params.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::datasets {

struct ExperimentOptions {
  std::string preset = "ist-rig";  ///< Recorded in the metadata ("" when params came from a file).
  model::PhysicalParams params = model::preset("ist-rig");
  std::string input;  ///< Excitation spec (excitation.hpp).
  double duration_s = 1.0;
  double sample_period_s = 1e-3;
  int elements = 1;
  /// The nonlinear simulator's integrator (recorded in the sidecar as simulator_integrator).
  model::IntegrationMethod integrator = model::kDefaultIntegrator;
  std::uint64_t seed = 1;  ///< Sensor noise seed.
  /// Joint loop only: cutoff of the first-order filter on the encoder's backward difference
  /// that gives the PD its velocity (the rig has no tachometer). 0: unfiltered difference.
  double velocity_filter_hz = 200.0;
  /// Called about every 1 % of the run with the fraction done (progress display).
  std::function<void(double fraction)> progress;
};

struct ExperimentSummary {
  std::int64_t samples = 0;
  double max_abs_tip_deflection_m = 0.0;  ///< Elastic deflection nu(L), for validity reports.
  double max_abs_torque_n_m = 0.0;
  std::int64_t saturated_samples = 0;
  double wall_time_s = 0.0;
  Excitation excitation;  ///< The input as parsed (its spec, peak, multisine lines, crest factor).
};

/// Log columns of an experiment: time_s, torque_cmd_Nm, torque_Nm, [joint_ref_rad,
/// ctrl_velocity_estimate_rad_s], joint_angle_rad, gauge1..N_per_m, tip_m.
std::vector<std::string> experiment_columns(const ExperimentOptions& o, const Excitation& e);

/// Runs the experiment and writes the log (and its sidecar) to log_path. Throws
/// std::invalid_argument for bad options, model::ValidityError (with how far it got) when the
/// motion leaves the model's validity; the partial log is kept for inspection.
ExperimentSummary run_experiment(const ExperimentOptions& o, const std::string& log_path,
                                 const LogWriterOptions& writer = {});

}  // namespace flexid::datasets
