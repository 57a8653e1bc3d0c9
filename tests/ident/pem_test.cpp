#include "flexid/ident/pem.hpp"

#include <gtest/gtest.h>

#include <complex>
#include <iostream>

#include "flexid/model/linear_model.hpp"
#include "flexid_test/matrix_compare.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

using sim::gaussian;
using sim::random_binary;

PolynomialModel ljung_armax_2221() {
  // Ljung (System Identification, 2nd ed., ex. 9.1 style): A = 1 - 1.5q^-1 + 0.7q^-2,
  // B = q^-1 (1 + 0.5 q^-1), C = 1 - q^-1 + 0.2 q^-2.
  PolynomialModel m;
  m.a = Eigen::Vector3d(1.0, -1.5, 0.7);
  m.b = Eigen::Vector3d(0.0, 1.0, 0.5);
  m.c = Eigen::Vector3d(1.0, -1.0, 0.2);
  m.nk = 1;
  m.sample_period_s = 1e-3;
  return m;
}

PolynomialModel armax_6641() {
  PolynomialModel m;
  m.a = sim::poly_q(sim::conj_pairs({{0.95, 0.3}, {0.9, 0.9}, {0.8, 1.8}}));
  Eigen::VectorXd b(7);
  b << 0.0, 0.5, -0.3, 0.25, 0.1, -0.05, 0.02;
  m.b = b;
  m.c = sim::poly_q(sim::conj_pairs({{0.6, 0.5}, {0.5, 2.2}}));
  m.nk = 1;
  m.sample_period_s = 1e-3;
  return m;
}

::testing::AssertionResult within_sigmas(const PolynomialFit& fit, const PolynomialModel& truth,
                                         double sigmas) {
  const Eigen::VectorXd est = fit.model.parameters(), tru = truth.parameters();
  for (Eigen::Index i = 0; i < est.size(); ++i) {
    const double z = std::abs(est(i) - tru(i)) / fit.standard_deviations(i);
    if (!(z <= sigmas)) {
      return ::testing::AssertionFailure()
             << "parameter " << i << ": estimate " << est(i) << " truth " << tru(i) << " sd "
             << fit.standard_deviations(i) << " (" << z << " sd)";
    }
  }
  return ::testing::AssertionSuccess();
}

TEST(FitArx, NoiseFreeDataIsRecoveredExactly) {
  PolynomialModel truth = ljung_armax_2221();
  truth.c = Eigen::VectorXd::Ones(1);
  const Eigen::VectorXd u = gaussian(400, 1.0, 1);
  const Eigen::VectorXd y = simulate(truth, u);
  const ArxFit fit = fit_arx(u, y, 1e-3, {.na = 2, .nb = 2, .nk = 1});
  EXPECT_TRUE(flexid::test::matrices_near(fit.model.parameters(), truth.parameters(), 0.0, 1e-9));
  EXPECT_EQ(fit.report.termination, Termination::kDirect);
  EXPECT_GT(fit.report.simulation_fit.percent, 99.9999);
}

TEST(FitArx, WellExcitedDataIsSolvedByTheNormalEquationsAtTheLeastSquaresOptimum) {
  // Independent reference: the lag-basis regressor written out here and solved by SVD.
  PolynomialModel truth = ljung_armax_2221();
  truth.c = Eigen::VectorXd::Ones(1);
  const int n = 5000;
  const Eigen::VectorXd u = random_binary(n, 1.0, 21);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(n, 0.3, 22));
  const ArxFit fit = fit_arx(u, y, 1e-3, {.na = 2, .nb = 2, .nk = 1});
  EXPECT_NE(fit.report.method.find("normal equations"), std::string::npos) << fit.report.method;
  const int t0 = 2;
  Eigen::MatrixXd phi(n - t0, 4);
  for (int t = t0; t < n; ++t) phi.row(t - t0) << -y(t - 1), -y(t - 2), u(t - 1), u(t - 2);
  const Eigen::VectorXd ls =
      phi.jacobiSvd(Eigen::ComputeThinU | Eigen::ComputeThinV).solve(y.tail(n - t0));
  const Eigen::VectorXd est = fit.model.parameters();  // [a1 a2 b1 b2]
  EXPECT_TRUE(flexid::test::matrices_near(est, ls, 0.0, 1e-10)) << est.transpose() << "\n"
                                                                << ls.transpose();
}

