// Polynomials in tau on [0, 1]: monomials, Bernstein control points, equilibrated solves.
#include <algorithm>
#include <cmath>

#include "internal.hpp"
#include "inversion_internal.hpp"

namespace flexid::control::detail {

// k! / (k - j)!, 0 when j > k.
double falling(int k, int j) {
  if (j > k) return 0.0;
  double r = 1.0;
  for (int i = 0; i < j; ++i) r *= (k - i);
  return r;
}

double poly_asc(const Eigen::VectorXd& c, double x, int derivative) {
  double acc = 0.0;
  for (Eigen::Index k = c.size() - 1; k >= derivative; --k) {
    acc = acc * x + c(k) * falling(static_cast<int>(k), derivative);
  }
  return acc;
}

// The j-th derivative's control points (degree p - 1 - j; empty beyond the degree).
Eigen::VectorXd bernstein_differences(const Eigen::VectorXd& b, int j) {
  const Eigen::Index p = b.size();
  if (j >= p) return Eigen::VectorXd();
  Eigen::VectorXd w = b;
  for (int k = 1; k <= j; ++k) {
    for (Eigen::Index i = 0; i + k < p; ++i) w(i) = (p - k) * (w(i + 1) - w(i));
  }
  return w.head(p - j);
}

double de_casteljau(Eigen::VectorXd w, double tau) {
  if (w.size() == 0) return 0.0;
  for (Eigen::Index r = 1; r < w.size(); ++r)
    for (Eigen::Index k = 0; k + r < w.size(); ++k) w(k) = (1 - tau) * w(k) + tau * w(k + 1);
  return w(0);
}

// Monomial coefficients c (in tau) of the Bernstein basis of degree p - 1 on [0, 1]: c = T b.
// Unknowns in this basis make the end-derivative conditions nearly triangular in the first and
// last control points, which keeps the systems well conditioned where the monomials in tau are
// not (cond ~1e13 at p = 16).
Eigen::MatrixXd bernstein_to_monomial(int p) {
  const int deg = p - 1;
  Eigen::MatrixXd bern = Eigen::MatrixXd::Zero(p, p);
  auto binom = [](int n, int k) {
    double r = 1;
    for (int i = 1; i <= k; ++i) r = r * (n - k + i) / i;
    return r;
  };
  for (int j = 0; j <= deg; ++j)
    for (int i = 0; i <= deg - j; ++i)
      bern(j + i, j) = binom(deg, j) * binom(deg - j, i) * ((i % 2) ? -1.0 : 1.0);
  return bern;
}

// The j-th derivative of the Bernstein polynomial of degree d = b.size() - 1 with control points
// b, as control points of the same degree: d!/(d-j)! times the j-th forward differences (degree
// d - j), raised back to degree d (each raise takes convex combinations of neighbours), O(d j).
// Sums of derivatives formed this way stay on control points of the size of the polynomial's
// values; formed on monomials, their coefficients carry the factorials (u_p of seven modes:
// coefficients to 4e7 for a value of 7e-3, wrong in the third digit at tf).
Eigen::VectorXd bernstein_derivative(const Eigen::VectorXd& b, int j) {
  const Eigen::Index p = b.size();
  const int d = static_cast<int>(p) - 1;
  if (j > d) return Eigen::VectorXd::Zero(p);
  Eigen::VectorXd w(p);
  w.head(p - j) = bernstein_differences(b, j);
  // Degree q -> q + 1 in place, from the top: new_i = i/(q+1) old_(i-1) + (1 - i/(q+1)) old_i.
  for (int q = d - j; q < d; ++q) {
    w(q + 1) = w(q);
    for (int i = q; i >= 1; --i) {
      const double t = static_cast<double>(i) / (q + 1);
      w(i) = t * w(i - 1) + (1 - t) * w(i);
    }
  }
  return w;
}

Eigen::VectorXd binomial_row(int degree) {
  Eigen::VectorXd c(degree + 1);
  c(0) = 1.0;
  for (int i = 1; i <= degree; ++i) c(i) = c(i - 1) * (degree - i + 1) / i;
  return c;
}

void bernstein_basis(const Eigen::Ref<const Eigen::VectorXd>& binom, double tau,
                     Eigen::Ref<Eigen::VectorXd> out) {
  const Eigen::Index d = out.size() - 1;
  // (1 - tau)^(d - i) from the right, tau^i from the left.
  double v = 1.0;
  for (Eigen::Index i = d; i >= 0; --i, v *= 1.0 - tau) out(i) = v;
  v = 1.0;
  for (Eigen::Index i = 0; i <= d; ++i, v *= tau) out(i) *= binom(i) * v;
}

// Four samples at a time: each column's two chains of products (powers of 1 - tau, of tau) wait
// on the previous multiplication, and four independent columns fill the pipeline that one
// leaves idle. The arithmetic per column is bernstein_basis's, in the same order.
void bernstein_basis_columns(const Eigen::Ref<const Eigen::VectorXd>& binom, Eigen::Index first,
                             double ts, double tf, Eigen::Ref<Eigen::MatrixXd> out) {
  const Eigen::Index d = out.rows() - 1, cols = out.cols();
  Eigen::Index c = 0;
  for (; c + 4 <= cols; c += 4) {
    double tau[4], s[4], v[4];
    for (int l = 0; l < 4; ++l) {
      tau[l] = static_cast<double>(first + c + l) * ts / tf;
      s[l] = 1.0 - tau[l];
      v[l] = 1.0;
    }
    for (Eigen::Index i = d; i >= 0; --i) {
      for (int l = 0; l < 4; ++l) {
        out(i, c + l) = v[l];
        v[l] *= s[l];
      }
    }
    for (int l = 0; l < 4; ++l) v[l] = 1.0;
    for (Eigen::Index i = 0; i <= d; ++i) {
      for (int l = 0; l < 4; ++l) {
        out(i, c + l) *= binom(i) * v[l];
        v[l] *= tau[l];
      }
    }
  }
  for (; c < cols; ++c) {
    bernstein_basis(binom, static_cast<double>(first + c) * ts / tf, out.col(c));
  }
}

void bernstein_values(const Eigen::VectorXd& w, Eigen::Index first, double ts, double tf,
                      Eigen::Ref<Eigen::VectorXd> values) {
  if (w.size() == 0) {
    values.setZero();
    return;
  }
  constexpr Eigen::Index kBlock = 256;
  const Eigen::VectorXd binom = binomial_row(static_cast<int>(w.size()) - 1);
  Eigen::MatrixXd basis(w.size(), std::min<Eigen::Index>(kBlock, values.size()));
  for (Eigen::Index b = 0; b < values.size(); b += kBlock) {
    const Eigen::Index len = std::min(kBlock, values.size() - b);
    bernstein_basis_columns(binom, first + b, ts, tf, basis.leftCols(len));
    for (Eigen::Index c = 0; c < len; ++c) values(b + c) = w.dot(basis.col(c));
  }
}

void monomial_values(const Eigen::VectorXd& coefficients, Eigen::Index first, double ts, double tf,
                     Eigen::Ref<Eigen::VectorXd> values) {
  const Eigen::Index n = values.size(), top = coefficients.size() - 1;
  Eigen::Index c = 0;
  // Horner's rule on four samples at once (poly_asc's order of operations in each).
  for (; c + 4 <= n; c += 4) {
    double x[4], acc[4] = {0.0, 0.0, 0.0, 0.0};
    for (int l = 0; l < 4; ++l) x[l] = static_cast<double>(first + c + l) * ts / tf;
    for (Eigen::Index k = top; k >= 0; --k) {
      for (int l = 0; l < 4; ++l) acc[l] = acc[l] * x[l] + coefficients(k);
    }
    for (int l = 0; l < 4; ++l) values(c + l) = acc[l];
  }
  for (; c < n; ++c) values(c) = poly_asc(coefficients, static_cast<double>(first + c) * ts / tf);
}

// Row j: the j-th derivative at tau = 0 (at_end: tau = 1) of the Bernstein polynomial of degree
// p - 1 as a functional of its control points: d!/(d-j)! times the j-th forward (backward)
// difference of the first (last) j + 1 points.
Eigen::MatrixXd bernstein_end_derivatives(int p, bool at_end) {
  const int d = p - 1;
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(p, p);
  for (int j = 0; j <= d; ++j) {
    double binom = 1.0;  // C(j, i)
    for (int i = 0; i <= j; ++i) {
      const double f = falling(d, j) * binom;
      if (at_end)
        m(j, d - i) = ((i % 2) ? -1.0 : 1.0) * f;
      else
        m(j, i) = (((j - i) % 2) ? -1.0 : 1.0) * f;
      binom = binom * (j - i) / (i + 1);
    }
  }
  return m;
}

// The plan is stored and evaluated (here, in controller files, on the rig) as a polynomial in
// monomials of tau; a high degree with large alternating coefficients cancels catastrophically
// (seven modes: 46 coefficients up to 1e19, y_d evaluated to 3e17 m). Refuse such a plan rather
// than write it: compare with de Casteljau on the control points.
// Relative to the larger of min_scale and the polynomial's largest value.
double monomial_evaluation_error(const Eigen::VectorXd& b, const Eigen::VectorXd& c,
                                 double min_scale) {
  double err = 0.0, scale = std::max(min_scale, 1e-300);
  for (int i = 0; i <= 200; ++i) {
    const double tau = i / 200.0, v = de_casteljau(b, tau);
    scale = std::max(scale, std::abs(v));
    err = std::max(err, std::abs(v - poly_asc(c, tau)));
  }
  return err / scale;
}

// Row equilibration, then an SVD solve (p is small) that also gives the conditioning.
EquilibratedSolve solve_equilibrated(Eigen::MatrixXd m, Eigen::VectorXd rhs) {
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    const double nr = m.row(i).norm();
    if (nr > 0) {
      m.row(i) /= nr;
      rhs(i) /= nr;
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::VectorXd sv = svd.singularValues();
  EquilibratedSolve out;
  out.condition = sv(sv.size() - 1) > 0 ? sv(0) / sv(sv.size() - 1) : INFINITY;
  out.x = svd.solve(rhs);
  return out;
}

double cond_equilibrated(Eigen::MatrixXd m) {
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    const double nr = m.row(i).norm();
    if (nr > 0) m.row(i) /= nr;
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m);
  const Eigen::VectorXd sv = svd.singularValues();
  return sv(sv.size() - 1) > 0 ? sv(0) / sv(sv.size() - 1) : INFINITY;
}

}  // namespace flexid::control::detail
