#pragma once
// What the two Ceres fits of ident/ (refine and the grey-box output-error fit) share: the
// solver set-up and the mapping of a solve's end to the reports' Termination. Internal.
#include <ceres/ceres.h>

#include <string>

#include "flexid/ident/validation.hpp"

namespace flexid::ident::detail {

/// Levenberg-Marquardt on a small dense problem, silent, single-threaded (the callers
/// parallelize inside their cost evaluation when they do).
inline ceres::Solver::Options dense_lm_options(int max_iterations, double function_tolerance,
                                               double parameter_tolerance,
                                               double gradient_tolerance) {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = function_tolerance;
  so.parameter_tolerance = parameter_tolerance;
  so.gradient_tolerance = gradient_tolerance;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  return so;
}

inline Termination termination_from_ceres(ceres::TerminationType t, const std::string& message) {
  switch (t) {
    case ceres::CONVERGENCE:
      return Termination::kConverged;
    case ceres::NO_CONVERGENCE:
      return message.find("iterations") != std::string::npos ? Termination::kMaxIterations
                                                             : Termination::kNoProgress;
    default:
      return Termination::kFailed;
  }
}

}  // namespace flexid::ident::detail
