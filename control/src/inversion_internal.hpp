#pragma once
// Helpers shared by the stable-inversion planners and InversionPlan's evaluation (control/src, not
// installed): polynomials on monomials and Bernstein control points, equilibrated solves, and the
// planner in special coordinates.
#include <Eigen/Dense>
#include <cmath>
#include <optional>

#include "flexid/control/stable_inversion.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::control::detail {

// bernstein.cpp: polynomials in tau on [0, 1], on monomials (ascending coefficients) and on
// Bernstein control points.
double falling(int k, int j);
double poly_asc(const Eigen::VectorXd& c, double x, int derivative = 0);
Eigen::VectorXd bernstein_differences(const Eigen::VectorXd& b, int j);
double de_casteljau(Eigen::VectorXd w, double tau);
Eigen::MatrixXd bernstein_end_derivatives(int p, bool at_end);

inline constexpr double kMonomialEvaluationTolerance = 1e-6;
double monomial_evaluation_error(const Eigen::VectorXd& b, const Eigen::VectorXd& c,
                                 double min_scale);

struct EquilibratedSolve {
  Eigen::VectorXd x;
  double condition = INFINITY;
};
EquilibratedSolve solve_equilibrated(Eigen::MatrixXd m, Eigen::VectorXd rhs);
double cond_equilibrated(Eigen::MatrixXd m);

// inversion_special_coordinates.cpp: the plan in the special coordinate basis (seed App. A), or
// nothing when the task or model is for the transfer-function form.
std::optional<InversionPlan> plan_in_special_coordinates(const model::LinearModel& g, int output,
                                                         int input, const InversionTask& task);

}  // namespace flexid::control::detail