TEST(FitArx, PoorlyExcitedDataFallsBackToTheQrAndSaysSo) {
  // One sinusoid excites two input lags, not four: the normal equations are singular.
  PolynomialModel truth = ljung_armax_2221();
  truth.c = Eigen::VectorXd::Ones(1);
  Eigen::VectorXd u(2000);
  for (int t = 0; t < u.size(); ++t) u(t) = std::sin(0.3 * t);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(2000, 0.1, 5));
  const ArxFit fit = fit_arx(u, y, 1e-3, {.na = 2, .nb = 4, .nk = 1});
  EXPECT_NE(fit.report.method.find("QR"), std::string::npos) << fit.report.method;
  bool warned = false;
  for (const auto& w : fit.report.warnings)
    warned = warned || w.find("poor excitation") != std::string::npos;
  EXPECT_TRUE(warned) << fit.report.full_report();
  EXPECT_TRUE(fit.model.parameters().allFinite());
}

TEST(FitArx, RlsAgreesWithQrOnNoisyData) {
  PolynomialModel truth = ljung_armax_2221();
  truth.c = Eigen::VectorXd::Ones(1);
  const Eigen::VectorXd u = random_binary(3000, 1.0, 2);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(3000, 0.1, 3));
  const ArxFit qr = fit_arx(u, y, 1e-3, {.na = 2, .nb = 2, .nk = 1});
  const ArxFit rls = fit_arx_rls(u, y, 1e-3, {.na = 2, .nb = 2, .nk = 1},
                                 {.forgetting_factor = 1.0, .initial_covariance = 1e8});
  EXPECT_TRUE(
      flexid::test::matrices_near(rls.model.parameters(), qr.model.parameters(), 0.0, 1e-6));
  EXPECT_TRUE(flexid::test::matrices_near(rls.standard_deviations, qr.standard_deviations, 1e-3));
  EXPECT_TRUE(within_sigmas(qr, truth, 3.0));
}

TEST(FitArmax, RecoversKnownSecondOrderSystemFromNoisyData) {
  const PolynomialModel truth = ljung_armax_2221();
  for (std::uint64_t seed : {11u, 12u, 13u, 14u, 15u}) {
    const Eigen::VectorXd u = random_binary(2000, 1.0, seed);
    const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(2000, 1.0, seed + 100));
    const ArmaxFit fit = fit_armax(u, y, 1e-3, {.na = 2, .nb = 2, .nc = 2, .nk = 1});
    EXPECT_EQ(fit.report.termination, Termination::kConverged) << fit.report.full_report();
    EXPECT_TRUE(within_sigmas(fit, truth, 3.0)) << "seed " << seed;
    ASSERT_TRUE(fit.report.residuals.has_value());
    EXPECT_TRUE(fit.report.residuals->white) << fit.report.residuals->brief();
    EXPECT_NEAR(fit.noise_variance, 1.0, 0.1);
  }
}

TEST(FitArmax, RecoversSixthOrderSystemOfSeedChapter5Structure) {
  const PolynomialModel truth = armax_6641();
  for (std::uint64_t seed : {21u, 22u, 23u}) {
    const Eigen::VectorXd u = random_binary(8000, 1.0, seed);
    const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(8000, 0.05, seed + 100));
    const ArmaxFit fit = fit_armax(u, y, 1e-3, {.na = 6, .nb = 6, .nc = 4, .nk = 1});
    EXPECT_EQ(fit.report.termination, Termination::kConverged) << fit.report.full_report();
    EXPECT_TRUE(within_sigmas(fit, truth, 3.0)) << "seed " << seed << "\n"
                                                << fit.report.full_report();
  }
}

