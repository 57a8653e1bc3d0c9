#pragma once
// The steady-state Kalman observer the path-following controllers run on the rig's sensors (the
// joint encoder, the strain gauges, or the tip as the rig reconstructs it): designed at the sample
// period on a model's measured outputs, found by name ("hub", "gauge1".."gauge3").
#include <Eigen/Dense>
#include <vector>

#include "flexid/model/linear_model.hpp"

namespace flexid::control {

struct ObserverOptions {
  double torque_noise_n_m = 0.05;   ///< Process noise on the input channel (std).
  double state_noise = 1e-6;        ///< Small white noise on every state (std, per step).
  double encoder_noise_rad = 5e-4;  ///< Measurement noise std.
  double gauge_noise_per_m = 2e-3;
  /// The tip as the rig reconstructs it from its sensors, tip = w . [theta, gauge1..3]
  /// (model::tip_reconstruction_weights); empty: not available. Used only for a model without a
  /// hub or gauge output (an identified torque -> tip model), which is then observed through it.
  Eigen::RowVectorXd tip_weights;
};
/// Steady-state Kalman filter at the sample period on the measured outputs (hub, gauges, or the
/// reconstructed tip).
struct ObserverDesign {
  Eigen::MatrixXd phi, gam, h, l;
  /// 0 = joint angle, 1..3 = gauge 1..3, 4 = tip reconstructed with tip_weights; rows of h.
  std::vector<int> channels;
  Eigen::RowVectorXd tip_weights;  ///< Channel 4 only: weights over [theta, gauge1..3].
};
/// Throws std::domain_error when the model has no measured or reconstructable output or is not
/// detectable.
ObserverDesign design_observer(const model::LinearModel& m, double sample_period_s,
                               const ObserverOptions& o = {});

}  // namespace flexid::control
