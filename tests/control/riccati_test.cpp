#include "flexid/control/riccati.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flexid/model/flexible_link.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::control {
namespace {

using flexid::test::matrices_near;

// Seed eq. (4.23), states [theta', eta1', eta2', theta, eta1, eta2].
void seed_eq423(Eigen::MatrixXd& a, Eigen::MatrixXd& b, Eigen::MatrixXd& c) {
  a.resize(6, 6);
  a << 0, 0, 0, 0, 16040.41, 9038.62,   //
      0, 0, 0, 0, 1143.68, 2422.93,     //
      0, 0, 0, 0, -81331.5, -57923.19,  //
      1, 0, 0, 0, 0, 0,                 //
      0, 1, 0, 0, 0, 0,                 //
      0, 0, 1, 0, 0, 0;
  b.resize(6, 1);
  b << 607.9, -296.4, -364.7, 0, 0, 0;
  c.resize(1, 6);
  c << 0, 0, 0, 0.575, 1, 0;
}

Eigen::MatrixXd random_matrix(std::mt19937& rng, int r, int c) {
  std::normal_distribution<double> n(0, 1);
  Eigen::MatrixXd m(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) m(i, j) = n(rng);
  return m;
}

TEST(Care, LqrOnSeedEq423ReproducesSeedEq426Gain) {
  Eigen::MatrixXd a, b, c;
  seed_eq423(a, b, c);
  const Eigen::MatrixXd q = 100.0 * c.transpose() * c;
  const Eigen::MatrixXd r = Eigen::MatrixXd::Constant(1, 1, 0.001);
  const CareResult res = lqr(a, b, q, r);
  Eigen::RowVectorXd k426(6);
  k426 << -10.2518, -16.8531, -2.3238, -181.8310, -126.2391, 8.1224;
  // Our K has MATLAB's lqr sign (u = -K x); seed eq. (4.26) is printed with the sign of seed
  // eq. (4.5), u = K x, i.e. K_seed = -K. The seed's A has 6-7 digits: agreement to 1e-3.
  EXPECT_TRUE(matrices_near(-res.k, k426, 1e-3)) << res.k;
  EXPECT_LE(res.relative_residual, 1e-9);
}

TEST(Care, ResidualAndStabilityOnRandomStabilizableSystems) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 2 + trial % 7, m = 1 + trial % 3;
    const Eigen::MatrixXd a = random_matrix(rng, n, n) * (1 + trial % 4);
    const Eigen::MatrixXd b = random_matrix(rng, n, m);
    const Eigen::MatrixXd cq = random_matrix(rng, n, n);
    const Eigen::MatrixXd q = cq.transpose() * cq;
    const Eigen::MatrixXd r = Eigen::MatrixXd::Identity(m, m) * 0.3;
    const CareResult res = solve_care(a, b, q, r);
    EXPECT_LE(care_relative_residual(a, b, q, r, Eigen::MatrixXd(), res.x), 1e-9);
    EXPECT_TRUE(matrices_near(res.x, res.x.transpose(), 0, 1e-9 * res.x.norm()));
    EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(res.x).eigenvalues().minCoeff(),
              -1e-9 * res.x.norm());
    for (int i = 0; i < n; ++i) EXPECT_LT(res.closed_loop_poles(i).real(), 0);
  }
}

TEST(Care, ScalarClosedForm) {
  // a x + x a - x^2 b^2 / r + q = 0 -> x = r (a + sqrt(a^2 + b^2 q / r)) / b^2.
  const double a = 1.5, b = 2.0, q = 3.0, r = 0.5;
  const CareResult res =
      solve_care(Eigen::MatrixXd::Constant(1, 1, a), Eigen::MatrixXd::Constant(1, 1, b),
                 Eigen::MatrixXd::Constant(1, 1, q), Eigen::MatrixXd::Constant(1, 1, r));
  EXPECT_NEAR(res.x(0, 0), r * (a + std::sqrt(a * a + b * b * q / r)) / (b * b), 1e-12);
}

TEST(Care, RejectsUnstabilizablePair) {
  Eigen::MatrixXd a(2, 2), b(2, 1);
  a << 1, 0, 0, -1;
  b << 0, 1;
  EXPECT_THROW(solve_care(a, b, Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Identity(1, 1)),
               std::domain_error);
}