// A stop request (flexid identify on SIGINT) ends the iterations at the estimate reached so far:
// reported as interrupted and not converged, after exactly the iterations allowed, with a cost
// no higher than the start's (LM only accepts decreases) and above the converged optimum.
TEST(FitArmax, AStopRequestEndsAtTheBestEstimateSoFarReportedAsInterrupted) {
  const PolynomialModel truth = armax_6641();
  const Eigen::VectorXd u = random_binary(8000, 1.0, 21);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(8000, 0.05, 121));
  ArmaxOptions o{.na = 6, .nb = 6, .nc = 4, .nk = 1};
  const ArmaxFit full = fit_armax(u, y, 1e-3, o);
  ASSERT_EQ(full.report.termination, Termination::kConverged);
  ASSERT_GT(full.report.iterations, 2);
  int polls = 0;
  o.stop_requested = [&polls] { return ++polls > 2; };
  const ArmaxFit cut = fit_armax(u, y, 1e-3, o);
  EXPECT_EQ(cut.report.termination, Termination::kInterrupted);
  EXPECT_FALSE(cut.report.converged());
  EXPECT_EQ(cut.report.iterations, 2);
  EXPECT_LE(cut.report.final_cost, cut.report.initial_cost);
  EXPECT_GE(cut.report.final_cost, full.report.final_cost * (1 - 1e-12));
  EXPECT_NE(cut.report.message.find("interrupted"), std::string::npos) << cut.report.message;
}

TEST(FitOe, RecoversOutputErrorSystemWithWhiteMeasurementNoise) {
  PolynomialModel truth;
  truth.b = Eigen::Vector3d(0.0, 0.2, 0.1);
  truth.f = sim::poly_q(sim::conj_pairs({{0.95, 0.2}}));
  truth.nk = 1;
  truth.sample_period_s = 1e-3;
  for (std::uint64_t seed : {31u, 32u, 33u}) {
    const Eigen::VectorXd u = random_binary(4000, 1.0, seed, 5);
    const Eigen::VectorXd y = simulate(truth, u) + gaussian(4000, 0.1, seed + 7);
    const OeFit fit = fit_oe(u, y, 1e-3, {.nb = 2, .nf = 2, .nk = 1});
    EXPECT_EQ(fit.report.termination, Termination::kConverged) << fit.report.full_report();
    EXPECT_TRUE(within_sigmas(fit, truth, 3.0)) << "seed " << seed;
  }
}

// A flexible joint loop sampled at 1 kHz, as in seed ch. 5: continuous poles -15 +- 20j,
// -0.5 +- 49j, -2 +- 230j, non-minimum-phase zeros +-50 and +-240 rad/s, DC gain 0.575 m/rad;
// ZOH-sampled, so every pole sits within 0.03 of z = 1 (the lag-basis regressors of such a
// system are nearly collinear).
PolynomialModel fast_sampled_loop() {
  using C = std::complex<double>;
  Eigen::VectorXcd p(6), z(4);
  p << C(-15, 20), C(-15, -20), C(-0.5, 49), C(-0.5, -49), C(-2, 230), C(-2, -230);
  z << 50.0, -50.0, 240.0, -240.0;
  model::TransferFunction g;
  g.den = model::poly_from_roots(p);
  g.num = model::poly_from_roots(z);
  g.num *= 0.575 * g.den(g.den.size() - 1) / g.num(g.num.size() - 1);
  const model::TransferFunction gd =
      model::c2d(model::balance(model::LinearModel::from_transfer_function(g)), 1e-3)
          .transfer_function();
  PolynomialModel m;
  m.a = gd.den / gd.den(0);
  m.b = gd.num / gd.den(0);
  m.b(0) = 0.0;  // strictly proper
  m.c = m.f = Eigen::VectorXd::Ones(1);
  m.nk = 1;
  m.sample_period_s = 1e-3;
  return m;
}

/// The chain test's joint-reference excitation: 200 ms bits of +-0.015 rad for the DC gain plus
/// 10 ms bits of +-0.005 rad for the modes.
Eigen::VectorXd two_rate_prbs(int n, std::uint64_t seed) {
  return random_binary(n, 0.015, seed, 200) + random_binary(n, 0.005, seed + 1, 10);
}

double dc_gain(const PolynomialModel& m) { return input_transfer_function(m).evaluate(1.0).real(); }

