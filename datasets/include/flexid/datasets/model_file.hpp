#pragma once
// The one model file (docs/model-format.md): every model a command writes (flexid model,
// identify, greybox, refine, rig --live-rls) and every command that takes a model (design,
// validate, report model, scenarios, pipeline) read and write it here, and nowhere else.
//
// One schema, three kinds:
//   physical     PhysicalParams + number of Hermite elements (any output can be formed);
//   state_space  A, B, C, D (continuous or discrete);
//   polynomial   a, b, c, f, nk of the idpoly convention (model/polynomial_model.hpp).
// Common to all: the input and output names as log column names (tip_m, joint_angle_rad,
// joint_ref_rad, ...), their units, the sample period (0: continuous time), where the model
// came from, fit figures, warnings, the estimated parameters with their standard deviations
// (+inf where the data do not determine them) and, for models identified in closed loop, the
// joint loop they were identified under. Conversions to what each consumer needs (continuous
// design model, discrete simulation model) are ident/model_conversion.hpp's.
//
// Old files (a bare LinearModel, a bare parameter file, identify's flat polynomial keys) still
// load; files this reader cannot use get an error that says what they are and how to convert.
#include <Eigen/Dense>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"
#include "flexid/model/polynomial_model.hpp"

namespace flexid::datasets {

enum class ModelKind { kPhysical, kStateSpace, kPolynomial };
/// "physical", "state_space", "polynomial".
std::string to_string(ModelKind kind);

/// Estimated parameters and their uncertainty (empty when nothing was estimated).
struct ParameterEstimate {
  std::vector<std::string> names;
  Eigen::VectorXd values;
  /// Same length as values; +inf where the covariance is singular in that direction.
  Eigen::VectorXd standard_deviations;
  /// Correlation matrix (values x values) or empty.
  Eigen::MatrixXd correlations;
  double noise_variance = std::numeric_limits<double>::quiet_NaN();  ///< NaN: not estimated.
};

/// How a model file writes complex numbers under `details` (poles, zeros): one row per number,
/// real part then imaginary part.
Eigen::MatrixXd complex_rows(const Eigen::Ref<const Eigen::VectorXcd>& z);

/// Informational figures a command adds (loss, AIC, poles, ...): written under `details`, read
/// back as they were, never needed to use the model.
using DetailValue = std::variant<double, std::string, Eigen::MatrixXd, std::vector<std::string>>;

struct ModelFile {
  ModelKind kind = ModelKind::kStateSpace;
  std::string name;       ///< Short label for reports (default: the file's stem).
  std::string method;     ///< "armax", "greybox-rls-oe", "refine", "physical", "live-rls", ...
  std::string structure;  ///< "ARMAX(6,6,4,1)", "1 Hermite element", "state space, 6 states".
  /// The command line that made it (for people; never parsed).
  std::string command;

  // Data the model came from.
  std::vector<std::string> logs;
  std::optional<std::pair<double, double>> estimation_range_s;
  /// Validation: a time range of logs[0], or another log (validation_log).
  std::optional<std::pair<double, double>> validation_range_s;
  std::string validation_log;

  /// Signals as log column names; state_space: one per column of B / row of C.
  std::vector<std::string> inputs, outputs;
  double sample_period_s = 0.0;  ///< 0: continuous time.
  /// The joint loop a closed-loop model was identified under (tau = kp (joint_ref - theta) - kv v,
  /// model/joint_loop.hpp), absent for a torque-input model.
  std::optional<model::JointPdGains> joint_loop;

  // Fit on the data named above (NaN: none recorded).
  double fit_percent = std::numeric_limits<double>::quiet_NaN();
  std::string fit_kind, fit_data;  ///< "simulation (initial state estimated)", "validation".
  std::vector<std::string> warnings;
  ParameterEstimate estimate;

  // kind == kPhysical
  model::PhysicalParams params;
  int elements = 1;
  std::string preset;  ///< The preset the parameters came from ("" when from data or a file).
  // kind == kStateSpace (names of inputs/outputs/states as model-level labels, see below)
  model::LinearModel state_space;
  // kind == kPolynomial
  model::PolynomialModel polynomial;
  /// How the polynomial model maps to continuous time: "tustin" or "zoh".
  std::string continuous_method = "tustin";
  double prewarp_rad_s = 0.0;

  std::vector<std::pair<std::string, DetailValue>> details;

  bool is_continuous() const { return sample_period_s == 0.0; }
  /// The model was identified from a joint-angle reference (joint_ref_rad) input.
  bool has_joint_reference_input() const;
};

/// Reads a model file of any kind (YAML or JSON) and checks it whole: every error is
/// std::invalid_argument naming the file and key ("m.yaml: state_space.A: expected a 6x6
/// matrix ...") and what was expected; std::runtime_error when the file cannot be read.
ModelFile load_model_file(const std::string& path);
ModelFile read_model_file(const YamlReader& doc);
/// Checks the model (sizes, finiteness, names) and writes it; the format follows the name
/// (.json: JSON). Refuses to replace an existing file unless overwrite.
void save_model_file(const std::string& path, const ModelFile& m, bool overwrite = false);
void write_model_file(YamlWriter& out, const ModelFile& m);
/// Throws std::invalid_argument (prefixed with where) when the model is inconsistent.
void check_model_file(const ModelFile& m, const std::string& where = "model");

/// Model-level channel name ("tip", "hub", "gauge1", ...) of a log column ("tip_m",
/// "joint_angle_rad", "gauge1_per_m", ...), and back; other names map to themselves.
std::string channel_of_column(const std::string& column);
std::string column_of_channel(const std::string& channel);

}  // namespace flexid::datasets
