#pragma once
// Normal-form path following (seed sec. 4.2, App. A, eqs. 4.27-4.38; the design is derived in
// docs/control.md). The plan's state trajectories are planned_trajectory.hpp's.
//
// "pf-normal": the follower u = (-k_c e + y_d^(r)(gamma) - ...)/beta linearizes the integrator
// chain of a redefined output y~ = y + F x_a (F stabilizes the zero dynamics; with F = 0 this is
// seed eq. 4.38), the path y_d(gamma) is the stable-inversion output at t = gamma tf, and the
// leader gamma^(r) = w is a receding-horizon feedback on the sampled unstable zero dynamics
// (seed eq. 4.35) that chooses the path speed so that the unstable part of x_a stays at the
// bounded solution along the path.
#include <Eigen/Dense>
#include <memory>

#include "flexid/control/controller.hpp"
#include "flexid/control/observer.hpp"
#include "flexid/control/planned_trajectory.hpp"
#include "flexid/control/special_coordinates.hpp"
#include "flexid/control/stable_inversion.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::control {

struct NormalFormDesignOptions {
  /// The path geometry: y_d(gamma) is the stable-inversion output planned for this task at
  /// t = gamma tf (so gamma' = 1/tf is the nominal timing), held at yf for gamma >= 1.
  InversionTask task;
  double sample_period_s = 1e-3;
  /// All r eigenvalues of A_rm - B_rm k_c (seed eq. 4.38) [rad/s].
  /// -120: on the ist-rig simulator -40 lets a 1 N m step bend the beam past 0.1 L
  /// (docs/control.md); faster still helps in simulation but amplifies sensor noise on the rig.
  double chain_pole_rad_s = -120.0;
  /// F places eig(A_aa - L_ad F) at the stable zeros (unchanged) and the mirror images of the
  /// unstable ones (-|Re z| + j Im z, the minimum-energy stabilization), with decay rate at least
  /// this [rad/s] (imaginary-axis zeros). Without unstable zeros F = 0: seed eq. 4.38 literally.
  /// F != 0 is needed because at rest the path has no authority over the zero dynamics.
  double zero_dynamics_min_decay_rad_s = 1.0;
  /// Leader: gamma^(r) = w filters the commanded path speed with r - 1 poles here [rad/s].
  double leader_pole_rad_s = -20.0;
  /// Leader feedback horizon H (eq. 4.35 with period H) [s] and weight rho (0 = largest
  /// correction, larger = closer to the nominal timing; < 0 disables the feedback).
  double leader_horizon_s = 0.1;
  double leader_weight = 1.0;
  /// gamma' limits relative to 1/tf while the leader moves (dynamic task R2: gamma' > 0).
  double min_speed = 0.25, max_speed = 2.0;
  ObserverOptions observer;
  /// The path table runs to max(settle time, tf) + this.
  double tail_s = 0.5;
};

struct NormalFormDesign {
  InversionPlan plan;
  SpecialCoordinateBasis scb;
  Eigen::RowVectorXd k_c;                ///< Chain gains (r).
  Eigen::RowVectorXd f;                  ///< Zero-dynamics gain F (n - r).
  Eigen::VectorXcd zero_dynamics_poles;  ///< eig(A_aa - L_ad F).
  Eigen::MatrixXd a_zd;                  ///< Seed eq. (4.35) at the sample period.
  Eigen::VectorXd b_zd;
  int unstable_zeros = 0;
  /// Unstable zeros the leader predicts over its horizon (Re z H <= 30); faster ones are held
  /// by F alone.
  int leader_zeros = 0;
  /// Rows gamma_i = i T / tf: [y_d, f_0..f_r (gamma-derivatives of y~_d), unstable coordinates
  /// of x_a along the path (n_u), their gamma-derivative (n_u)].
  Eigen::MatrixXd path_table;
  double gamma_step = 0;
  model::LinearModel model;
  std::shared_ptr<const Controller> controller;
};
/// Throws std::invalid_argument (bad options, discrete model) and std::domain_error (no tip or
/// measured output, relative degree 0 or above 4, an impossible plan, zero dynamics not
/// stabilizable through y).
NormalFormDesign design_pf_normal(const model::LinearModel& plant,
                                  const NormalFormDesignOptions& o);

}  // namespace flexid::control