TEST(FitArx, NoiseFreeFastSampledSixthOrderSystemIsRecoveredExactly) {
  const PolynomialModel truth = fast_sampled_loop();
  const Eigen::VectorXd u = two_rate_prbs(8000, 3);
  const ArxFit fit = fit_arx(u, simulate(truth, u), 1e-3, {.na = 6, .nb = 6, .nk = 1});
  EXPECT_NEAR(dc_gain(fit.model) / dc_gain(truth), 1.0, 1e-6);
  EXPECT_GT(fit.report.simulation_fit.percent, 99.999);
}

TEST(FitArmax, ReachesTheNoiseFloorOfAFastSampledSixthOrderLoopAndItsDcGain) {
  // White tip noise is ARMAX with C = A. Before the fits ran in the difference basis and ARMAX
  // also started from OE, LM stopped 20 % above the noise floor with the DC gain 1 % off.
  PolynomialModel truth = fast_sampled_loop();
  truth.c = truth.a;
  const int n = 16000;
  const Eigen::VectorXd u = two_rate_prbs(n, 5);
  const Eigen::VectorXd y = simulate(truth, u) + gaussian(n, 2e-5, 6);
  const ArmaxFit fit = fit_armax(u, y, 1e-3, {.na = 6, .nb = 6, .nc = 6, .nk = 1});
  EXPECT_EQ(fit.report.termination, Termination::kConverged) << fit.report.full_report();
  const double true_cost = 0.5 * prediction_errors(truth, u, y).tail(n - 6).squaredNorm();
  EXPECT_LT(fit.report.final_cost, true_cost) << fit.report.full_report();
  EXPECT_NEAR(dc_gain(fit.model) / dc_gain(truth), 1.0, 5e-4);
  ASSERT_TRUE(fit.report.residuals.has_value());
  EXPECT_TRUE(fit.report.residuals->white) << fit.report.residuals->brief();
}

TEST(FitOe, ReachesTheNoiseFloorOfAFastSampledSixthOrderLoopAndItsDcGain) {
  const PolynomialModel truth = fast_sampled_loop();
  const int n = 16000;
  const Eigen::VectorXd u = two_rate_prbs(n, 7);
  const Eigen::VectorXd y = simulate(truth, u) + gaussian(n, 2e-5, 8);
  const OeFit fit = fit_oe(u, y, 1e-3, {.nb = 6, .nf = 6, .nk = 1});
  EXPECT_EQ(fit.report.termination, Termination::kConverged) << fit.report.full_report();
  const double true_cost = 0.5 * (y - simulate(truth, u)).tail(n - 6).squaredNorm();
  EXPECT_LT(fit.report.final_cost, true_cost) << fit.report.full_report();
  EXPECT_NEAR(dc_gain(fit.model) / dc_gain(truth), 1.0, 5e-4);
}

// OE(4,4,1): two lightly damped modes, poles at |z| = 0.99 (the rig's case at 1 kHz).
PolynomialModel lightly_damped_two_modes() {
  PolynomialModel m;
  m.f = sim::poly_q(sim::conj_pairs({{0.99, 0.05}, {0.99, 0.3}}));
  Eigen::VectorXd b(5);
  b << 0.0, 0.02, -0.01, 0.015, 0.005;
  m.b = b;
  m.nk = 1;
  m.sample_period_s = 1e-3;
  return m;
}

