#include "flexid/ident/validation.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "flexid/model/lsim.hpp"
#include "flexid_test/matrix_compare.hpp"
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

// The correlations are the textbook sums, in long double, of the centered signals: every lag,
// on lengths that end mid-block, with skipped samples, offsets far above the spread, and a
// max_lag longer than the blocks the products are summed in.
TEST(ResidualTest, CorrelationsAreTheCenteredLaggedSumsAtEveryLag) {
  struct Case {
    int samples, skip, max_lag;
  };
  for (const Case c : {Case{1000, 0, 25}, Case{2049, 7, 40}, Case{1500, 3, 700}}) {
    const Eigen::VectorXd e = sim::gaussian(c.samples, 0.3, 91).array() + 5.0;
    Eigen::VectorXd u = sim::gaussian(c.samples, 1.0, 92).array() - 40.0;
    u.tail(c.samples - 1) += 0.5 * e.head(c.samples - 1);  // a real cross-correlation
    ResidualTestOptions o;
    o.max_lag = c.max_lag;
    o.skip_samples = c.skip;
    const ResidualTest r = residual_test(e, u, o);
    const int n = c.samples - c.skip;
    std::vector<long double> ec(n), uc(n);
    long double me = 0, mu = 0;
    for (int t = 0; t < n; ++t) {
      me += e(c.skip + t);
      mu += u(c.skip + t);
    }
    me /= n;
    mu /= n;
    for (int t = 0; t < n; ++t) {
      ec[t] = e(c.skip + t) - me;
      uc[t] = u(c.skip + t) - mu;
    }
    const auto sum = [&](const std::vector<long double>& x, const std::vector<long double>& y,
                         int k) {
      long double acc = 0;
      for (int t = std::max(0, -k); t < std::min(n, n - k); ++t) acc += x[t] * y[t + k];
      return acc;
    };
    const long double ee = sum(ec, ec, 0), uu = sum(uc, uc, 0);
    ASSERT_EQ(r.autocorrelation.size(), c.max_lag + 1);
    ASSERT_EQ(r.cross_correlation.size(), 2 * c.max_lag + 1);
    for (int k = 0; k <= c.max_lag; ++k) {
      EXPECT_NEAR(r.autocorrelation(k), static_cast<double>(sum(ec, ec, k) / ee), 1e-13)
          << c.samples << " samples, lag " << k;
    }
    for (int k = -c.max_lag; k <= c.max_lag; ++k) {
      EXPECT_NEAR(r.cross_correlation(k + c.max_lag),
                  static_cast<double>(sum(uc, ec, k) / std::sqrt(uu * ee)), 1e-13)
          << c.samples << " samples, lag " << k;
    }
  }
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

TEST(Fit, LabelSaysHowTheRunWasStarted) {
  EXPECT_EQ((Fit{50.0, 0, InitialCondition::kZero}).label(), "simulation");
  EXPECT_EQ((Fit{50.0, 0, InitialCondition::kEstimate}).label(), "simulation, x0 estimated");
  EXPECT_EQ((Fit{50.0, 3, InitialCondition::kEstimate}).label(), "3-step prediction, x0 estimated");
  EXPECT_EQ(to_string(InitialCondition::kEstimate), "estimate");
  EXPECT_EQ(to_string(InitialCondition::kZero), "zero");
}

// A lightly damped oscillator and a slow real mode, observable through y = x1 + 0.5 x2 - x3.
model::LinearModel three_state_system() {
  Eigen::Matrix3d a;
  a << 0.95, 0.25, 0.0,  //
      -0.25, 0.95, 0.0,  //
      0.0, 0.0, 0.98;
  return model::LinearModel(a, Eigen::Vector3d(1.0, 0.0, 0.5), Eigen::RowVector3d(1.0, 0.5, -1.0),
                            Eigen::MatrixXd::Zero(1, 1), 1e-3);
}

TEST(InitialState, AStateSpaceSystemStartedAwayFromRestFitsExactlyOnlyWithX0Estimated) {
  const model::LinearModel m = three_state_system();
  const Eigen::VectorXd u = sim::gaussian(600, 0.2, 81);
  const Eigen::Vector3d x0(3.0, -2.0, 4.0);
  const Eigen::VectorXd y = model::lsim(m, u, 0.0, x0).y.col(0);

  const Validation est = validate(m, u, y);
  EXPECT_EQ(est.initial_condition, InitialCondition::kEstimate);
  EXPECT_EQ(est.simulation.label(), "simulation, x0 estimated");
  EXPECT_GT(est.simulation.percent, 100.0 - 1e-7);
  EXPECT_TRUE(flexid::test::matrices_near(est.x0, x0, 0.0, 1e-9));

  const Validation zero = validate(m, u, y, {.initial_condition = InitialCondition::kZero});
  EXPECT_EQ(zero.simulation.label(), "simulation");
  EXPECT_EQ(zero.x0.size(), 0);
  // The free response C A^t x0 is most of y here: without it the fit is poor.
  EXPECT_LT(zero.simulation.percent, 50.0);
}

TEST(InitialState, UnobservableStatesGetTheMinimumNormEstimateAndTheObservableOnesAreExact) {
  // x3 does not reach the output: only x1 and x2 are identifiable.
  const model::LinearModel m(Eigen::Vector3d(0.9, 0.5, 0.7).asDiagonal(),
                             Eigen::Vector3d(1.0, 1.0, 1.0), Eigen::RowVector3d(1.0, 1.0, 0.0),
                             Eigen::MatrixXd::Zero(1, 1), 1e-3);
  const Eigen::VectorXd u = sim::gaussian(300, 0.1, 82);
  const Eigen::Vector3d x0(2.0, -1.0, 5.0);
  const Eigen::VectorXd y = model::lsim(m, u, 0.0, x0).y.col(0);
  const InitialStateFit f = simulate_from_estimated_state(m, u, y);
  EXPECT_EQ(f.rank, 2);
  EXPECT_NEAR(f.x0(0), 2.0, 1e-9);
  EXPECT_NEAR(f.x0(1), -1.0, 1e-9);
  EXPECT_NEAR(f.x0(2), 0.0, 1e-12);
  EXPECT_GT(fit_percent(y, f.response), 100.0 - 1e-7);
}

PolynomialModel lightly_damped_armax() {
  PolynomialModel m;
  m.a = sim::poly_q(sim::conj_pairs({{0.995, 0.05}, {0.98, 0.4}}));
  m.b = (Eigen::VectorXd(5) << 0.0, 0.02, -0.01, 0.015, 0.005).finished();
  m.c = sim::poly_q(sim::conj_pairs({{0.5, 0.8}}));
  m.nk = 1;
  m.sample_period_s = 1e-3;
  return m;
}

TEST(InitialState, APolynomialModelValidatedMidMotionFitsFullyWithX0EstimatedAndMatchesTheState) {
  const PolynomialModel m = lightly_damped_armax();
  const int n = 3000, cut = 2000;
  const Eigen::VectorXd u = sim::random_binary(n, 1.0, 83, 50);
  const Eigen::VectorXd y = simulate(m, u);  // noise free
  const Eigen::VectorXd uv = u.tail(n - cut), yv = y.tail(n - cut);

  const Validation est = validate(m, uv, yv);
  EXPECT_GT(est.simulation.percent, 100.0 - 1e-6);
  EXPECT_GT(est.prediction.percent, 100.0 - 1e-6);
  EXPECT_EQ(est.prediction.label(), "1-step prediction, x0 estimated");
  // x0 is the state of to_linear_model(m) at the cut, where the whole-record run has it.
  const model::LinearModel ss = to_linear_model(m);
  const Eigen::VectorXd x_cut = model::lsim(ss, u).x.row(cut).transpose();
  ASSERT_EQ(est.x0.size(), x_cut.size());
  EXPECT_TRUE(flexid::test::matrices_near(est.x0, x_cut, 1e-6 * x_cut.norm(), 1e-6));

  const Validation zero = validate(m, uv, yv, {.initial_condition = InitialCondition::kZero});
  EXPECT_LT(zero.simulation.percent, 80.0);

  // The k-step predictor's own initial condition: exact with it estimated, worse from zero.
  for (int k : {1, 10, 200}) {
    const Fit fe = fit_at_horizon(m, uv, yv, k, InitialCondition::kEstimate);
    const Fit fz = fit_at_horizon(m, uv, yv, k, InitialCondition::kZero);
    EXPECT_GT(fe.percent, 100.0 - 1e-6) << k;
    EXPECT_GE(fe.percent, fz.percent) << k;
  }
  EXPECT_LT(fit_at_horizon(m, uv, yv, 200, InitialCondition::kZero).percent, 90.0);
}

TEST(InitialState, ValidationOnNoisyDataStillScoresTheModelNotTheStart) {
  // With measurement noise the estimated start cannot fit the noise away: the fit stays that
  // of the model (close to the whole-record fit), not 100 %.
  const PolynomialModel m = lightly_damped_armax();
  const int n = 4000, cut = 2500;
  const Eigen::VectorXd u = sim::random_binary(n, 1.0, 84, 50);
  const Eigen::VectorXd clean = simulate(m, u);
  const Eigen::VectorXd y =
      clean + sim::gaussian(n, 0.05 * clean.norm() / std::sqrt(double(n)), 85);
  const Fit whole = fit_at_horizon(m, u.tail(n - cut), clean.tail(n - cut), 0);
  const Fit noisy = fit_at_horizon(m, u.tail(n - cut), y.tail(n - cut), 0);
  EXPECT_GT(whole.percent, 99.999);
  EXPECT_LT(noisy.percent, 99.0);
  EXPECT_GT(noisy.percent, 85.0);
}

TEST(Validate, RejectsMismatchedLengthsAndNonFiniteData) {
  const PolynomialModel m = lightly_damped_armax();
  const Eigen::VectorXd u = sim::gaussian(200, 1.0, 86);
  Eigen::VectorXd y = simulate(m, u);
  EXPECT_THROW(validate(m, u.head(199), y), std::invalid_argument);
  y(50) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(validate(m, u, y), std::invalid_argument);
  EXPECT_THROW(validate(m, u, simulate(m, u), {.horizon = 0}), std::invalid_argument);
}

}  // namespace
}  // namespace flexid::ident
