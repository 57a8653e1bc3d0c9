#pragma once
// The scenario file (docs/scenarios.md): a task, the controllers (designed from a design model)
// and the perturbations of a robustness study (seed ch. 3 and 4 validation, made repeatable),
// parsed and validated whole before anything runs. campaign.hpp runs it.
#include <Eigen/Dense>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "flexid/control/designs.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::studies {

struct ScenarioTask {
  double yf_m = -0.35;      ///< Seed sec. 3.3: yf = -0.35 m ...
  double tf_s = 2.7;        ///< ... in tf = 2.7 s (also "after tf" for residual vibration).
  double duration_s = 5.0;  ///< Simulated time per run.
  bool has_path = false;    ///< Path for path-following controllers (seed sec. 4.1.3).
  control::PathSpec path;
};

struct ScenarioController {
  std::string name;
  std::string type;                 ///< One of scenario_controller_types().
  double kp = 4.0, kv = 0.03;       ///< inversion (seed sec. 3.3.1).
  double joint_pole_rad_s = -50.0;  ///< inversion-joint.
  double q_weight = 100.0, r_weight = 1e-3, k1 = 5.0, k2 = 5.0;  ///< pf-imc (seed eq. 4.25).
  double chain_pole_rad_s = -120.0;  ///< pf-normal: the follower's chain poles (seed eq. 4.38).
};
/// "inversion" (torque input + joint PD), "inversion-joint" (joint-angle input), "pf-imc",
/// "pf-normal" (normal-form path following along the stable-inversion plan of the task).
const std::vector<std::string>& scenario_controller_types();

struct DisturbanceWindow {
  double start_s = 0.0, end_s = 0.0, torque_n_m = 0.0;
};

struct Perturbation {
  std::vector<DisturbanceWindow> windows;  ///< Seed sec. 3.3: 0.002 (and 0.1) N m, 1-2.4 s.
  /// Seed sec. 4.1.3: +amplitude during the first half of every period (0: none).
  double step_torque_n_m = 0.0, step_period_s = 2.0;
  /// Seed sec. 4.1.3: Simulink band-limited white noise of this power held for hold_s, i.e.
  /// std sqrt(power / hold_s) (power 0.1, 0.1 s hold: std 1 N m). 0: none.
  double noise_power = 0.0, noise_hold_s = 0.1;
  /// Seed sec. 3.3: noise of this fraction of each signal's nominal maximum on the measured
  /// joint angle and gauges and on the torque input (0.01: "1 %"). 0: none.
  double measurement_noise_fraction = 0.0;
  /// Model error: the design model's tip numerator scaled (1.1: seed eq. 3.21's "+10 %").
  double numerator_scale = 1.0;
  /// Model error: relative standard deviation of PhysicalParams members of the simulated rig
  /// (e.g. {"hub_inertia_kg_m2", 0.05}), drawn per repetition.
  std::map<std::string, double> parameter_spread;
};

struct Scenario {
  std::string name;
  Perturbation perturbation;
  int repetitions = 1;  ///< Monte Carlo repetitions (each with its own seed).
};

/// Pass/fail thresholds; infinity means "not checked".
struct ScenarioLimits {
  double rms_error_m = std::numeric_limits<double>::infinity();
  double peak_error_m = std::numeric_limits<double>::infinity();
  double residual_vibration_m = std::numeric_limits<double>::infinity();
  double peak_torque_n_m = std::numeric_limits<double>::infinity();
  double settling_time_s = std::numeric_limits<double>::infinity();
};

struct ScenarioFile {
  std::string name;
  std::string plant_preset = "ist-rig";  ///< The simulated rig (truth).
  int elements = 1;
  /// plant.integrator: "exponential" (default) or "cvodes" (model::parse_integrator).
  model::IntegrationMethod integrator = model::kDefaultIntegrator;
  std::string design_preset = "ist";  ///< Model the controllers are designed from ...
  /// ... or a model file of any kind (design.model, relative to the scenario file; read with
  /// datasets::load_model_file and ident::design_model when the file is parsed).
  std::string design_model_file;
  std::optional<ident::DesignModel> design_model;
  ScenarioTask task;
  std::vector<ScenarioController> controllers;
  std::vector<Scenario> scenarios;
  ScenarioLimits limits;
  std::uint64_t seed = 1;
  double settle_band_m = 0.005;  ///< Settling: |tip - final reference| stays below this.
};

/// Parses and validates a whole scenario document before anything runs. Throws
/// std::invalid_argument naming the file and key ("s.yaml: controllers.pf.type: unknown
/// controller type 'pf-imcc' (known: ...)", missing keys, unknown keys with the closest known
/// one, negative or zero durations, windows ending before they start, ...).
ScenarioFile parse_scenario_file(const datasets::YamlReader& doc);
ScenarioFile load_scenario_file(const std::string& path);

}  // namespace flexid::studies
