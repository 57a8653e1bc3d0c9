#pragma once
// What `flexid identify` and `flexid validate` share: reading the log, time ranges, the
// initial-condition option and the mapping of bad input to usage errors.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/ident/validation.hpp"

namespace flexid::cli {

/// "T0:T1" with two numbers.
bool looks_like_range(const std::string& text);
/// Throws UsageError naming `option` unless text is T0:T1 with T1 > T0.
std::pair<double, double> parse_range(const std::string& text, const std::string& option);

/// Throws UsageError naming `option` unless text is F0:F1 [Hz] with 0 <= F0 < F1.
std::pair<double, double> parse_band(const std::string& text, const std::string& option);

/// A library's std::invalid_argument message with its parameter names said as this command's
/// flags (the first occurrence of each `from` replaced by its `to`).
std::string with_flag_names(std::string message,
                            const std::vector<std::pair<std::string, std::string>>& names);

/// Adds --initial-condition (estimate | zero, default estimate as MATLAB's compare) to cmd.
void add_initial_condition_option(CLI::App* cmd, std::string& value);
/// "estimate" or "zero" -> the enum; throws UsageError otherwise.
ident::InitialCondition parse_initial_condition(const std::string& text);

/// Runs a subcommand body; std::invalid_argument and std::out_of_range (bad data, missing
/// columns) become UsageError (exit code 2 with the message).
void run_with_usage_errors(const std::function<void()>& body);

}  // namespace flexid::cli

// The JSON forms of the fit reports (docs/cli.md, "--format json"): the same names as the model
// file's fit keys where both exist.
#include <nlohmann/json.hpp>

namespace flexid::cli {
nlohmann::json fit_json(const ident::Fit& f);
nlohmann::json residual_test_json(const ident::ResidualTest& r);
nlohmann::json fit_report_json(const ident::FitReport& r);
nlohmann::json validation_json(const ident::Validation& v);
}  // namespace flexid::cli
