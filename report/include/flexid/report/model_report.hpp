#pragma once
// `flexid report model`: identified models validated against a log, as one HTML report
// (docs/reports.md).
#include <Eigen/Dense>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_import.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/ident/polynomial_model.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"
#include "flexid/report/html.hpp"

namespace flexid::report {

/// A model file (datasets/model_file.hpp) of any kind as the report uses it.
struct IdentifiedModel {
  std::string name;  ///< The file's name, else its stem.
  std::string file;
  datasets::ModelFile model;
  ident::SimulationModel sim;               ///< At the log's sample period (filled by the report).
  std::string input_column, output_column;  ///< Log columns compared.
  std::string method, structure;
  std::vector<std::string> parameter_names;
  Eigen::VectorXd parameters, parameter_std;  ///< parameter_std empty: not recorded.
  std::vector<std::string> warnings;
};

/// Reads a model file of any kind; throws std::invalid_argument naming the file and key.
IdentifiedModel load_identified_model(const std::string& path);

struct ModelReportOptions {
  std::vector<std::string> model_files;
  std::string log_file;
  /// Log columns compared; empty: each model's own input and output (the model file's).
  std::string input_column, output_column;
  /// Scored range; empty: the first model's validation range when the log is its own log,
  /// else the whole log.
  std::optional<std::pair<double, double>> range;
  ident::InitialCondition initial_condition = ident::InitialCondition::kEstimate;
  /// How to read the log (flexid log, or another tool's file: --map, --ts, ...).
  datasets::LogImportOptions log_import;
  /// Physical model for the pole-zero map and Bode plot (unless the first model is physical):
  /// parameter file, else preset name; empty: the log's preset, else model::kDefaultPreset.
  std::string preset;
  std::string params_file;
  /// Pole-zero map: "s" (continuous: discrete roots mapped by s = ln(z) / T, which at 1 kHz
  /// spreads what the z-plane bunches at z = 1) or "z".
  std::string pz_plane = "s";
  int horizon = 5;   ///< k of the k-step-ahead prediction fit.
  int max_lag = 25;  ///< Lags of the residual correlations.
  /// Interactive plots (the default) or gnuplot SVG without script (`--static`).
  PlotRendering rendering = PlotRendering::kInteractive;
  Provenance provenance;
};

/// Builds the report. Throws std::invalid_argument for unreadable/inconsistent inputs
/// (message names the file or column), std::runtime_error when gnuplot fails.
std::string build_model_report(const ModelReportOptions& options);

}  // namespace flexid::report
