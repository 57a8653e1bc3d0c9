#include "flexid/ident/polynomial_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "flexid/model/polynomial.hpp"

namespace flexid::ident {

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
  // Steady part without bounds (the hot loop of every PEM iteration). The sums run from the
  // oldest sample to the newest, so only the last multiply-add waits for y(t-1): the others
  // overlap the previous samples' (one chain of na + nb dependent operations per sample was
  // four times slower).
  double* yp = y.data();
  for (Eigen::Index t = warm; t < n; ++t) {
    double acc = 0.0;
    for (Eigen::Index j = nb - 1; j >= 0; --j) acc += bp[j] * xp[t - j];
    for (Eigen::Index j = na - 1; j >= 1; --j) acc -= ap[j] * yp[t - j];
    yp[t] = d0 == 1.0 ? acc : acc / d0;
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
