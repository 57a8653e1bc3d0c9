#pragma once
// `flexid report model`: identified models validated against a log, as one HTML report
// (docs/reports.md).
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "flexid/datasets/dataset.hpp"
#include "flexid/ident/polynomial_model.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"
#include "report_html.hpp"

namespace flexid::cli::report {

/// An identified model as read from a model file: a polynomial (idpoly) model or a state-space
/// LinearModel, with what the estimator recorded about it (all optional in the file).
struct IdentifiedModel {
  std::string name;  ///< File stem, or the file's "name" key.
  std::string file;
  bool polynomial = false;
  ident::PolynomialModel poly;
  model::LinearModel ss;  ///< For polynomial models: the realization of B/(A F).
  std::string method, structure;
  std::vector<std::string> parameter_names;
  Eigen::VectorXd parameters, parameter_std;  ///< parameter_std empty: not recorded.
  std::vector<std::string> warnings;
};

/// Reads a model file. Accepted documents (YAML):
///  - a LinearModel at top level or under "model" (keys A B C D Ts, see yaml_io.hpp);
///  - a polynomial model at top level or under "polynomial": a, b, c, f (ascending powers of
///    q^-1, b with its nk leading zeros), nk, and Ts or sample_period_s;
/// and optionally name, method, structure, parameter_names, parameters, parameter_std,
/// warnings. Throws std::invalid_argument naming the file and key.
IdentifiedModel load_identified_model(const std::string& path);

struct ModelReportOptions {
  std::vector<std::string> model_files;
  std::string log_file;
  /// Columns compared; empty: torque_Nm (else torque_cmd_Nm) and the column matching the
  /// model's output name (tip -> tip_m, hub -> joint_angle_rad, gaugeN -> gaugeN_per_m),
  /// else tip_m.
  std::string input_column, output_column;
  /// Physical model for the pole-zero map and Bode plot: preset name or parameter file.
  std::string preset = "ist";
  std::string params_file;
  int horizon = 5;    ///< k of the k-step-ahead prediction fit.
  int max_lag = 25;   ///< Lags of the residual correlations.
  Provenance provenance;
};

/// Builds the report. Throws std::invalid_argument for unreadable/inconsistent inputs
/// (message names the file or column), std::runtime_error when gnuplot fails.
std::string build_model_report(const ModelReportOptions& options);

}  // namespace flexid::cli::report
