#pragma once
// Discrete polynomial (input-output) models in MATLAB's idpoly convention, SISO:
//   A(q) y(t) = B(q)/F(q) u(t) + C(q) e(t),
// with q^-1 the one-sample delay and polynomials in ascending powers of q^-1:
//   a = [1 a1 ... a_na], b = [0 ... 0 b1 ... b_nb] (nk leading zeros), c = [1 c1 ... c_nc],
//   f = [1 f1 ... f_nf].
// ARX: C = F = 1; ARMAX: F = 1; OE: A = C = 1.
#include <Eigen/Dense>
#include <string>

#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

struct PolynomialModel {
  Eigen::VectorXd a = Eigen::VectorXd::Ones(1);
  Eigen::VectorXd b;  ///< Includes the nk leading zeros.
  Eigen::VectorXd c = Eigen::VectorXd::Ones(1);
  Eigen::VectorXd f = Eigen::VectorXd::Ones(1);
  int nk = 1;
  double sample_period_s = 0.0;

  int na() const { return static_cast<int>(a.size()) - 1; }
  int nb() const { return static_cast<int>(b.size()) - nk; }
  int nc() const { return static_cast<int>(c.size()) - 1; }
  int nf() const { return static_cast<int>(f.size()) - 1; }
  /// Free parameters in the order [a1..a_na, b1..b_nb, c1..c_nc, f1..f_nf].
  Eigen::VectorXd parameters() const;
  int parameter_count() const { return na() + nb() + nc() + nf(); }
  /// "ARX(2,2,1)", "ARMAX(6,6,4,1)", "OE(2,2,1)", or "poly(na,nb,nc,nf,nk)".
  std::string structure() const;

  /// Throws std::invalid_argument unless a, c, f are monic, nk >= 0, b has >= nk entries,
  /// everything finite and the sample period positive.
  void validate() const;
};

/// Builds the model from a parameter vector in the order of parameters().
PolynomialModel with_parameters(const PolynomialModel& structure,
                                const Eigen::Ref<const Eigen::VectorXd>& theta);

/// y = (num(q^-1) / den(q^-1)) x with zero initial conditions (MATLAB filter); den(0) != 0.
Eigen::VectorXd filter(const Eigen::Ref<const Eigen::VectorXd>& num,
                       const Eigen::Ref<const Eigen::VectorXd>& den,
                       const Eigen::Ref<const Eigen::VectorXd>& x);

/// Noise-free simulation y = B/(A F) u, zero initial conditions.
Eigen::VectorXd simulate(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u);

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

/// One-step prediction errors e(t) = y(t) - yhat(t | t-1).
Eigen::VectorXd prediction_errors(const PolynomialModel& m,
                                  const Eigen::Ref<const Eigen::VectorXd>& u,
                                  const Eigen::Ref<const Eigen::VectorXd>& y);

/// G(z) = B/(A F) as a transfer function in positive powers of z (descending).
model::TransferFunction input_transfer_function(const PolynomialModel& m);
/// H(z) = C/A in positive powers of z.
model::TransferFunction noise_transfer_function(const PolynomialModel& m);
/// Observable canonical realization of G(z) (discrete LinearModel at the model's Ts).
model::LinearModel to_linear_model(const PolynomialModel& m);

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
