#pragma once
// Before an identification experiment moves the arm (flexid rig excite, and flexid simulate as a
// warning): does the excitation stay within the rig's limits? The commanded peak is exact
// (datasets::Excitation::peak); the tip deflection, the joint's excursion and, under the joint
// PD, the torque are predicted by the linear model of the rig's parameters (Hermite elements,
// ZOH at the loop period; the PD without its velocity filter), driven by the sampled excitation.
// A torque beyond the limit would be clamped by the supervisor (the experiment would not be the
// one designed); a deflection beyond the limit would trip it.
#include <string>
#include <vector>

#include "flexid/datasets/excitation.hpp"
#include "flexid/model/params.hpp"
#include "flexid/rig/safety.hpp"

namespace flexid::rig {

struct ExcitationCheckOptions {
  double sample_period_s = 1e-3;
  double duration_s = 10.0;  ///< Simulated length (the run's; at most max_duration_s).
  double max_duration_s = 120.0;
  int elements = 2;  ///< Hermite elements of the prediction model (two resolve two modes).
};

struct ExcitationCheck {
  bool joint_reference = false;  ///< joint-* excitation: the torque is the PD's.
  double peak_command = 0.0;     ///< N m, or rad for a joint reference.
  double predicted_peak_torque_n_m = 0.0;
  double predicted_peak_tip_deflection_m = 0.0;
  double predicted_joint_min_rad = 0.0, predicted_joint_max_rad = 0.0;
  double simulated_s = 0.0;
  /// Limits the excitation breaks (torque: exact for open loop; deflection: predicted), each a
  /// sentence with the figures and the limit.
  std::vector<std::string> violations;
  /// Predicted joint excursion beyond the soft limits: a warning only (open-loop torque on a
  /// free hub drifts by an amount Coulomb friction, which the linear model lacks, decides).
  std::vector<std::string> warnings;
};

/// Throws std::invalid_argument for a sample period or duration that is not > 0.
ExcitationCheck check_excitation(const datasets::Excitation& excitation,
                                 const model::PhysicalParams& params, const SafetyLimits& limits,
                                 const ExcitationCheckOptions& options = {});

}  // namespace flexid::rig
