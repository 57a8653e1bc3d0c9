// Random-system properties of the LQR / Lyapunov / regulator solvers beyond riccati_test.cpp:
// stabilizable but uncontrollable pairs, optimal cost against a direct quadrature of the cost
// integral, and the regulator equations with random skew exosystems.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/control/riccati.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::control {
namespace {

Eigen::MatrixXd randn(std::mt19937& rng, int r, int c) {
  std::normal_distribution<double> n(0, 1);
  Eigen::MatrixXd m(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) m(i, j) = n(rng);
  return m;
}

TEST(Care, StabilizableButUncontrollablePairsKeepTheirUncontrollableModes) {
  std::mt19937 rng(23);
  for (int trial = 0; trial < 12; ++trial) {
    const int nc = 2 + trial % 4, nu = 1 + trial % 2, n = nc + nu;
    // [A_c * ; 0 A_u] with A_u stable and not reachable from B, hidden by a similarity.
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
    a.topLeftCorner(nc, nc) = randn(rng, nc, nc) + Eigen::MatrixXd::Identity(nc, nc);  // unstable
    a.topRightCorner(nc, nu) = randn(rng, nc, nu);
    Eigen::VectorXd uncontrollable(nu);
    for (int i = 0; i < nu; ++i) uncontrollable(i) = -0.5 - i;
    a.bottomRightCorner(nu, nu) = uncontrollable.asDiagonal();
    Eigen::MatrixXd b = Eigen::MatrixXd::Zero(n, 1);
    b.topRows(nc) = randn(rng, nc, 1);
    const Eigen::MatrixXd t = randn(rng, n, n) + 3 * Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd at = t * a * t.inverse(), bt = t * b;
    EXPECT_EQ(unstabilizable_modes(at, bt).size(), 0) << trial;
    const Eigen::MatrixXd q = Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd r = Eigen::MatrixXd::Identity(1, 1);
    const CareResult res = solve_care(at, bt, q, r);
    EXPECT_LE(res.relative_residual, 1e-9) << trial;
    for (Eigen::Index i = 0; i < res.closed_loop_poles.size(); ++i)
      EXPECT_LT(res.closed_loop_poles(i).real(), 0.0) << trial;
    // Feedback cannot move an unreachable eigenvalue.
    for (int i = 0; i < nu; ++i) {
      double best = 1e9;
      for (Eigen::Index j = 0; j < res.closed_loop_poles.size(); ++j)
        best = std::min(best, std::abs(res.closed_loop_poles(j) - uncontrollable(i)));
      EXPECT_LT(best, 1e-7) << trial;
    }
  }
}

TEST(Care, UnstableUncontrollableModeIsRejectedOnRandomSystems) {
  std::mt19937 rng(29);
  for (int trial = 0; trial < 5; ++trial) {
    const int n = 4;
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
    a.topLeftCorner(3, 3) = randn(rng, 3, 3);
    a.topRightCorner(3, 1) = randn(rng, 3, 1);
    a(3, 3) = 0.7;  // unstable and unreachable
    Eigen::MatrixXd b = Eigen::MatrixXd::Zero(n, 1);
    b.topRows(3) = randn(rng, 3, 1);
    const Eigen::MatrixXd t = randn(rng, n, n) + 3 * Eigen::MatrixXd::Identity(n, n);
    EXPECT_THROW(solve_care(t * a * t.inverse(), t * b, Eigen::MatrixXd::Identity(n, n),
                            Eigen::MatrixXd::Identity(1, 1)),
                 std::domain_error);
  }
}

TEST(Care, OptimalCostEqualsTheQuadratureOfTheCostIntegral) {
  // J(x0) = int_0^inf x'Qx + u'Ru dt with u = -Kx equals x0' X x0: the closed-loop trajectory
  // x(t) = e^{(A-BK)t} x0 integrated by composite Simpson on a fine grid.
  std::mt19937 rng(31);
  for (int trial = 0; trial < 6; ++trial) {
    const int n = 2 + trial % 4, m = 1 + trial % 2;
    const Eigen::MatrixXd a = randn(rng, n, n), b = randn(rng, n, m);
    const Eigen::MatrixXd cq = randn(rng, n, n);
    const Eigen::MatrixXd q = cq.transpose() * cq + 0.1 * Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd r = Eigen::MatrixXd::Identity(m, m) * 0.5;
    const CareResult res = solve_care(a, b, q, r);
    const Eigen::MatrixXd acl = a - b * res.k;
    const double slowest = -res.closed_loop_poles.real().maxCoeff();
    const double t_end = 40.0 / slowest;
    const int steps = 20000;
    const double h = t_end / steps;
    const Eigen::MatrixXd step = (acl * h).exp();
    const Eigen::VectorXd x0 = randn(rng, n, 1);
    Eigen::VectorXd x = x0;
    double j = 0;
    for (int k = 0; k <= steps; ++k) {
      const Eigen::VectorXd u = -res.k * x;
      const double f = x.dot(q * x) + u.dot(r * u);
      const double w = (k == 0 || k == steps) ? 1.0 : (k % 2 ? 4.0 : 2.0);
      j += w * f;
      x = step * x;
    }
    j *= h / 3.0;
    EXPECT_NEAR(j, x0.dot(res.x * x0), 1e-7 * x0.dot(res.x * x0)) << trial;
  }
}

TEST(Lyapunov, RandomStableSystems) {
  std::mt19937 rng(37);
  for (int trial = 0; trial < 10; ++trial) {
    const int n = 2 + trial % 6;
    Eigen::MatrixXd a = randn(rng, n, n);
    const double shift = Eigen::EigenSolver<Eigen::MatrixXd>(a).eigenvalues().real().maxCoeff();
    a -= (shift + 0.5) * Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd cq = randn(rng, n, n);
    const Eigen::MatrixXd q = cq.transpose() * cq;
    const Eigen::MatrixXd x = solve_lyapunov(a, q);
    EXPECT_LE((a.transpose() * x + x * a + q).norm(), 1e-10 * (q.norm() + 2 * a.norm() * x.norm()));
    EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(x).eigenvalues().minCoeff(),
              -1e-10 * x.norm());
  }
}

