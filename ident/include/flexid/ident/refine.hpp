#pragma once
// Grey-box refinement of the physical parameters by output error (simulation error): the
// parameters drive the nonlinear simulator (model/simulator.hpp), whose encoder angle and
// gauge curvatures are compared with one or several logs fitted jointly; Ceres minimizes the
// weighted sum of squares (optionally robust). Derivatives are central finite differences of
// the whole simulation, evaluated in parallel; docs/refine.md has the derivation, the step-size
// analysis and which parameter combinations cannot be identified.
//
// Refinable parameters, by name (physical units in the result):
//   EI                flexural rigidity E I [N m^2], as the summaries print it; it sets
//                     youngs_modulus_pa = EI / I with the beam's geometry fixed
//   rhoA              mass per length rho A [kg/m]; sets beam_density_kg_m3 = rhoA / A
//   hub_inertia       hub_inertia_kg_m2
//   zeta1, zeta2, ... modal_damping_ratios[i]
//   viscous_friction  joint_viscous_friction_n_m_s_per_rad
//   coulomb_friction  joint_coulomb_friction_n_m (the static level keeps its ratio to it unless
//                     static_friction is free too)
//   static_friction   joint_static_friction_n_m
//   tip_mass          tip_mass_kg
//   torque_gain       applied torque = torque_gain * logged torque (torque-constant error)
//   gaugeN_gain       logged gauge N = gain * curvature + offset (calibration error)
//   gaugeN_offset     [1/m]
// The PhysicalParams key names of the others (hub_inertia_kg_m2, ...) are accepted as aliases;
// youngs_modulus_pa and beam_density_kg_m3 are refused with a pointer to EI and rhoA (their units
// differ).
#include <Eigen/Dense>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::ident {

/// Every name refine() accepts for `gauges` gauges (aliases excluded), in table order.
std::vector<std::string> refine_parameter_names(int gauges = 3, int damped_modes = 2);

/// How a log's input drives the simulation.
enum class RefineLoop {
  kAuto,     ///< Simulated PD loop when the log's controller.type is "joint-pd", else kTorque.
  kTorque,   ///< Open loop from the logged applied torque (torque_Nm, else torque_cmd_Nm).
  kJointPd,  ///< The PD joint loop of seed eq. (3.22) closed around the simulated encoder.
};

/// One experiment. Channels default to joint_angle_rad and every gaugeN_per_m column present.
struct RefineLog {
  datasets::Dataset data;
  std::string name;                   ///< Used in the report (file name).
  std::vector<std::string> channels;  ///< Empty: joint_angle_rad + all gauge columns.
  RefineLoop loop = RefineLoop::kAuto;
  /// Joint PD loop: gains and the encoder velocity filter (0: unfiltered difference). NaN: from
  /// the metadata (controller.gains.kp, .kv, .velocity_filter_hz; required for kJointPd).
  double kp_n_m_per_rad = std::numeric_limits<double>::quiet_NaN();
  double kv_n_m_s_per_rad = std::numeric_limits<double>::quiet_NaN();
  double velocity_filter_hz = std::numeric_limits<double>::quiet_NaN();
  /// Encoder counts per revolution (0: not quantized). NaN: from
  /// sensors.encoder_counts_per_rev in the metadata, else 0. The floor-quantizing encoder reads
  /// on average half a count low; the prediction (and the simulated PD loop) includes that mean.
  double encoder_counts_per_rev = std::numeric_limits<double>::quiet_NaN();
  /// true: the encoder is simulated exactly as the rig's floor-quantizing counter, in the PD
  /// loop and in the predicted joint angle. Piecewise constant in the parameters, so for
  /// simulate_log() (validation) only; refine() rejects it. With a joint PD loop the
  /// quantization dithers the torque (kv / Ts times a count), which the smooth mean model
  /// does not reproduce.
  bool exact_encoder = false;
  /// Initial joint angle; NaN: the log's first joint_angle_rad sample (plus half a count
  /// under the PD loop). A noisy first sample biases every later prediction by its error: set
  /// it when the encoder was zeroed at the start.
  double initial_angle_rad = std::numeric_limits<double>::quiet_NaN();
  /// Per-channel noise standard deviation used as the initial weight (empty: from the metadata
  /// where known, else 1 % of the channel's standard deviation).
  std::vector<double> noise_std;
};

/// Loads the Dataset into a RefineLog (helper for callers that have a Dataset).
RefineLog make_refine_log(datasets::Dataset data, std::string name = {});

