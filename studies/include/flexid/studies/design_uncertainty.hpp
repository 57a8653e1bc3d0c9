#pragma once
// How far the identified model's uncertainty moves a stable-inversion plan (flexid design
// inversion --uncertainty): the non-minimum-phase zeros the plan is built around, with their
// first-order confidence (ident/uncertainty.hpp), and the planned feedforward (torque, or the
// joint reference of the joint-input variant) as an envelope over designs on models drawn from
// the parameter covariance (Monte Carlo: the plan is a nonlinear function of the zeros, and a
// zero that crosses the imaginary axis changes the plan's structure, which no linearization
// sees).
#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/uncertainty.hpp"
#include "flexid/studies/design_task.hpp"

namespace flexid::studies {

struct DesignUncertaintyOptions {
  int samples = 200;       ///< Models drawn from N(theta, Sigma).
  std::uint64_t seed = 1;  ///< Reproducible draws (ident::sample_models).
  /// Called after each sampled design with (done, samples): progress for long runs.
  std::function<void(int, int)> progress;
};

/// A nominal unstable zero of the design model (s-plane, rad/s) with its first-order confidence
/// through the model's continuous map, and the spread of the nearest unstable zero of the sampled
/// design models.
struct UncertainZero {
  ident::RootConfidence linearized;  ///< value = the nominal zero; covariance of (Re, Im).
  double sampled_re_std = 0.0, sampled_im_std = 0.0;
  int sampled = 0;  ///< Sampled designs that had an unstable zero to match.
};

struct DesignUncertainty {
  std::string signal;  ///< "torque_Nm" (feedforward u_ol) or "joint_ref_rad" (planned theta_r).
  double sample_period_s = 0.0;
  /// Pointwise over the nominal plan's table (time k T): the nominal plan, the sampled plans'
  /// mean and standard deviation, their 2.5 / 97.5 % quantiles and their extremes. A sampled
  /// table shorter than the nominal one holds its last value (the plan is at rest), a longer one
  /// is cut.
  Eigen::VectorXd time_s, nominal, mean, std_dev, lower_2_5, upper_97_5, minimum, maximum;
  double nominal_peak = 0.0;                               ///< max |nominal|
  double peak_mean = 0.0, peak_std = 0.0, peak_max = 0.0;  ///< Of each sampled plan's max |.|
  int samples = 0, designed = 0;                           ///< Drawn, and designed without error.
  /// Sampled design models with another count of unstable zeros than the nominal one: the plan
  /// changed structure (a zero crossed the imaginary axis, or left the band design keeps).
  int changed_unstable_zero_count = 0;
  std::vector<UncertainZero> unstable_zeros;
  /// Distinct reasons sampled designs failed, with their counts ("design: ...: 3").
  std::vector<std::string> failures;
};

/// Throws std::invalid_argument when the file is not a polynomial model with a finite parameter
/// covariance (standard deviations, and correlations when recorded), when task.kind is not an
/// inversion, or what design_from_model throws for the nominal design.
DesignUncertainty design_uncertainty(const datasets::ModelFile& file, const std::string& where,
                                     const DesignTask& task,
                                     const DesignUncertaintyOptions& options = {});

}  // namespace flexid::studies
