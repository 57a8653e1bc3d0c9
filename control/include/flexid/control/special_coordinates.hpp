#pragma once
// The special coordinate basis of a SISO model (seed App. A, Theorem 2) and its sampled-data zero
// dynamics (seed eq. 4.35): what stable inversion in special coordinates, planned trajectories
// and normal-form path following are built on.
#include <Eigen/Dense>

#include "flexid/model/linear_model.hpp"

namespace flexid::control {

/// Special coordinate basis of a SISO system (seed App. A, Theorem 2):
///   x_a' = A_aa x_a + L_ad y,  x_1' = x_2, ..., x_r' = E_da x_a + E x_d + beta u,  y = x_1,
/// with [x_a; x_d] = T x and lambda(A_aa) the invariant zeros.
struct SpecialCoordinateBasis {
  int relative_degree = 0;
  double beta = 0;          ///< C A^(r-1) B.
  Eigen::MatrixXd t;        ///< n x n state transformation.
  Eigen::MatrixXd a_aa;     ///< (n-r) x (n-r)
  Eigen::VectorXd l_ad;     ///< (n-r)
  Eigen::RowVectorXd e_da;  ///< 1 x (n-r)
  Eigen::RowVectorXd e_d;   ///< 1 x r
};
/// Throws std::domain_error when the transfer function is identically zero or D != 0.
SpecialCoordinateBasis special_coordinate_basis(const model::LinearModel& m, int output = 0,
                                                int input = 0);
/// Sampled-data zero dynamics of seed eq. (4.35): A_zD = e^{A_aa T}, B_zD = int_0^T e^{A_aa s} ds
/// L_ad.
void sampled_zero_dynamics(const SpecialCoordinateBasis& scb, double sample_period_s,
                           Eigen::MatrixXd& a_zd, Eigen::VectorXd& b_zd);

}  // namespace flexid::control
