#pragma once
// Range checks for numeric options: finite values inside a documented range, with a message
// that names the allowed range (CLI11's Range lets NaN through and PositiveNumber infinity).
#include <CLI/CLI.hpp>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "flexid/model/simulator.hpp"

namespace flexid::cli {

/// min <= value <= max (min < value when open_min), finite.
inline CLI::Validator finite_in(double min, double max, const std::string& unit = "",
                                bool open_min = false) {
  std::ostringstream range;
  range << (open_min ? "(" : "[") << min << ", " << max << "]" << (unit.empty() ? "" : " ") << unit;
  const std::string text = range.str();
  return CLI::Validator(
      [=](std::string& input) -> std::string {
        double v = 0.0;
        try {
          std::size_t used = 0;
          v = std::stod(input, &used);
          if (used != input.size()) return "expected a number in " + text + ", got '" + input + "'";
        } catch (const std::exception&) {
          return "expected a number in " + text + ", got '" + input + "'";
        }
        if (!std::isfinite(v) || v > max || v < min || (open_min && v == min)) {
          return "expected a finite value in " + text + ", got " + input;
        }
        return {};
      },
      "in " + text);
}

/// --integrator NAME for commands that simulate the arm, checked by model::parse_integrator
/// (the one owner of the names). Empty: the default (model::kDefaultIntegrator, or a scenario
/// file's plant.integrator).
inline CLI::Option* add_integrator_option(CLI::App* app, std::string& name) {
  return app
      ->add_option("--integrator", name,
                   "Nonlinear simulator: exponential (default; exact linear part + ETDRK4, "
                   "docs/simulator.md) or cvodes (SUNDIALS CVODES)")
      ->check(CLI::Validator(
          [](std::string& input) -> std::string {
            try {
              model::parse_integrator(input);
            } catch (const std::invalid_argument& e) {
              return e.what();
            }
            return {};
          },
          "exponential|cvodes"));
}

}  // namespace flexid::cli
