#pragma once
// Closed-form state trajectories of a stable-inversion plan (seed ch. 3, App. A).
//
// planned_trajectory(): the model state x_d(kT) along a plan, without integrating the model.
// In the special coordinate basis (seed App. A) the chain states are the planned output's
// derivatives (a polynomial) and the zero dynamics x_a' = A_aa x_a + L_ad y_d is solved exactly:
// the particular solution of a polynomial input is a polynomial (coefficients by repeated solves
// with A_aa), the homogeneous part lives in the stable invariant subspace only (the plan's
// unstable-mode conditions make its unstable part vanish at 0 and tf), so it is propagated
// forward by one small exponential per sample and nothing grows.
#include <Eigen/Dense>

#include "flexid/control/stable_inversion.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::control {

struct PlannedTrajectory {
  Eigen::MatrixXd x;  ///< samples x n: model state x_d(kT) along the plan.
  /// planned_trajectory_rows only (x is then empty): rows x_d(kT), rows x samples.
  Eigen::MatrixXd projected;
  Eigen::VectorXd u;  ///< samples: open-loop input u_ol(kT).
  /// true: closed form; false: the plan is not trackable exactly from rest (fewer output
  /// conditions than states, or no hold after tf, e.g. seed eq. 3.20's set) or the zero
  /// dynamics is singular, and the state came from an RK4 replay of u_ol (20 substeps).
  bool closed_form = true;
  /// Unstable-subspace part of the zero-dynamics initial/final mismatch, relative to the zero
  /// dynamics' scale (what the closed form drops; ~1e-10 for a good plan).
  double dropped_unstable_part = 0;
};
/// The plan must have been made for channel (output, input) of g. Throws std::invalid_argument
/// for a discrete or multi-input model, a bad period or samples < 1.
PlannedTrajectory planned_trajectory(const InversionPlan& plan, const model::LinearModel& g,
                                     double sample_period_s, int samples, int output = 0,
                                     int input = 0);
/// The same trajectory seen through `rows` (k x n, e.g. the hub's C and C A): `projected` =
/// rows x_d(kT) (k x samples), without forming the whole state trajectory (x and u are left
/// empty: plan.tabulate_input gives u). Both are computed
/// in chunks of 256 samples. Throws std::invalid_argument as planned_trajectory, and when rows
/// does not have n columns.
PlannedTrajectory planned_trajectory_rows(const InversionPlan& plan, const model::LinearModel& g,
                                          const Eigen::Ref<const Eigen::MatrixXd>& rows,
                                          double sample_period_s, int samples, int output = 0,
                                          int input = 0);

}  // namespace flexid::control
