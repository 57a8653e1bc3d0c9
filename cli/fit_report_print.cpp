#include "fit_report_print.hpp"

#include <iostream>
#include <sstream>
#include <stdexcept>

#include "command.hpp"
#include "flexid/datasets/log_io.hpp"
#include "output.hpp"

namespace flexid::cli {

bool looks_like_range(const std::string& text) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) return false;
  try {
    std::size_t p1 = 0, p2 = 0;
    std::stod(text.substr(0, colon), &p1);
    std::stod(text.substr(colon + 1), &p2);
    return p1 == colon && p2 == text.size() - colon - 1;
  } catch (const std::exception&) {
    return false;
  }
}

std::pair<double, double> parse_range(const std::string& text, const std::string& option) {
  if (!looks_like_range(text)) {
    throw UsageError(option + ": expected T0:T1 in seconds, got '" + text + "'");
  }
  const auto colon = text.find(':');
  const double t0 = std::stod(text.substr(0, colon)), t1 = std::stod(text.substr(colon + 1));
  if (!(t1 > t0)) throw UsageError(option + ": T1 must be greater than T0 in '" + text + "'");
  return {t0, t1};
}

std::pair<double, double> parse_band(const std::string& text, const std::string& option) {
  const auto colon = text.find(':');
  if (!looks_like_range(text)) {
    throw UsageError(option + " " + text + ": expected F0:F1 with 0 <= F0 < F1 [Hz]");
  }
  const double f0 = std::stod(text.substr(0, colon)), f1 = std::stod(text.substr(colon + 1));
  if (!(f0 >= 0.0 && f1 > f0)) {
    throw UsageError(option + " " + text + ": expected F0:F1 with 0 <= F0 < F1 [Hz]");
  }
  return {f0, f1};
}

std::string with_flag_names(std::string message,
                            const std::vector<std::pair<std::string, std::string>>& names) {
  for (const auto& [from, to] : names) {
    const auto at = message.find(from);
    if (at != std::string::npos) message.replace(at, from.size(), to);
  }
  return message;
}

void add_initial_condition_option(CLI::App* cmd, std::string& value) {
  cmd->add_option("--initial-condition", value,
                  "Start of the validation simulation and predictor: estimate (least squares on "
                  "the validation data, as MATLAB's compare) | zero")
      ->capture_default_str()
      ->check(CLI::IsMember({"estimate", "zero"}));
}

ident::InitialCondition parse_initial_condition(const std::string& text) {
  if (text == "estimate") return ident::InitialCondition::kEstimate;
  if (text == "zero") return ident::InitialCondition::kZero;
  throw UsageError("--initial-condition must be estimate or zero, got '" + text + "'");
}

void run_with_usage_errors(const std::function<void()>& body) {
  try {
    body();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  } catch (const std::out_of_range& e) {
    throw UsageError(e.what());
  }
}

}  // namespace flexid::cli

namespace flexid::cli {

nlohmann::json fit_json(const ident::Fit& f) {
  return {{"percent", to_json(f.percent)}, {"label", f.label()}};
}

nlohmann::json residual_test_json(const ident::ResidualTest& r) {
  return {{"samples", r.samples},
          {"max_lag", r.max_lag},
          {"confidence", r.confidence},
          {"bound", to_json(r.bound)},
          {"autocorrelation_violations", r.autocorrelation_violations},
          {"cross_correlation_violations", r.cross_correlation_violations},
          {"ljung_box_statistic", to_json(r.ljung_box_statistic)},
          {"ljung_box_threshold", to_json(r.ljung_box_threshold)},
          {"cross_statistic", to_json(r.cross_statistic)},
          {"cross_threshold", to_json(r.cross_threshold)},
          {"white", r.white},
          {"independent", r.independent}};
}

nlohmann::json fit_report_json(const ident::FitReport& r) {
  nlohmann::json j = {{"method", r.method},
                      {"structure", r.structure},
                      {"termination", ident::to_string(r.termination)},
                      {"converged", r.converged()},
                      {"message", r.message},
                      {"iterations", r.iterations},
                      {"initial_cost", to_json(r.initial_cost)},
                      {"final_cost", to_json(r.final_cost)},
                      {"samples", r.samples},
                      {"parameters", r.parameters},
                      {"simulation_fit", fit_json(r.simulation_fit)},
                      {"loss", to_json(r.loss)},
                      {"aic", to_json(r.aic)},
                      {"bic", to_json(r.bic)},
                      {"fpe", to_json(r.fpe)},
                      {"warnings", r.warnings}};
  if (r.prediction_fit) j["prediction_fit"] = fit_json(*r.prediction_fit);
  if (r.residuals) j["residuals"] = residual_test_json(*r.residuals);
  if (r.validation_simulation_fit) {
    j["validation_simulation_fit"] = fit_json(*r.validation_simulation_fit);
  }
  if (r.validation_prediction_fit) {
    j["validation_prediction_fit"] = fit_json(*r.validation_prediction_fit);
  }
  if (r.validation_residuals)
    j["validation_residuals"] = residual_test_json(*r.validation_residuals);
  return j;
}

nlohmann::json validation_json(const ident::Validation& v) {
  nlohmann::json j = {{"simulation_fit", fit_json(v.simulation)},
                      {"prediction_fit", fit_json(v.prediction)},
                      {"residuals", residual_test_json(v.residuals)},
                      {"warnings", v.warnings}};
  if (v.x0.size() > 0) j["x0"] = to_json(v.x0);
  return j;
}

}  // namespace flexid::cli