// The same as ARMAX with white output noise (C = A). Iterated from the subspace start (n4sid of
// order na) ARMAX converges to the same minimum as from the default starts (Hannan-Rissanen, OE),
// in as many iterations here (5; on the shipped joint-loop log 125 against 122): a second,
// independent start, not a faster one.
TEST(FitArmax, TheSubspaceStartReachesTheSameMinimumOnLightlyDampedData) {
  PolynomialModel truth = lightly_damped_two_modes();
  truth.a = truth.f;
  truth.f = Eigen::VectorXd::Ones(1);
  truth.c = truth.a;
  const int n = 16000;
  const Eigen::VectorXd u = random_binary(n, 1.0, 41, 2);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(n, 0.05, 42));
  ArmaxOptions o{.na = 4, .nb = 4, .nc = 4, .nk = 1};
  o.max_iterations = 400;
  const ArmaxFit plain = fit_armax(u, y, 1e-3, o);
  o.subspace_start = true;
  const ArmaxFit sub = fit_armax(u, y, 1e-3, o);
  std::cout << "default start: " << plain.report.iterations << " iterations, cost "
            << plain.report.final_cost << " (" << plain.report.message
            << "); n4sid start: " << sub.report.iterations << " iterations, cost "
            << sub.report.final_cost << " (" << sub.report.message << ")\n";
  EXPECT_NE(sub.report.message.find("started from n4sid"), std::string::npos);
  EXPECT_EQ(sub.report.termination, Termination::kConverged) << sub.report.full_report();
  EXPECT_NEAR(sub.report.final_cost / plain.report.final_cost, 1.0, 1e-6);
  EXPECT_LE(sub.report.iterations, plain.report.iterations + 5);
}

TEST(FitOe, TheSubspaceStartReachesTheSameMinimum) {
  const PolynomialModel truth = lightly_damped_two_modes();
  const int n = 16000;
  const Eigen::VectorXd u = random_binary(n, 1.0, 43, 2);
  const Eigen::VectorXd y = simulate(truth, u) + gaussian(n, 0.05, 44);
  OeOptions o{.nb = 4, .nf = 4, .nk = 1};
  o.max_iterations = 400;
  const OeFit plain = fit_oe(u, y, 1e-3, o);
  o.subspace_start = true;
  const OeFit sub = fit_oe(u, y, 1e-3, o);
  std::cout << "OE default start: " << plain.report.iterations << " iterations, cost "
            << plain.report.final_cost << "; subspace option: " << sub.report.iterations
            << " iterations, cost " << sub.report.final_cost << " (" << sub.report.message << ")\n";
  EXPECT_NE(sub.report.message.find("started from n4sid"), std::string::npos);
  EXPECT_EQ(sub.report.termination, Termination::kConverged) << sub.report.full_report();
  EXPECT_NEAR(sub.report.final_cost / plain.report.final_cost, 1.0, 1e-6);
}

TEST(FitArmax, AGivenInitialModelIsIteratedFromAndMustHaveTheFittedStructure) {
  const PolynomialModel truth = ljung_armax_2221();
  const Eigen::VectorXd u = random_binary(2000, 1.0, 41);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(2000, 1.0, 42));
  ArmaxOptions o{.na = 2, .nb = 2, .nc = 2, .nk = 1};
  const ArmaxFit free = fit_armax(u, y, 1e-3, o);
  o.initial_model = truth;
  const ArmaxFit from_truth = fit_armax(u, y, 1e-3, o);
  EXPECT_NE(from_truth.report.message.find("given initial model"), std::string::npos);
  EXPECT_NEAR(from_truth.report.initial_cost,
              0.5 * prediction_errors(truth, u, y).tail(1998).squaredNorm(), 1e-9);
  EXPECT_TRUE(flexid::test::matrices_near(from_truth.model.parameters(), free.model.parameters(),
                                          0.0, 1e-4));
  PolynomialModel wrong = truth;
  wrong.c = Eigen::VectorXd::Ones(1);
  o.initial_model = wrong;
  try {
    fit_armax(u, y, 1e-3, o);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ARMAX(2,2,2,1)"), std::string::npos) << e.what();
  }
}

TEST(FitArmax, ConstantInputIsRejected) {
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(500, 0.3);
  const Eigen::VectorXd y = gaussian(500, 1.0, 5);
  EXPECT_THROW(fit_armax(u, y, 1e-3), std::invalid_argument);
  EXPECT_THROW(fit_arx(u, y, 1e-3), std::invalid_argument);
}

TEST(FitArmax, NanInDataIsRejectedNamingTheSample) {
  Eigen::VectorXd u = gaussian(500, 1.0, 6), y = gaussian(500, 1.0, 7);
  y(123) = std::nan("");
  try {
    fit_armax(u, y, 1e-3);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sample 123"), std::string::npos) << e.what();
  }
}

