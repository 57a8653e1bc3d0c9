#pragma once
// In-memory experiment log: uniformly sampled columns with names that carry their units.
// Files (CSV + YAML sidecar) are read and written by log_io.hpp; algorithms take a Dataset.
#include <Eigen/Dense>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace flexid::datasets {

/// Canonical column names of the flexid log format (docs/log-format.md).
namespace columns {
inline constexpr std::string_view kTime = "time_s";
inline constexpr std::string_view kTorqueCommand =
    "torque_cmd_Nm";                                      ///< Requested by the controller.
inline constexpr std::string_view kTorque = "torque_Nm";  ///< Applied (after limits).
inline constexpr std::string_view kJointReference = "joint_ref_rad";
inline constexpr std::string_view kJointAngle = "joint_angle_rad";  ///< Encoder, quantized.
inline constexpr std::string_view kGauge1 = "gauge1_per_m";         ///< Curvature nu'' at gauge 1.
inline constexpr std::string_view kGauge2 = "gauge2_per_m";
inline constexpr std::string_view kGauge3 = "gauge3_per_m";
inline constexpr std::string_view kTip = "tip_m";  ///< Simulation truth only.
inline constexpr std::string_view kTipReference = "tip_ref_m";
inline constexpr std::string_view kLatency = "ctrl_latency_s";  ///< Sensor to command, per tick.
}  // namespace columns

/// The one deadline rule of a loop log (docs/log-format.md): a tick whose sensor-to-command
/// latency (ctrl_latency_s) exceeds the sample period missed its deadline. The rig loop counts
/// rig_timing_deadline_misses with it, the live status its deadline_misses, the run report its
/// late samples.
constexpr bool is_deadline_miss(double latency_s, double sample_period_s) {
  return latency_s > sample_period_s;
}

class Dataset {
 public:
  Dataset() = default;
  /// data: one row per sample, one column per name. Throws std::invalid_argument on a size
  /// mismatch, duplicate names, a non-positive sample period or non-finite values.
  Dataset(std::vector<std::string> names, Eigen::MatrixXd data, double sample_period_s);

  double sample_period_s() const { return ts_; }
  int samples() const { return static_cast<int>(data_.rows()); }
  int column_count() const { return static_cast<int>(data_.cols()); }
  const std::vector<std::string>& names() const { return names_; }
  const Eigen::MatrixXd& data() const { return data_; }

  bool has(std::string_view name) const;
  /// Index of a column; throws std::out_of_range naming the column and listing those present.
  int index(std::string_view name) const;
  Eigen::VectorXd column(std::string_view name) const;
  /// Sample times: the time_s column when present, otherwise k * Ts.
  Eigen::VectorXd time() const;

  /// Samples with t0 <= t < t1 (by the time column). Throws when the range holds no sample.
  Dataset slice_time(double t0_s, double t1_s) const;
  /// Adds (or replaces) a column.
  void set_column(std::string_view name, const Eigen::Ref<const Eigen::VectorXd>& values);

  /// Free-form metadata (rig parameters, controller, flexid version, ...), kept with the log.
  std::map<std::string, std::string> metadata;

 private:
  std::vector<std::string> names_;
  Eigen::MatrixXd data_;
  double ts_ = 0.0;
};

/// The instrument for closed-loop frequency-response estimates (ident::estimate_frf's
/// reference): joint_ref_rad when the log has a varying one and it is not the input itself (the
/// log was then recorded under the PD joint loop, whose torque feeds back the noise), else
/// "none". One rule for flexid frf, identify tfest and the model report's measured FRF.
std::string closed_loop_instrument(const Dataset& data, const std::string& input);

/// The output column a command takes when none is named: tip_m when the log has it (a simulated
/// or reconstructed log: what the seed's ch. 5 identification models), else joint_angle_rad (a
/// real rig's encoder). One rule for frf, identify and the Python module.
std::string default_output_column(const Dataset& data);

}  // namespace flexid::datasets