TEST(Regulator, RandomSystemsWithSkewExosystemsSatisfyTheFrancisEquations) {
  std::mt19937 rng(41);
  std::uniform_real_distribution<double> freq(0.3, 4.0);
  for (int trial = 0; trial < 10; ++trial) {
    const int n = 3 + trial % 4, pairs = 1 + trial % 2, nw = 2 * pairs;
    const Eigen::MatrixXd a = randn(rng, n, n), b = randn(rng, n, 1), c = randn(rng, 1, n);
    const Eigen::MatrixXd d = Eigen::MatrixXd::Zero(1, 1);
    Eigen::MatrixXd s = Eigen::MatrixXd::Zero(nw, nw);
    for (int p = 0; p < pairs; ++p) {
      const double w = freq(rng);
      s(2 * p, 2 * p + 1) = w;
      s(2 * p + 1, 2 * p) = -w;
    }
    EXPECT_LE((s + s.transpose()).norm(), 0.0);
    const Eigen::MatrixXd qe = randn(rng, 1, nw);
    const double speed = 0.5 + trial * 0.4;
    const RegulatorSolution sol = solve_regulator_equations(a, b, c, d, s, qe, speed);
    const Eigen::MatrixXd r1 = speed * sol.pi * s - a * sol.pi - b * sol.gamma;
    const Eigen::MatrixXd r2 = c * sol.pi + d * sol.gamma - qe;
    const double scale = a.norm() * sol.pi.norm() + b.norm() * sol.gamma.norm() + qe.norm();
    EXPECT_LE(r1.norm(), 1e-9 * scale) << trial;
    EXPECT_LE(r2.norm(), 1e-9 * scale) << trial;
    EXPECT_LE(sol.relative_residual, 1e-9) << trial;
  }
}

}  // namespace
}  // namespace flexid::control
