#include "flexid/ident/polynomial_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "flexid/model/polynomial.hpp"

namespace flexid::ident {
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

Eigen::VectorXd filter(const Eigen::Ref<const Eigen::VectorXd>& num,
                       const Eigen::Ref<const Eigen::VectorXd>& den,
                       const Eigen::Ref<const Eigen::VectorXd>& x) {
  if (den.size() < 1 || den(0) == 0.0) throw std::invalid_argument("filter: den(0) must be != 0");
  const Eigen::Index n = x.size(), nb = num.size(), na = den.size();
  const double d0 = den(0);
  Eigen::VectorXd y(n);
  const Eigen::Index warm = std::min<Eigen::Index>(n, std::max(nb, na));
  const double* xp = x.data();
  const double* bp = num.data();
  const double* ap = den.data();
  for (Eigen::Index t = 0; t < warm; ++t) {
    double acc = 0.0;
    const Eigen::Index jb = std::min<Eigen::Index>(nb - 1, t);
    for (Eigen::Index j = 0; j <= jb; ++j) acc += num(j) * x(t - j);
    const Eigen::Index ja = std::min<Eigen::Index>(na - 1, t);
    for (Eigen::Index j = 1; j <= ja; ++j) acc -= den(j) * y(t - j);
    y(t) = acc / d0;
  }
  // Steady part without bounds (the hot loop of every PEM iteration).
  double* yp = y.data();
  for (Eigen::Index t = warm; t < n; ++t) {
    double acc = 0.0;
    for (Eigen::Index j = 0; j < nb; ++j) acc += bp[j] * xp[t - j];
    for (Eigen::Index j = 1; j < na; ++j) acc -= ap[j] * yp[t - j];
    yp[t] = acc / d0;
  }
  return y;
}

Eigen::VectorXd simulate(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u) {
  const Eigen::VectorXd af = model::poly_mul(m.a, m.f);
  return filter(m.b, af, u);
}

PredictorFilters predictor_filters(const PolynomialModel& m, int k) {
  if (k < 1)
    throw std::invalid_argument("predict: horizon k must be >= 1, got " + std::to_string(k));
  // H = C/A; Hbar_k = first k impulse-response terms of H. The k-step predictor is
  // yhat = Hbar_k B/(C F) u + (C - Hbar_k A)/C y (Ljung, System Identification, eq. 3.31).
  Eigen::VectorXd impulse = Eigen::VectorXd::Zero(k);
  impulse(0) = 1.0;
  const Eigen::VectorXd hbar = filter(m.c, m.a, impulse);
  PredictorFilters p;
  p.num_u = model::poly_mul(hbar, m.b);
  p.den_u = model::poly_mul(m.c, m.f);
  p.num_y = -model::poly_mul(hbar, m.a);
  p.den_y = m.c;
  Eigen::VectorXd c_pad = Eigen::VectorXd::Zero(std::max(p.num_y.size(), m.c.size()));
  c_pad.head(m.c.size()) = m.c;
  if (p.num_y.size() < c_pad.size()) {
    p.num_y.conservativeResizeLike(Eigen::VectorXd::Zero(c_pad.size()));
  }
  p.num_y += c_pad;
  // The first k coefficients vanish by construction; make that exact so yhat(t|t-k) uses no
  // y(t-j) with j < k.
  p.num_y.head(std::min<Eigen::Index>(k, p.num_y.size())).setZero();
  return p;
}

Eigen::VectorXd predict(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                        const Eigen::Ref<const Eigen::VectorXd>& y, int k) {
  if (u.size() != y.size()) throw std::invalid_argument("predict: u and y lengths differ");
  const PredictorFilters p = predictor_filters(m, k);
  return filter(p.num_u, p.den_u, u) + filter(p.num_y, p.den_y, y);
}

Eigen::VectorXd prediction_errors(const PolynomialModel& m,
                                  const Eigen::Ref<const Eigen::VectorXd>& u,
                                  const Eigen::Ref<const Eigen::VectorXd>& y) {
  return y - predict(m, u, y, 1);
}

namespace {
// num(q^-1)/den(q^-1) -> descending powers of z, both padded to the same length.
model::TransferFunction in_z(const Eigen::VectorXd& num, const Eigen::VectorXd& den, double ts) {
  const Eigen::Index n = std::max(num.size(), den.size());
  model::TransferFunction tf;
  tf.num = Eigen::VectorXd::Zero(n);
  tf.den = Eigen::VectorXd::Zero(n);
  tf.num.head(num.size()) = num;
  tf.den.head(den.size()) = den;
  tf.sample_period_s = ts;
  tf.num = model::poly_trim(tf.num, 0.0);
  return tf;
}
}  // namespace

model::TransferFunction input_transfer_function(const PolynomialModel& m) {
  return in_z(m.b.size() ? m.b : Eigen::VectorXd::Zero(1), model::poly_mul(m.a, m.f),
              m.sample_period_s);
}

model::TransferFunction noise_transfer_function(const PolynomialModel& m) {
  return in_z(m.c, m.a, m.sample_period_s);
}

model::LinearModel to_linear_model(const PolynomialModel& m) {
  return model::LinearModel::from_transfer_function(input_transfer_function(m));
}

Eigen::VectorXcd roots_in_z(const Eigen::Ref<const Eigen::VectorXd>& p) {
  if (p.size() <= 1) return Eigen::VectorXcd(0);
  return model::poly_roots(p);
}

double max_root_modulus(const Eigen::Ref<const Eigen::VectorXd>& p) {
  const Eigen::VectorXcd r = roots_in_z(p);
  return r.size() ? r.cwiseAbs().maxCoeff() : 0.0;
}

Eigen::VectorXd stabilize(const Eigen::Ref<const Eigen::VectorXd>& p, double margin) {
  Eigen::VectorXcd r = roots_in_z(p);
  bool changed = false;
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    const double mod = std::abs(r(i));
    if (mod >= 1.0 - margin) {
      // Reflection keeps |C(e^jw)| up to a constant, so the spectrum it models is unchanged.
      if (mod > 1.0) r(i) = 1.0 / std::conj(r(i));
      if (std::abs(r(i)) > 1.0 - margin) r(i) *= (1.0 - margin) / std::abs(r(i));
      changed = true;
    }
  }
  if (!changed) return p;
  // Expand prod (z - r_i) in complex arithmetic and keep the real part: eigenvalues of a high-
  // degree companion matrix are conjugate only to rounding, which poly_from_roots rejects.
  Eigen::VectorXcd c = Eigen::VectorXcd::Zero(r.size() + 1);
  c(0) = 1.0;
  for (Eigen::Index k = 0; k < r.size(); ++k) {
    for (Eigen::Index i = k + 1; i >= 1; --i) c(i) -= r(k) * c(i - 1);
  }
  return c.real();
}

}  // namespace flexid::ident
