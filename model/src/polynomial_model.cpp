#include "flexid/model/polynomial_model.hpp"

#include <cmath>
#include <stdexcept>

#include "flexid/model/polynomial.hpp"

namespace flexid::model {
namespace {

void check_monic(const Eigen::VectorXd& p, const char* name) {
  if (p.size() < 1 || p(0) != 1.0) {
    throw std::invalid_argument(std::string("PolynomialModel: ") + name +
                                " must be monic (first coefficient 1)");
  }
}

}  // namespace

Eigen::VectorXd PolynomialModel::parameters() const {
  Eigen::VectorXd theta(parameter_count());
  int k = 0;
  for (int i = 1; i <= na(); ++i) theta(k++) = a(i);
  for (int i = 0; i < nb(); ++i) theta(k++) = b(nk + i);
  for (int i = 1; i <= nc(); ++i) theta(k++) = c(i);
  for (int i = 1; i <= nf(); ++i) theta(k++) = f(i);
  return theta;
}

std::vector<std::string> PolynomialModel::parameter_names() const {
  std::vector<std::string> names;
  names.reserve(parameter_count());
  const auto add = [&](char letter, int count) {
    for (int i = 1; i <= count; ++i) names.push_back(letter + std::to_string(i));
  };
  add('a', na());
  add('b', nb());
  add('c', nc());
  add('f', nf());
  return names;
}

std::string PolynomialModel::structure() const {
  const auto s = [](int v) { return std::to_string(v); };
  if (nc() == 0 && nf() == 0) return "ARX(" + s(na()) + "," + s(nb()) + "," + s(nk) + ")";
  if (nf() == 0) return "ARMAX(" + s(na()) + "," + s(nb()) + "," + s(nc()) + "," + s(nk) + ")";
  if (na() == 0 && nc() == 0) return "OE(" + s(nb()) + "," + s(nf()) + "," + s(nk) + ")";
  return "poly(" + s(na()) + "," + s(nb()) + "," + s(nc()) + "," + s(nf()) + "," + s(nk) + ")";
}

void PolynomialModel::validate() const {
  check_monic(a, "a");
  check_monic(c, "c");
  check_monic(f, "f");
  if (nk < 0) throw std::invalid_argument("PolynomialModel: nk must be >= 0");
  if (b.size() < nk) {
    throw std::invalid_argument("PolynomialModel: b must hold the nk = " + std::to_string(nk) +
                                " leading zeros");
  }
  for (int i = 0; i < nk; ++i) {
    if (b(i) != 0.0) throw std::invalid_argument("PolynomialModel: b's first nk entries must be 0");
  }
  if (!a.allFinite() || !b.allFinite() || !c.allFinite() || !f.allFinite()) {
    throw std::invalid_argument("PolynomialModel: non-finite coefficient");
  }
  if (!(sample_period_s > 0.0) || !std::isfinite(sample_period_s)) {
    throw std::invalid_argument("PolynomialModel: sample period must be > 0 s");
  }
}

PolynomialModel with_parameters(const PolynomialModel& s,
                                const Eigen::Ref<const Eigen::VectorXd>& theta) {
  if (theta.size() != s.parameter_count()) {
    throw std::invalid_argument("with_parameters: " + std::to_string(theta.size()) +
                                " parameters for a structure with " +
                                std::to_string(s.parameter_count()));
  }
  PolynomialModel m = s;
  int k = 0;
  for (int i = 1; i <= s.na(); ++i) m.a(i) = theta(k++);
  for (int i = 0; i < s.nb(); ++i) m.b(s.nk + i) = theta(k++);
  for (int i = 1; i <= s.nc(); ++i) m.c(i) = theta(k++);
  for (int i = 1; i <= s.nf(); ++i) m.f(i) = theta(k++);
  return m;
}

namespace {
// num(q^-1)/den(q^-1) -> descending powers of z, both padded to the same length.
TransferFunction in_z(const Eigen::VectorXd& num, const Eigen::VectorXd& den, double ts) {
  const Eigen::Index n = std::max(num.size(), den.size());
  TransferFunction tf;
  tf.num = Eigen::VectorXd::Zero(n);
  tf.den = Eigen::VectorXd::Zero(n);
  tf.num.head(num.size()) = num;
  tf.den.head(den.size()) = den;
  tf.sample_period_s = ts;
  tf.num = poly_trim(tf.num, 0.0);
  return tf;
}
}  // namespace

TransferFunction input_transfer_function(const PolynomialModel& m) {
  return in_z(m.b.size() ? m.b : Eigen::VectorXd::Zero(1), poly_mul(m.a, m.f), m.sample_period_s);
}

TransferFunction noise_transfer_function(const PolynomialModel& m) {
  return in_z(m.c, m.a, m.sample_period_s);
}

LinearModel to_linear_model(const PolynomialModel& m) {
  return LinearModel::from_transfer_function(input_transfer_function(m));
}

}  // namespace flexid::model
