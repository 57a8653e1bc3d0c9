#include "flexid/ident/rls.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <random>

#include "flexid_test/matrix_compare.hpp"
#include "ident_test_support.hpp"

// Counts heap allocations so the tests can show that update() allocates nothing.
namespace {
std::atomic<long> g_allocations{0};
}
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace flexid::ident {
namespace {

using flexid::test::matrices_near;

TEST(Rls, MultiOutputEstimateEqualsBatchLeastSquares) {
  const int n = 500, d = 4, m = 3;
  Eigen::MatrixXd phi(n, d);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < d; ++j) {
      const double k = i * d + j + 1.0;
      phi(i, j) = std::sin(0.37 * k) + 0.5 * std::cos(1.3 * k * k);
    }
  }
  Eigen::MatrixXd theta_true(d, m);
  theta_true << 1, -2, 0.5, 0.3, 0.1, -1, 2, 0, 0.7, -0.4, 1.5, 0.2;
  const Eigen::MatrixXd noise =
      Eigen::Map<const Eigen::MatrixXd>(sim::gaussian(n * m, 0.01, 3).data(), n, m);
  const Eigen::MatrixXd y = phi * theta_true + noise;
  RlsXd rls(d, m, {.forgetting_factor = 1.0, .initial_covariance = 1e10});
  for (int t = 0; t < n; ++t) rls.update(phi.row(t).transpose(), y.row(t).transpose());
  const Eigen::MatrixXd batch = phi.colPivHouseholderQr().solve(y);
  EXPECT_TRUE(matrices_near(rls.parameters(), batch, 0.0, 1e-8));
  // P -> (Phi^T Phi)^-1 and the weighted loss -> the residual sum of squares.
  const Eigen::MatrixXd pinv = (phi.transpose() * phi).inverse();
  EXPECT_TRUE(matrices_near(rls.covariance(), pinv, 1e-6));
  const Eigen::RowVectorXd sse = (y - phi * batch).colwise().squaredNorm();
  EXPECT_TRUE(matrices_near(rls.loss().transpose(), sse, 1e-6));
  EXPECT_NEAR(rls.noise_variance()(0), sse(0) / (n - d), 1e-6 * sse(0) / (n - d));
}

TEST(Rls, ForgettingTracksAParameterJump) {
  Rls<2, 1> rls({.forgetting_factor = 0.98, .initial_covariance = 100.0});
  Eigen::Vector2d phi;
  Eigen::Matrix<double, 1, 1> y;
  for (int t = 0; t < 2000; ++t) {
    phi << std::sin(0.1 * t), 1.0;
    const double a = t < 1000 ? 2.0 : -1.0;
    y(0) = a * phi(0) + 0.5;
    rls.update(phi, y);
    if (t == 999) {
      EXPECT_NEAR(rls.parameters()(0, 0), 2.0, 1e-6);
    }
  }
  EXPECT_NEAR(rls.parameters()(0, 0), -1.0, 1e-6);
  EXPECT_NEAR(rls.parameters()(1, 0), 0.5, 1e-6);
}

TEST(Rls, CovarianceStaysSymmetricPositiveDefiniteOverAMillionIllConditionedUpdates) {
  // Forgetting with a regressor that excites one direction 1e6 times more than another and
  // long stretches with no excitation at all: the covariance form of seed eq. (B.22) loses
  // definiteness here; the UD form cannot.
  Rls<7, 3> rls(
      {.forgetting_factor = 0.995, .initial_covariance = 1e3, .max_covariance_trace = 1e6});
  Eigen::Matrix<double, 7, 1> phi;
  Eigen::Vector3d y;
  for (int t = 0; t < 1'000'000; ++t) {
    const bool quiet = (t / 20000) % 3 == 2;
    const double s = std::sin(1e-3 * t), c = std::cos(0.7 * t);
    phi << 1e3 * s, 1e3 * s + 1e-3 * c, c, quiet ? 0.0 : 1e-3 * c * s, 1.0, s * c, 0.0;
    y << phi.sum(), phi(0) - phi(2), 0.5 * phi(4);
    rls.update(phi, y);
    if (t % 100000 == 99999) {
      ASSERT_TRUE(rls.covariance_positive_definite()) << "update " << t;
      ASSERT_LE(rls.covariance_trace(), 1e6 / 0.995 * (1 + 1e-12)) << "update " << t;
    }
  }
  const Eigen::Matrix<double, 7, 7> p = rls.covariance();
  EXPECT_TRUE(matrices_near(p, p.transpose(), 0.0, 0.0));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 7, 7>> es(p);
  EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  EXPECT_GT(rls.frozen_updates(), 0);
}

