#include "flexid/model/polynomial.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace flexid::model {

Eigen::VectorXd poly_from_roots(const Eigen::Ref<const Eigen::VectorXcd>& roots) {
  Eigen::VectorXcd p = Eigen::VectorXcd::Zero(roots.size() + 1);
  p(0) = 1.0;
  for (Eigen::Index k = 0; k < roots.size(); ++k) {
    // Multiply by (s - r_k), descending order.
    for (Eigen::Index i = k + 1; i >= 1; --i) p(i) -= roots(k) * p(i - 1);
  }
  Eigen::VectorXd out(p.size());
  const double scale = p.cwiseAbs().maxCoeff();
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    if (std::abs(p(i).imag()) > 1e-8 * scale + 1e-300) {
      throw std::invalid_argument("poly_from_roots: complex roots must come in conjugate pairs");
    }
    out(i) = p(i).real();
  }
  return out;
}

Eigen::VectorXd poly_trim(const Eigen::Ref<const Eigen::VectorXd>& p, double relative_tolerance) {
  if (p.size() == 0) return Eigen::VectorXd::Zero(1);
  const double scale = p.cwiseAbs().maxCoeff();
  Eigen::Index first = 0;
  while (first + 1 < p.size() && std::abs(p(first)) <= relative_tolerance * scale) ++first;
  return p.tail(p.size() - first);
}

Eigen::VectorXcd poly_roots(const Eigen::Ref<const Eigen::VectorXd>& p_in) {
  Eigen::VectorXd p = poly_trim(p_in, 0.0);
  const Eigen::Index n = p.size() - 1;
  if (n <= 0) return Eigen::VectorXcd(0);
  if (p(0) == 0.0) throw std::invalid_argument("poly_roots: zero polynomial");
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index j = 0; j < n; ++j) companion(0, j) = -p(j + 1) / p(0);
  for (Eigen::Index i = 1; i < n; ++i) companion(i, i - 1) = 1.0;
  Eigen::EigenSolver<Eigen::MatrixXd> es(companion, false);
  return es.eigenvalues();
}

std::complex<double> poly_eval(const Eigen::Ref<const Eigen::VectorXd>& p, std::complex<double> s) {
  std::complex<double> acc = 0.0;
  for (Eigen::Index i = 0; i < p.size(); ++i) acc = acc * s + p(i);
  return acc;
}

Eigen::VectorXd poly_mul(const Eigen::Ref<const Eigen::VectorXd>& a,
                         const Eigen::Ref<const Eigen::VectorXd>& b) {
  if (a.size() == 0 || b.size() == 0) return Eigen::VectorXd::Zero(1);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(a.size() + b.size() - 1);
  for (Eigen::Index i = 0; i < a.size(); ++i) c.segment(i, b.size()) += a(i) * b;
  return c;
}

Eigen::VectorXd poly_add(const Eigen::Ref<const Eigen::VectorXd>& a,
                         const Eigen::Ref<const Eigen::VectorXd>& b) {
  const Eigen::Index n = std::max(a.size(), b.size());
  Eigen::VectorXd c = Eigen::VectorXd::Zero(n);
  c.tail(a.size()) += a;
  c.tail(b.size()) += b;
  return c;
}

}  // namespace flexid::model
