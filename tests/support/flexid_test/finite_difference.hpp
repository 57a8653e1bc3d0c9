#pragma once
// The one finite-difference check for hand-written Jacobians: central differences with a
// relative step, compared entrywise by matrices_near.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>

#include "flexid_test/matrix_compare.hpp"

namespace flexid::test {

inline Eigen::MatrixXd central_difference_jacobian(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
    double relative_step = 1e-6) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd j(f0.size(), x.size());
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    const double h = relative_step * std::max(1.0, std::abs(x(k)));
    Eigen::VectorXd xp = x, xm = x;
    xp(k) += h;
    xm(k) -= h;
    j.col(k) = (f(xp) - f(xm)) / (2.0 * h);
  }
  return j;
}

inline ::testing::AssertionResult jacobian_matches_finite_differences(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
    const Eigen::MatrixXd& analytic, const Eigen::VectorXd& x, double rel_tol = 1e-5,
    double abs_tol = 1e-7) {
  return matrices_near(analytic, central_difference_jacobian(f, x), rel_tol, abs_tol);
}

}  // namespace flexid::test