struct ParameterBound {
  std::string name;
  double lower = -std::numeric_limits<double>::infinity();  ///< Physical units.
  double upper = std::numeric_limits<double>::infinity();
};

/// What the progress callback sees after every Ceres iteration.
struct RefineProgress {
  int pass = 1;  ///< 1; 2 for the solve after re-estimating the channel weights.
  int iteration = 0;
  double cost = 0.0;  ///< 1/2 sum of weighted squared residuals (robust-loss cost).
  double gradient_max_norm = 0.0;
  double step_norm = 0.0;
  double trust_region_radius = 0.0;
  double seconds = 0.0;  ///< Since refine() started.
};

enum class RobustLoss { kNone, kHuber, kCauchy };

struct RefineOptions {
  /// Names of the free parameters (see the header comment); the rest stay at their start value.
  std::vector<std::string> free = {"EI", "rhoA", "hub_inertia"};
  /// Bounds in physical units; defaults: positive parameters within a factor 10 of their start,
  /// ratios and frictions >= 0, damping ratios < 1, gauge gains > 0.
  std::vector<ParameterBound> bounds;
  /// Start values of the calibration parameters (not part of PhysicalParams).
  double torque_gain = 1.0;
  std::vector<double> gauge_gain;          ///< Per gauge (empty: 1).
  std::vector<double> gauge_offset_per_m;  ///< Per gauge (empty: 0).

  RobustLoss loss = RobustLoss::kNone;
  /// Scale of the robust loss in weighted-residual units (noise standard deviations).
  double loss_scale = 3.0;
  /// After the first solve, set each channel's weight to 1 / (its residual RMS) and solve again
  /// from there (maximum likelihood with unknown per-channel noise variances).
  bool reweight_channels = true;

  int elements = 0;                   ///< Hermite elements; 0: the first log's metadata, else 1.
  double relative_tolerance = 1e-9;   ///< CVODES, tighter than the simulator's default: the
  double absolute_tolerance = 1e-11;  ///< finite differences divide its noise by the step.
  /// Central-difference step in the scaled parameters (relative change 1e-4 of each parameter;
  /// docs/refine.md: truncation and integrator-noise errors balance around 1e-5..1e-3).
  double difference_step = 1e-4;
  int threads = 0;  ///< Simulations in parallel; 0: hardware concurrency.
  /// Integrator of the simulator. The exponential one is about 25x faster than CVODES here
  /// and agrees with it to 1e-6 of the motion (tests/model/simulator_fast_test.cpp); kAuto
  /// selects CVODES with relative/absolute_tolerance below.
  model::IntegrationMethod method = model::IntegrationMethod::kExponential;

  int max_iterations = 50;
  double function_tolerance = 1e-10;
  double parameter_tolerance = 1e-9;
  double gradient_tolerance = 1e-12;

  /// Identifiability thresholds of the report.
  double correlation_warning = 0.95;
  double condition_warning = 1e8;  ///< Of the scaled information matrix J^T J.

  std::function<void(const RefineProgress&)> progress;
  /// Polled after every iteration; true stops the solve at the best estimate so far (the last
  /// accepted step), reported as Termination::kInterrupted, not converged, with its covariance
  /// and fits (flexid refine on SIGINT).
  std::function<bool()> stop_requested{};
};

struct RefinedParameter {
  std::string name;
  std::string unit;
  double start = 0.0, value = 0.0;
  double standard_deviation = 0.0;  ///< +inf when the data do not determine it.
  double lower = 0.0, upper = 0.0;  ///< Bounds used (physical units).
  bool at_bound = false;
  /// value +- z * standard_deviation (z = normal_quantile(1 - (1 - level)/2)).
  std::pair<double, double> confidence_interval(double level = 0.99) const;
};

struct ChannelFit {
  std::string log, channel;
  double fit_percent = 0.0;   ///< 100 (1 - ||y - yhat|| / ||y - mean y||).
  double residual_rms = 0.0;  ///< In the channel's units.
  double weight = 0.0;        ///< 1 / noise std used in the last pass.
  int samples = 0;
};

