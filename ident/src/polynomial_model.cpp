#include "flexid/ident/polynomial_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "flexid/model/polynomial.hpp"

namespace flexid::ident {

namespace {

/// One FIR term of fir_all_pole: sum_j c[j] x(t - j), j = 0..nc-1.
struct FirTerm {
  const double* c;
  Eigen::Index nc;
  const double* x;
};

/// Samples per block of fir_all_pole: the block of y and the x windows it reads stay in L1.
constexpr Eigen::Index kFilterBlock = 256;

/// y(t) = sum over terms of sum_j c[j] x(t - j) - sum_{j=1}^{na-1} a[j] y(t - j), t = 0..n-1,
/// zero initial conditions, a monic (a[0] = 1 is not read). y must not alias any x.
///
/// Written for the dependency chain, the whole cost of these filters (each PEM iteration runs
/// them over every sample): the FIR sums do not depend on y, so a block's are formed tap by tap
/// with contiguous inner loops the compiler vectorizes; the recursion then adds its terms from
/// the oldest sample to the newest, so only the last multiply-add waits for y(t - 1).
void fir_all_pole(const FirTerm* terms, int count, const double* a, Eigen::Index na, Eigen::Index n,
                  double* __restrict y) {
  Eigen::Index warm = na - 1;
  for (int k = 0; k < count; ++k) warm = std::max(warm, terms[k].nc - 1);
  warm = std::min(warm, n);
  for (Eigen::Index t = 0; t < warm; ++t) {
    double acc = 0.0;
    for (int k = 0; k < count; ++k) {
      const FirTerm& f = terms[k];
      for (Eigen::Index j = std::min(f.nc - 1, t); j >= 0; --j) acc += f.c[j] * f.x[t - j];
    }
    for (Eigen::Index j = std::min(na - 1, t); j >= 1; --j) acc -= a[j] * y[t - j];
    y[t] = acc;
  }
  for (Eigen::Index b0 = warm; b0 < n; b0 += kFilterBlock) {
    const Eigen::Index m = std::min(kFilterBlock, n - b0);
    double* __restrict yb = y + b0;
    for (Eigen::Index i = 0; i < m; ++i) yb[i] = 0.0;
    for (int k = 0; k < count; ++k) {
      const FirTerm& f = terms[k];
      for (Eigen::Index j = 0; j < f.nc; ++j) {
        const double cj = f.c[j];
        const double* __restrict xs = f.x + b0 - j;
        for (Eigen::Index i = 0; i < m; ++i) yb[i] += cj * xs[i];
      }
    }
    if (na > 1) {
      for (Eigen::Index i = 0; i < m; ++i) {
        double acc = 0.0;
        for (Eigen::Index j = na - 1; j >= 1; --j) acc += a[j] * yb[i - j];
        yb[i] -= acc;
      }
    }
  }
}

/// Coefficients divided by p(0), so the recursions never divide: into `scaled` when p(0) != 1.
const double* monic(const Eigen::Ref<const Eigen::VectorXd>& p, double d0,
                    Eigen::VectorXd& scaled) {
  if (d0 == 1.0) return p.data();
  scaled = p / d0;
  return scaled.data();
}

void check_no_alias(const Eigen::VectorXd& out, const Eigen::Ref<const Eigen::VectorXd>& x,
                    const char* who) {
  if (out.size() > 0 && out.data() == x.data()) {
    throw std::invalid_argument(std::string(who) + ": the output must not be the input vector");
  }
}

}  // namespace

void filter_into(const Eigen::Ref<const Eigen::VectorXd>& num,
                 const Eigen::Ref<const Eigen::VectorXd>& den,
                 const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::VectorXd& y) {
  if (den.size() < 1 || den(0) == 0.0) throw std::invalid_argument("filter: den(0) must be != 0");
  check_no_alias(y, x, "filter_into");
  const double d0 = den(0);
  Eigen::VectorXd num_scaled, den_scaled;  // only when den(0) != 1 (a few coefficients)
  const FirTerm term{monic(num, d0, num_scaled), num.size(), x.data()};
  const double* a = monic(den, d0, den_scaled);
  if (y.size() != x.size()) y.resize(x.size());
  fir_all_pole(&term, 1, a, den.size(), x.size(), y.data());
}

Eigen::VectorXd filter(const Eigen::Ref<const Eigen::VectorXd>& num,
                       const Eigen::Ref<const Eigen::VectorXd>& den,
                       const Eigen::Ref<const Eigen::VectorXd>& x) {
  Eigen::VectorXd y(x.size());
  filter_into(num, den, x, y);
  return y;
}

void prediction_errors_into(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                            const Eigen::Ref<const Eigen::VectorXd>& y, Eigen::VectorXd& e,
                            Eigen::VectorXd& work) {
  if (u.size() != y.size()) {
    throw std::invalid_argument("prediction_errors: u and y lengths differ");
  }
  if (m.c.size() < 1 || m.c(0) == 0.0) {
    throw std::invalid_argument("prediction_errors: C(0) must be != 0");
  }
  check_no_alias(e, u, "prediction_errors_into");
  check_no_alias(e, y, "prediction_errors_into");
  const Eigen::Index n = y.size();
  const double c0 = m.c(0);
  // e = (A y - B/F u) / C: the equation error first, then 1/C. (Not y - yhat from the
  // predictor's two filters: at 1 kHz, with C's roots near z = 1 like A's, those outputs are
  // large and nearly equal, and their difference loses digits the minimization needs.)
  Eigen::VectorXd a_scaled, b_neg, c_scaled, one_neg;
  a_scaled = m.a / c0;
  const double* c = monic(m.c, c0, c_scaled);
  if (e.size() != n) e.resize(n);
  const bool has_f = m.f.size() > 1 || (m.f.size() == 1 && m.f(0) != 1.0);
  FirTerm terms[2];
  terms[0] = {a_scaled.data(), a_scaled.size(), y.data()};
  if (!has_f) {
    b_neg = -m.b / c0;
    terms[1] = {b_neg.data(), b_neg.size(), u.data()};
  } else {
    check_no_alias(work, u, "prediction_errors_into");
    filter_into(m.b, m.f, u, work);
    one_neg = Eigen::VectorXd::Constant(1, -1.0 / c0);
    terms[1] = {one_neg.data(), 1, work.data()};
  }
  fir_all_pole(terms, 2, c, m.c.size(), n, e.data());
}

Eigen::VectorXd simulate(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u) {
  Eigen::VectorXd y;
  simulate_into(m, u, y);
  return y;
}

void simulate_into(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                   Eigen::VectorXd& y) {
  filter_into(m.b, model::poly_mul(m.a, m.f), u, y);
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
  Eigen::VectorXd e(y.size()), work;
  prediction_errors_into(m, u, y, e, work);
  return e;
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