TEST(FitArmax, TooFewSamplesForTheOrdersIsRejected) {
  const Eigen::VectorXd u = gaussian(30, 1.0, 8), y = gaussian(30, 1.0, 9);
  EXPECT_THROW(fit_armax(u, y, 1e-3, {.na = 6, .nb = 6, .nc = 4, .nk = 1}), std::invalid_argument);
  EXPECT_THROW(fit_arx(u, y, 1e-3, {.na = 0, .nb = 0, .nk = 1}), std::invalid_argument);
  EXPECT_THROW(fit_arx(u, y, 1e-3, {.na = -1, .nb = 2, .nk = 1}), std::invalid_argument);
}

TEST(FitArmax, HighOrdersThatFitTheDataGiveAModelNotACrash) {
  // 160 parameters on 500 samples fit (barely); the start and C stabilization must cope with
  // nearly conjugate roots of high-degree polynomials.
  const Eigen::VectorXd u = random_binary(500, 1.0, 43), y = sim::gaussian(500, 1.0, 44);
  const ArmaxFit fit = fit_armax(u, y, 1e-3, {.na = 60, .nb = 60, .nc = 40, .nk = 1});
  EXPECT_TRUE(fit.model.parameters().allFinite());
  EXPECT_LT(max_root_modulus(fit.model.c), 1.0);
}

TEST(FitArmax, NonConvergenceIsReportedNotThrown) {
  const PolynomialModel truth = ljung_armax_2221();
  const Eigen::VectorXd u = random_binary(2000, 1.0, 41);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(2000, 1.0, 42));
  ArmaxOptions o{.na = 2, .nb = 2, .nc = 2, .nk = 1};
  o.max_iterations = 1;
  o.function_tolerance = 0.0;
  o.parameter_tolerance = 0.0;
  const ArmaxFit fit = fit_armax(u, y, 1e-3, o);
  EXPECT_EQ(fit.report.termination, Termination::kMaxIterations);
  EXPECT_FALSE(fit.report.converged());
  EXPECT_FALSE(fit.report.warnings.empty());
  EXPECT_NE(fit.report.brief().find("max iterations"), std::string::npos) << fit.report.brief();
}

TEST(OrderScan, AicAndBicPickTheTrueArxOrder) {
  PolynomialModel truth = ljung_armax_2221();
  truth.c = Eigen::VectorXd::Ones(1);
  const Eigen::VectorXd u = random_binary(4000, 1.0, 51);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(4000, 0.5, 52));
  const OrderScan scan = scan_arx_orders(u, y, 1e-3, 1, 5, 1, 5, 1);
  ASSERT_EQ(scan.entries.size(), 25u);
  EXPECT_EQ(scan.entries[scan.best_bic].na, 2);
  EXPECT_EQ(scan.entries[scan.best_bic].nb, 2);
  // AIC may overfit by a little but never underfits this system.
  EXPECT_GE(scan.entries[scan.best_aic].na, 2);
  EXPECT_GE(scan.entries[scan.best_aic].nb, 2);
}

TEST(Validation, HeldOutDataFitIsHighForTheTrueStructure) {
  const PolynomialModel truth = ljung_armax_2221();
  const Eigen::VectorXd u = random_binary(4000, 1.0, 61);
  const Eigen::VectorXd y = sim::simulate_armax(truth, u, gaussian(4000, 0.1, 62));
  ArmaxFit fit = fit_armax(u.head(2000), y.head(2000), 1e-3, {.na = 2, .nb = 2, .nc = 2, .nk = 1});
  attach_validation(fit, u.tail(2000), y.tail(2000));
  ASSERT_TRUE(fit.report.validation_simulation_fit.has_value());
  EXPECT_EQ(fit.report.validation_simulation_fit->label(), "simulation, x0 estimated");
  EXPECT_EQ(fit.report.validation_prediction_fit->label(), "1-step prediction, x0 estimated");
  EXPECT_GT(fit.report.validation_simulation_fit->percent, 90.0);
  EXPECT_TRUE(fit.report.validation_residuals->white);
  EXPECT_TRUE(fit.report.validation_residuals->independent);
}

}  // namespace
}  // namespace flexid::ident
