#include "flexid/control/special_coordinates.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/control/riccati.hpp"
#include "internal.hpp"

// The special coordinate basis of a SISO model (seed App. A), its sampled zero dynamics (seed eq.
// 4.35), and the zero-dynamics pieces stable inversion, planned trajectories and pf-normal share.
namespace flexid::control {

namespace detail {

// Stable / unstable split of the zero dynamics: x_a = V_s c_s + V_u c_u, c = W^-1 x_a.
// `up_to_rad_s`: a zero counts as unstable only while its real part is at most this (rad/s);
// faster ones join the stable part's coordinates (the leader's split: see design_pf_normal).
ZeroDynamicsSplit split_zero_dynamics(const Eigen::MatrixXd& a_aa, double tol, double up_to_rad_s) {
  ZeroDynamicsSplit s;
  const Eigen::Index na = a_aa.rows();
  if (na == 0) return s;
  auto unstable = [tol, up_to_rad_s](std::complex<double> z) {
    return z.real() >= -tol * std::max(1.0, std::abs(z)) && z.real() <= up_to_rad_s;
  };
  const InvariantSubspace st =
      invariant_subspace(a_aa, [&](std::complex<double> z) { return !unstable(z); });
  const InvariantSubspace un = invariant_subspace(a_aa, unstable);
  s.vs = st.basis;
  s.vu = un.basis;
  s.ns = static_cast<int>(st.basis.cols());
  s.nu = static_cast<int>(un.basis.cols());
  if (s.ns + s.nu != na) {
    throw std::domain_error("zero dynamics: stable and unstable subspaces do not span the space");
  }
  Eigen::MatrixXd w(na, na);
  w << s.vs, s.vu;
  s.winv = w.inverse();
  s.ts = st.restriction;
  s.tu = un.restriction;
  return s;
}

Eigen::MatrixXd zero_dynamics_particular(const Eigen::Ref<const Eigen::MatrixXd>& m,
                                         const Eigen::Ref<const Eigen::VectorXd>& b) {
  const int p = static_cast<int>(b.size());
  const Eigen::VectorXd points = b;
  Eigen::MatrixXd xb = Eigen::MatrixXd::Zero(m.rows(), p);  // x_p's control points
  for (int j = 0; j < p && j < m.cols(); ++j) {
    xb.noalias() += m.col(j) * bernstein_derivative(points, j).transpose();
  }
  return xb;
}

}  // namespace detail

// ------------------------------------------------------------------ special coordinate basis
SpecialCoordinateBasis special_coordinate_basis(const model::LinearModel& m, int output,
                                                int input) {
  const int n = m.states();
  if (m.d()(output, input) != 0.0) {
    throw std::domain_error("special_coordinate_basis: needs a strictly proper channel (D = 0)");
  }
  SpecialCoordinateBasis s;
  s.relative_degree = m.relative_degree(output, input);  // throws for a zero transfer function
  const int r = s.relative_degree, na = n - r;
  const Eigen::MatrixXd& a = m.a();
  const Eigen::VectorXd b = m.b().col(input);
  Eigen::MatrixXd zd(r, n);
  zd.row(0) = m.c().row(output);
  for (int i = 1; i < r; ++i) zd.row(i) = zd.row(i - 1) * a;
  s.beta = zd.row(r - 1).dot(b);
  // Z0 = V^T (I - B C A^(r-1) / beta): Z0 B = 0, Z0 V = I, V an orthonormal basis of ker Zd
  // (seed App. A steps 2-4).
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(zd.transpose());
  const Eigen::MatrixXd qf = qr.householderQ();
  const Eigen::MatrixXd v = qf.rightCols(na);
  const Eigen::MatrixXd p = Eigen::MatrixXd::Identity(n, n) - b * zd.row(r - 1) / s.beta;
  const Eigen::MatrixXd z0 = v.transpose() * p;
  Eigen::MatrixXd t0(n, n);
  t0 << z0, zd;
  const Eigen::MatrixXd t0inv = t0.inverse();
  const Eigen::MatrixXd w = t0inv.rightCols(r);  // x = V z + W xi
  const Eigen::MatrixXd az = z0 * a * v;         // = V^T P A V
  const Eigen::MatrixXd bz = z0 * a * w;         // z' = Az z + Bz xi
  // Step 5: x_a = z - N xi with N = [n_1 .. n_{r-1}, 0], n_{r-1} = b_r, n_{j-1} = Az n_j + b_j,
  // removes x_2..x_r from the zero dynamics; L_ad = Az n_1 + b_1.
  Eigen::MatrixXd nmat = Eigen::MatrixXd::Zero(na, r);
  if (r >= 2) {
    nmat.col(r - 2) = bz.col(r - 1);
    for (int j = r - 2; j >= 1; --j) nmat.col(j - 1) = az * nmat.col(j) + bz.col(j);
    s.l_ad = az * nmat.col(0) + bz.col(0);
  } else {
    s.l_ad = bz.col(0);
  }
  s.a_aa = az;
  s.t.resize(n, n);
  s.t << z0 - nmat * zd, zd;
  // Last chain equation: x_r' = C A^r x + beta u, in the new coordinates.
  const Eigen::RowVectorXd car = zd.row(r - 1) * a;
  const Eigen::RowVectorXd in_new = car * s.t.inverse();
  s.e_da = in_new.head(na);
  s.e_d = in_new.tail(r);
  return s;
}

void sampled_zero_dynamics(const SpecialCoordinateBasis& scb, double ts, Eigen::MatrixXd& a_zd,
                           Eigen::VectorXd& b_zd) {
  const Eigen::Index na = scb.a_aa.rows();
  Eigen::MatrixXd big = Eigen::MatrixXd::Zero(na + 1, na + 1);
  big.topLeftCorner(na, na) = scb.a_aa * ts;
  big.topRightCorner(na, 1) = scb.l_ad * ts;
  const Eigen::MatrixXd e = big.exp();
  a_zd = e.topLeftCorner(na, na);
  b_zd = e.topRightCorner(na, 1);
}

}  // namespace flexid::control
