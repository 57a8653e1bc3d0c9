#include "fit_report_print.hpp"

#include <iostream>
#include <sstream>
#include <stdexcept>

#include "command.hpp"
#include "flexid/datasets/log_io.hpp"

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
