#pragma once
// Discrete polynomial (input-output) models in MATLAB's idpoly convention, SISO:
//   A(q) y(t) = B(q)/F(q) u(t) + C(q) e(t),
// with q^-1 the one-sample delay and polynomials in ascending powers of q^-1:
//   a = [1 a1 ... a_na], b = [0 ... 0 b1 ... b_nb] (nk leading zeros), c = [1 c1 ... c_nc],
//   f = [1 f1 ... f_nf].
// ARX: C = F = 1; ARMAX: F = 1; OE: A = C = 1.
// The type and its LTI views live in model/ (beside LinearModel) so that the model file
// (datasets/model_file.hpp) can hold one; simulation, prediction and estimation are ident/'s.
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "flexid/model/linear_model.hpp"

namespace flexid::model {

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
  /// Their names, in the same order: "a1", ..., "b1", ..., "c1", ..., "f1", ...
  std::vector<std::string> parameter_names() const;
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

/// G(z) = B/(A F) as a transfer function in positive powers of z (descending).
TransferFunction input_transfer_function(const PolynomialModel& m);
/// H(z) = C/A in positive powers of z.
TransferFunction noise_transfer_function(const PolynomialModel& m);
/// Observable canonical realization of G(z) (discrete LinearModel at the model's Ts).
LinearModel to_linear_model(const PolynomialModel& m);

}  // namespace flexid::model