TEST(Rls, BoundedTraceStopsWindUpWithoutExcitation) {
  Rls<3, 1> rls({.forgetting_factor = 0.9, .initial_covariance = 1.0, .max_covariance_trace = 1e3});
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 1, 1> y(0.0);
  for (int t = 0; t < 10000; ++t) rls.update(zero, y);
  // Unbounded, trace would be 3 * 0.9^-10000; bounded it stops just above the limit.
  EXPECT_LE(rls.covariance_trace(), 1e3 / 0.9);
  EXPECT_GT(rls.frozen_updates(), 9900);
  rls.reset_covariance(5.0);
  EXPECT_NEAR(rls.covariance_trace(), 15.0, 1e-12);
  EXPECT_EQ(rls.resets(), 1);
}

TEST(Rls, ForgettingFollowsTheExactTraceOfANaiveCovarianceRecursion) {
  // The estimator carries trace(P) by a recursion (re-synced every 64 updates); a textbook RLS
  // with P as a full matrix and its exact trace must make the same forgetting decisions and
  // reach the same estimate, on data that push trace(P) across the bound again and again
  // (excitation switched on and off).
  const RlsOptions o{
      .forgetting_factor = 0.98, .initial_covariance = 10.0, .max_covariance_trace = 200.0};
  Rls<3, 1> rls(o);
  Eigen::Matrix3d p = 10.0 * Eigen::Matrix3d::Identity();
  Eigen::Vector3d theta = Eigen::Vector3d::Zero();
  const Eigen::Vector3d truth(0.5, -1.0, 2.0);
  long long frozen = 0;
  std::mt19937 g(3);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int t = 0; t < 20000; ++t) {
    const double gain = (t / 500) % 2 ? 1e-3 : 1.0;  // weak excitation: P grows to the bound
    const Eigen::Vector3d phi(gain * nd(g), gain * nd(g), 1.0);
    const Eigen::Matrix<double, 1, 1> y(phi.dot(truth) + 0.01 * nd(g));
    rls.update(phi, y);
    const double lambda = p.trace() > o.max_covariance_trace ? 1.0 : o.forgetting_factor;
    if (lambda == 1.0) ++frozen;
    const Eigen::Vector3d k = p * phi / (lambda + phi.dot(p * phi));
    theta += k * (y(0) - phi.dot(theta));
    p = (p - k * phi.transpose() * p) / lambda;
    p = 0.5 * (p + p.transpose()).eval();
  }
  EXPECT_GT(frozen, 1000);
  EXPECT_EQ(rls.frozen_updates(), frozen);
  EXPECT_NEAR(rls.covariance_trace(), p.trace(), 1e-8 * p.trace());
  EXPECT_TRUE(matrices_near(rls.parameters().col(0), theta, 1e-8, 1e-10));
}

TEST(Rls, UpdateDoesNotAllocate) {
  Rls<7, 3> fixed;
  RlsXd dynamic(16, 1);
  Eigen::Matrix<double, 7, 1> phi7 = Eigen::Matrix<double, 7, 1>::Ones();
  Eigen::Vector3d y3 = Eigen::Vector3d::Ones();
  Eigen::VectorXd phi16 = Eigen::VectorXd::LinSpaced(16, 0.1, 1.0);
  Eigen::VectorXd y1 = Eigen::VectorXd::Ones(1);
  const long before = g_allocations.load();
  for (int t = 0; t < 1000; ++t) {
    phi7(0) = std::sin(t);
    fixed.update(phi7, y3);
    phi16(3) = std::cos(t);
    dynamic.update(phi16, y1);
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
}

TEST(Rls, RejectsNonFiniteDataAndBadOptions) {
  Rls<2, 1> rls;
  Eigen::Vector2d phi(1.0, std::nan(""));
  Eigen::Matrix<double, 1, 1> y(1.0);
  EXPECT_THROW(rls.update(phi, y), std::invalid_argument);
  EXPECT_EQ(rls.updates(), 0);
  EXPECT_THROW(RlsXd(3, 1, {.forgetting_factor = 0.0}), std::invalid_argument);
  EXPECT_THROW(RlsXd(3, 1, {.forgetting_factor = 1.0, .initial_covariance = -1.0}),
               std::invalid_argument);
  RlsXd dyn(3, 1);
  EXPECT_THROW(dyn.update(Eigen::VectorXd::Ones(2), Eigen::VectorXd::Ones(1)),
               std::invalid_argument);
}

}  // namespace
}  // namespace flexid::ident
