#pragma once
// Simulation and prediction of discrete polynomial models (model/polynomial_model.hpp: the
// idpoly convention A(q) y = B(q)/F(q) u + C(q) e, polynomials ascending in q^-1).
#include <Eigen/Dense>
#include <string>

#include "flexid/model/linear_model.hpp"
#include "flexid/model/polynomial_model.hpp"

namespace flexid::ident {

// The model type and its LTI views (model/polynomial_model.hpp), under the names ident/ has
// always used.
using model::input_transfer_function;
using model::noise_transfer_function;
using model::PolynomialModel;
using model::to_linear_model;
using model::with_parameters;

/// y = (num(q^-1) / den(q^-1)) x with zero initial conditions (MATLAB filter); den(0) != 0.
Eigen::VectorXd filter(const Eigen::Ref<const Eigen::VectorXd>& num,
                       const Eigen::Ref<const Eigen::VectorXd>& den,
                       const Eigen::Ref<const Eigen::VectorXd>& x);

/// filter() into a caller-held vector, resized only when its size is not x's: the form for
/// loops (an iteration reuses the vector and touches no new memory). y must not be x.
void filter_into(const Eigen::Ref<const Eigen::VectorXd>& num,
                 const Eigen::Ref<const Eigen::VectorXd>& den,
                 const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::VectorXd& y);

/// Noise-free simulation y = B/(A F) u, zero initial conditions.
Eigen::VectorXd simulate(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u);
/// simulate() into a caller-held vector, resized only when its size is not u's (the fit
/// report's form: its buffer is kept between fits). y must not be u.
void simulate_into(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                   Eigen::VectorXd& y);

/// k-step-ahead prediction yhat(t | t - k) from past y and u (k >= 1); k = 1 is the one-step
/// predictor whose error is the PEM residual. For OE (no noise model) it equals simulate().
/// Zero initial conditions.
Eigen::VectorXd predict(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                        const Eigen::Ref<const Eigen::VectorXd>& y, int k = 1);

/// The k-step predictor as two filters, yhat = num_u/den_u u + num_y/den_y y, with
/// den_u = C F and den_y = C (what predict() runs; also the basis of its initial-condition
/// response, see validation.hpp). Throws std::invalid_argument unless k >= 1.
struct PredictorFilters {
  Eigen::VectorXd num_u, den_u, num_y, den_y;
};
PredictorFilters predictor_filters(const PolynomialModel& m, int k);

/// One-step prediction errors e(t) = y(t) - yhat(t | t-1), computed as (A y - B/F u) / C
/// (zero initial conditions).
Eigen::VectorXd prediction_errors(const PolynomialModel& m,
                                  const Eigen::Ref<const Eigen::VectorXd>& u,
                                  const Eigen::Ref<const Eigen::VectorXd>& y);
/// prediction_errors() into caller-held vectors (e, and `work` for B/F u when F != 1), resized
/// only when their sizes differ: what the prediction-error iterations evaluate at every trial.
void prediction_errors_into(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                            const Eigen::Ref<const Eigen::VectorXd>& y, Eigen::VectorXd& e,
                            Eigen::VectorXd& work);

/// Roots of a polynomial in q^-1 (ascending powers, p(0) != 0) as z-plane values: the roots of
/// z^n p(z^-1).
Eigen::VectorXcd roots_in_z(const Eigen::Ref<const Eigen::VectorXd>& p_in_q_inverse);
/// Reflects roots outside (or on) the unit circle to 1/conj(root) * (1 - margin) and returns the
/// monic polynomial in q^-1; unchanged when all roots are inside. Used to keep C and F stable.
Eigen::VectorXd stabilize(const Eigen::Ref<const Eigen::VectorXd>& p_in_q_inverse,
                          double margin = 1e-6);
/// max |root| of a polynomial in q^-1 (0 for degree 0).
double max_root_modulus(const Eigen::Ref<const Eigen::VectorXd>& p_in_q_inverse);

}  // namespace flexid::ident
