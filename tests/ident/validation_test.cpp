#include "flexid/ident/validation.hpp"

#include <gtest/gtest.h>

#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

TEST(FitPercent, MatchesAHandComputation) {
  // ||y - yhat|| = 1, ||y - mean|| = sqrt(2.25 + 0.25 + 0.25 + 2.25) = sqrt(5).
  const Eigen::Vector4d y(1, 2, 3, 4), yhat(1, 2, 3, 5);
  EXPECT_NEAR(fit_percent(y, yhat), 100.0 * (1.0 - 1.0 / std::sqrt(5.0)), 1e-12);
  EXPECT_NEAR(fit_percent(y, y), 100.0, 1e-12);
  EXPECT_NEAR(fit_percent(y, Eigen::Vector4d::Constant(2.5)), 0.0, 1e-12);
  EXPECT_THROW(fit_percent(Eigen::Vector4d::Ones(), y), std::invalid_argument);
  EXPECT_THROW(fit_percent(y, Eigen::Vector3d(1, 2, 3)), std::invalid_argument);
}

TEST(Quantiles, MatchTables) {
  EXPECT_NEAR(normal_quantile(0.995), 2.5758293, 1e-6);
  EXPECT_NEAR(normal_quantile(0.5), 0.0, 1e-12);
  EXPECT_NEAR(chi_square_quantile(0.99, 25), 44.314, 0.1);
  EXPECT_NEAR(chi_square_quantile(0.99, 51), 77.386, 0.2);
}

TEST(ResidualTest, WhiteNoiseIsWhiteAndColouredNoiseIsNot) {
  const Eigen::VectorXd e = sim::gaussian(5000, 1.0, 71);
  const Eigen::VectorXd u = sim::gaussian(5000, 1.0, 72);
  const ResidualTest white = residual_test(e, u);
  EXPECT_TRUE(white.white);
  EXPECT_TRUE(white.independent);
  EXPECT_NEAR(white.bound, 2.5758293 / std::sqrt(5000.0), 1e-6);
  const Eigen::VectorXd coloured = filter(Eigen::VectorXd::Ones(1), Eigen::Vector2d(1.0, -0.3), e);
  EXPECT_FALSE(residual_test(coloured, u).white);
  // Residuals that still contain the input one sample back.
  Eigen::VectorXd leak = e;
  leak.tail(4999) += 0.2 * u.head(4999);
  const ResidualTest r = residual_test(leak, u);
  EXPECT_FALSE(r.independent);
  EXPECT_GT(std::abs(r.cross_correlation(r.max_lag + 1)), r.bound);
}

TEST(Predict, KStepPredictionOfAnAutoregressionIsAPowerOfItsPole) {
  // y(t) = 0.8 y(t-1) + e(t): yhat(t | t-k) = 0.8^k y(t-k).
  PolynomialModel m;
  m.a = Eigen::Vector2d(1.0, -0.8);
  m.b = Eigen::Vector2d(0.0, 0.0);
  m.nk = 1;
  m.sample_period_s = 1e-3;
  const Eigen::VectorXd e = sim::gaussian(300, 1.0, 73);
  const Eigen::VectorXd y = filter(Eigen::VectorXd::Ones(1), m.a, e);
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(300);
  for (int k : {1, 3, 7}) {
    const Eigen::VectorXd p = predict(m, u, y, k);
    for (int t = 20; t < 300; t += 37) EXPECT_NEAR(p(t), std::pow(0.8, k) * y(t - k), 1e-12);
  }
}

TEST(Predict, OutputErrorPredictionIsSimulationAtEveryHorizon) {
  PolynomialModel m;
  m.a = Eigen::VectorXd::Ones(1);
  m.b = Eigen::Vector3d(0.0, 0.3, 0.1);
  m.f = Eigen::Vector2d(1.0, -0.9);
  m.nk = 1;
  m.sample_period_s = 1e-3;
  const Eigen::VectorXd u = sim::gaussian(200, 1.0, 74), y = sim::gaussian(200, 1.0, 75);
  const Eigen::VectorXd s = simulate(m, u);
  EXPECT_LT((predict(m, u, y, 1) - s).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((predict(m, u, y, 5) - s).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
}  // namespace flexid::ident