struct RefineResult {
  model::PhysicalParams params;  ///< Start params with the refined values written in.
  double torque_gain = 1.0;
  std::vector<double> gauge_gain, gauge_offset_per_m;
  std::vector<RefinedParameter> parameters;  ///< Free parameters, in the order of options.free.
  Eigen::MatrixXd covariance;                ///< Physical units (free parameters).
  Eigen::MatrixXd correlation;
  /// Scaled information matrix J^T J (weighted residuals, scaled parameters) and its condition.
  Eigen::MatrixXd information;
  double condition_number = 0.0;
  /// Unit vector (over the free parameters, in relative/log scale) of the least determined
  /// combination: for an unidentifiable set it is the direction the data cannot see.
  Eigen::VectorXd weakest_direction;
  std::vector<ChannelFit> fits;
  /// Residual variance estimate (weighted) 2 cost / (m - n); about 1 when the weights are right.
  double residual_variance = 0.0;
  int residuals = 0, simulations = 0;
  double seconds = 0.0;
  FitReport report;  ///< Termination, iterations, costs, warnings.
  std::string ceres_brief, ceres_full;
  /// Identifiability and convergence problems (also in report.warnings).
  std::vector<std::string> warnings;
  bool identifiable = true;

  const RefinedParameter& parameter(const std::string& name) const;
  std::string brief() const;
  /// Parameter table (value, std, 99 % interval), correlations, fits, warnings.
  std::string table() const;
};

/// Refines the free parameters of start against the logs. Throws std::invalid_argument for an
/// unknown parameter name, no logs, an empty log, a missing column (torque, channel, joint
/// reference for the PD loop) or a start value outside its bounds. A fit that does not converge
/// or leaves parameters undetermined is returned with warnings.
RefineResult refine(const model::PhysicalParams& start, const std::vector<RefineLog>& logs,
                    const RefineOptions& options = {});

/// The parameters with the refinable values x (physical units, in the order of `free`)
/// written in, and the calibration values (torque gain, gauge gains/offsets) of `calibration`.
struct RefineCalibration {
  double torque_gain = 1.0;
  std::vector<double> gauge_gain, gauge_offset_per_m;
};

/// Simulated channels of one log (samples x channels, in the log's channel order) for the
/// given parameters and calibration: the forward model refine() fits.
Eigen::MatrixXd simulate_log(const model::PhysicalParams& p, const RefineCalibration& c,
                             const RefineLog& log, const RefineOptions& options = {});

/// The residual map refine() minimizes, exposed for tests and step-size studies: scaled
/// parameters z (0 = start) -> weighted residuals of all logs, and its central-difference
/// Jacobian with step h (parallel).
class RefineProblem {
 public:
  RefineProblem(const model::PhysicalParams& start, std::vector<RefineLog> logs,
                const RefineOptions& options = {});
  ~RefineProblem();
  RefineProblem(RefineProblem&&) noexcept;
  RefineProblem& operator=(RefineProblem&&) noexcept;

  int parameters() const;
  int residuals() const;
  /// Physical value of free parameter i at scaled z.
  Eigen::VectorXd physical(const Eigen::VectorXd& z) const;
  Eigen::VectorXd residual(const Eigen::VectorXd& z) const;
  Eigen::MatrixXd jacobian(const Eigen::VectorXd& z, double h) const;
  /// Residuals and Jacobian together (the Jacobian reuses nothing from the residual but the
  /// thread pool; both run in parallel).
  void evaluate(const Eigen::VectorXd& z, Eigen::VectorXd& r, Eigen::MatrixXd* j, double h) const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// Modal quantities read off an identified model of the torque -> joint-angle channel.
struct ModalEstimate {
  std::vector<double> frequencies_rad_s;  ///< Undamped natural frequencies, ascending.
  std::vector<double> damping_ratios;
  /// From the rigid-body mode's gain: tau -> theta ~ 1/(J s^2) below the first flexible mode
  /// (0 when the model has no pair of slow real/zero poles).
  double rigid_inertia_kg_m2 = 0.0;
};

/// Continuous or discrete transfer function (discrete ones go through the exact ZOH inverse).
/// The two poles nearest to s = 0 on the real axis are the rigid mode; complex pairs the
/// flexible modes. Throws std::invalid_argument when the model has no complex pole pair.
ModalEstimate modal_estimate(const model::TransferFunction& tau_to_theta);

struct InitialGuess {
  model::PhysicalParams params;
  /// Frequencies (and rigid inertia) of params against the targets, relative errors.
  std::vector<double> relative_errors;
  int iterations = 0;
  bool converged = false;
  std::string message;
};

/// EI, rho A and I_H (and the modal damping ratios) such that FlexibleLinkModel(params,
/// elements) has the estimate's lowest frequencies and rigid inertia: a Gauss-Newton solve in
/// log parameters (3 equations, 3 unknowns with two modes and the inertia; least squares with
/// more modes; with one mode and no inertia only EI is moved).
InitialGuess initial_params_from_modes(const model::PhysicalParams& start,
                                       const ModalEstimate& estimate, int elements = 1);

}  // namespace flexid::ident