TEST(Care, CrossTermMatchesCompletedSquare) {
  std::mt19937 rng(3);
  const Eigen::MatrixXd a = random_matrix(rng, 4, 4), b = random_matrix(rng, 4, 2);
  const Eigen::MatrixXd n = 0.1 * random_matrix(rng, 4, 2);
  const Eigen::MatrixXd q = Eigen::MatrixXd::Identity(4, 4) * 2 + n * n.transpose();
  const Eigen::MatrixXd r = Eigen::MatrixXd::Identity(2, 2);
  const CareResult res = solve_care(a, b, q, r, n);
  EXPECT_LE(care_relative_residual(a, b, q, r, n, res.x), 1e-9);
}

TEST(Sylvester, BartelsStewartSolvesRandomEquations) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::MatrixXd a = random_matrix(rng, 5, 5),
                          b = random_matrix(rng, 3, 3) + 10 * Eigen::MatrixXd::Identity(3, 3);
    const Eigen::MatrixXd x0 = random_matrix(rng, 5, 3);
    const Eigen::MatrixXd x = solve_sylvester(a, b, a * x0 + x0 * b);
    EXPECT_TRUE(matrices_near(x, x0, 0, 1e-9));
  }
}

TEST(OrderedSchur, SelectedEigenvaluesLeadAndFactorizationHolds) {
  std::mt19937 rng(5);
  const Eigen::MatrixXd a = random_matrix(rng, 8, 8);
  Eigen::MatrixXcd q, t;
  const int k = ordered_complex_schur(
      a, [](std::complex<double> z) { return z.real() > 0; }, q, t);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(t(i, i).real() > 0, i < k);
  EXPECT_LE((q * t * q.adjoint() - a.cast<std::complex<double>>()).norm(), 1e-12 * a.norm());
  const InvariantSubspace sub =
      invariant_subspace(a, [](std::complex<double> z) { return z.real() > 0; });
  EXPECT_LE((a * sub.basis - sub.basis * sub.restriction).norm(), 1e-12 * a.norm());
}

TEST(Dare, KalmanGainOfScalarRandomWalk) {
  // x+ = x + w, m = x + v: P = (W + sqrt(W^2 + 4 W V)) / 2.
  const double w = 0.2, v = 1.5;
  const KalmanGain k =
      steady_state_kalman(Eigen::MatrixXd::Ones(1, 1), Eigen::MatrixXd::Ones(1, 1),
                          Eigen::MatrixXd::Constant(1, 1, w), Eigen::MatrixXd::Constant(1, 1, v));
  const double p = (w + std::sqrt(w * w + 4 * w * v)) / 2;
  EXPECT_NEAR(k.p(0, 0), p, 1e-12);
  EXPECT_NEAR(k.l(0, 0), p / (p + v), 1e-12);
}

TEST(Regulator, ResidualOnSeedModelAndSinusoidExosystem) {
  Eigen::MatrixXd a, b, c;
  seed_eq423(a, b, c);
  Eigen::MatrixXd s(2, 2), q(1, 2);
  s << 0, 1.5, -1.5, 0;
  q << 0.9, 0;
  for (double v : {0.0, 0.5, 2.0, 5.0}) {
    const RegulatorSolution sol =
        solve_regulator_equations(a, b, c, Eigen::MatrixXd::Zero(1, 1), s, q, v);
    EXPECT_LE(sol.relative_residual, 1e-12);
    EXPECT_TRUE(matrices_near(c * sol.pi, q, 0, 1e-12));
  }
}

TEST(Regulator, RejectsZeroOnExosystemEigenvalue) {
  // G(s) = (s - 1)/(s + 2)^2 has a zero at 1 = eigenvalue of S.
  Eigen::MatrixXd a(2, 2), b(2, 1), c(1, 2);
  a << 0, 1, -4, -4;
  b << 0, 1;
  c << -1, 1;
  EXPECT_THROW(solve_regulator_equations(a, b, c, Eigen::MatrixXd::Zero(1, 1),
                                         Eigen::MatrixXd::Ones(1, 1), Eigen::MatrixXd::Ones(1, 1)),
               std::domain_error);
}

}  // namespace
}  // namespace flexid::control
