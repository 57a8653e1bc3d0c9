#pragma once
// From an identified discrete model to the continuous transfer function of seed eq. (5.1):
// numerator, denominator, zeros, poles, and which zeros are non-minimum phase. Tustin (with
// optional prewarp) or the exact ZOH inverse, both through model::d2c.
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "flexid/ident/polynomial_model.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

struct ContinuousOptions {
  model::DiscretizationMethod method = model::DiscretizationMethod::kTustin;
  /// Tustin only: frequency matched exactly (rad/s); 0 = plain bilinear map.
  double prewarp_rad_s = 0.0;
  /// Zeros with |Re| below this relative to their modulus count as on the imaginary axis
  /// (neither minimum nor non-minimum phase is certain).
  double imaginary_axis_tolerance = 1e-9;
};

struct ContinuousModel {
  model::LinearModel model;    ///< Continuous state space.
  model::TransferFunction tf;  ///< num/den in descending powers of s.
  Eigen::VectorXcd poles, zeros;
  /// Per zero: Re > 0.
  std::vector<bool> non_minimum_phase;
  /// Per zero: a Tustin image of a discrete zero at z = infinity (the discrete model's relative
  /// degree); it sits at s = 2/T (or the prewarped equivalent) and carries no physics.
  std::vector<bool> discretization_artifact;
  std::string method;  ///< "tustin", "tustin (prewarp 120 rad/s)", "zoh".
  std::vector<std::string> warnings;

  int non_minimum_phase_count(bool include_artifacts = false) const;
  /// Non-minimum-phase zeros that are not discretization artifacts.
  Eigen::VectorXcd non_minimum_phase_zeros() const;
};

/// Throws std::invalid_argument when the model is not discrete, std::domain_error when it has
/// no continuous equivalent (ZOH: poles on the negative real axis; Tustin: a pole at z = -1).
ContinuousModel to_continuous(const model::TransferFunction& discrete,
                              const ContinuousOptions& options = {});
/// G(z) = B/(A F) of the polynomial model.
ContinuousModel to_continuous(const PolynomialModel& discrete,
                              const ContinuousOptions& options = {});
/// One channel of a discrete state-space model.
ContinuousModel to_continuous(const model::LinearModel& discrete,
                              const ContinuousOptions& options = {}, int output = 0, int input = 0);

}  // namespace flexid::ident
