#pragma once
// Real polynomials as coefficient vectors in descending powers (MATLAB's convention):
// p(s) = p[0] s^n + p[1] s^(n-1) + ... + p[n].
#include <Eigen/Dense>
#include <complex>

namespace flexid::model {

/// Monic polynomial with the given roots; complex roots must come in conjugate pairs.
Eigen::VectorXd poly_from_roots(const Eigen::Ref<const Eigen::VectorXcd>& roots);

/// Roots by the eigenvalues of the companion matrix (leading zeros are stripped first).
Eigen::VectorXcd poly_roots(const Eigen::Ref<const Eigen::VectorXd>& p);

std::complex<double> poly_eval(const Eigen::Ref<const Eigen::VectorXd>& p, std::complex<double> s);

Eigen::VectorXd poly_mul(const Eigen::Ref<const Eigen::VectorXd>& a,
                         const Eigen::Ref<const Eigen::VectorXd>& b);
Eigen::VectorXd poly_add(const Eigen::Ref<const Eigen::VectorXd>& a,
                         const Eigen::Ref<const Eigen::VectorXd>& b);

/// Removes leading coefficients with |c| <= relative_tolerance * max|p| (at least one kept).
Eigen::VectorXd poly_trim(const Eigen::Ref<const Eigen::VectorXd>& p,
                          double relative_tolerance = 0.0);

}  // namespace flexid::model
