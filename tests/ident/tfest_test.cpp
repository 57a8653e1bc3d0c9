// tfest against closed forms: a known continuous system's transfer function recovered from its
// exact frequency response, a noisy Welch estimate's modes within the fit's own standard
// deviations, the rigid mode held as fixed integrators, and bad options named.
#include "flexid/ident/tfest.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>

#include "flexid/ident/frf.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/lsim.hpp"
#include "flexid/model/params.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

using cd = std::complex<double>;
using Eigen::MatrixXd;
using Eigen::VectorXd;

constexpr double kPi = 3.14159265358979323846;
constexpr double kTs = 1e-3;

// Output 0 of sim::two_modes_continuous: G(s) = 1 / (s^2 + 2 z1 w1 s + w1^2) + 2 / (...):
// 4 poles, 2 zeros.
model::LinearModel two_modes() { return sim::two_modes_continuous().select({0}, {0}); }

FrequencyData exact_frf(const model::LinearModel& g, double f0, double f1, int lines) {
  FrequencyData d;
  d.sample_period_s = kTs;
  d.frequency_hz = VectorXd::LinSpaced(lines, f0, f1);
  d.input = Eigen::VectorXcd::Ones(lines);
  d.output.resize(lines, 1);
  for (int k = 0; k < lines; ++k) {
    d.output(k, 0) = g.frequency_response(2 * kPi * d.frequency_hz(k))(0, 0);
  }
  // Relative weighting: every line's error counts as a fraction of |H| there.
  d.weight = d.output.cwiseAbs().cwiseInverse();
  return d;
}

TEST(FitTfest, RecoversAKnownTransferFunctionFromItsExactFrequencyResponse) {
  const model::LinearModel g = two_modes();
  const TfestFit fit = fit_tfest(exact_frf(g, 0.5, 80.0, 300), {.poles = 4, .zeros = 2});
  EXPECT_EQ(fit.report.termination, Termination::kConverged) << fit.report.message;
  ASSERT_EQ(fit.frequency_hz.size(), 2u);
  EXPECT_NEAR(fit.frequency_hz[0] / 6.0, 1.0, 1e-8);
  EXPECT_NEAR(fit.frequency_hz[1] / 31.0, 1.0, 1e-8);
  EXPECT_NEAR(fit.damping_ratio[0] / 0.02, 1.0, 1e-7);
  EXPECT_NEAR(fit.damping_ratio[1] / 0.04, 1.0, 1e-7);
  EXPECT_GT(fit.fit_percent, 99.9999);
  // The same transfer function as the state space's, coefficient by coefficient.
  const model::TransferFunction exact = g.transfer_function();
  const VectorXd num = exact.num.tail(3) / exact.den(0), den = exact.den / exact.den(0);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(fit.tf.num(i) / num(i), 1.0, 1e-7) << i;
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(fit.tf.den(i) / den(i), 1.0, 1e-7) << i;
  EXPECT_EQ(fit.zeros.size(), 2);
}

// A start the stabilization diagram cannot give (one order only: no pole is stable over three):
// the pairs start at the most prominent peaks of |H| and still reach the true modes; a pair
// beyond the peaks starts log-evenly over the band, and both are said.
TEST(FitTfest, StartsAtThePeaksOfTheResponseWhenTheDiagramShowsTooFewModes) {
  const model::LinearModel g = two_modes();
  TfestOptions o{.poles = 4, .zeros = 2};
  o.start.min_order = 2;
  o.start.max_order = 2;
  const TfestFit fit = fit_tfest(exact_frf(g, 0.5, 80.0, 300), o);
  EXPECT_NE(fit.start.find("0 of 2 pole pairs from stable modes, 2 from peaks of |H|"),
            std::string::npos)
      << fit.start;
  ASSERT_FALSE(fit.warnings.empty());
  EXPECT_NE(fit.warnings.front().find("2 started at peaks of |H|"), std::string::npos)
      << fit.warnings.front();
  ASSERT_EQ(fit.frequency_hz.size(), 2u);
  EXPECT_NEAR(fit.frequency_hz[0] / 6.0, 1.0, 1e-8);
  EXPECT_NEAR(fit.frequency_hz[1] / 31.0, 1.0, 1e-8);

  TfestOptions three{.poles = 6, .zeros = 2};
  three.start.min_order = 2;
  three.start.max_order = 2;
  const TfestFit more = fit_tfest(exact_frf(g, 0.5, 80.0, 300), three);
  EXPECT_NE(more.start.find("2 from peaks of |H| (the rest spread over the band)"),
            std::string::npos)
      << more.start;
  EXPECT_NE(more.warnings.front().find("the rest log-evenly over the band"), std::string::npos)
      << more.warnings.front();
}

// The exact response plus complex Gaussian noise of known sigma per line, weighted by 1 / sigma:
// the modes lie within 3 of the fit's own standard deviations of the truth (the covariance is
// honest, not decorative).
TEST(FitTfest, ANoisyResponsesModesLieWithinTheFitsOwnStandardDeviations) {
  const model::LinearModel g = two_modes();
  FrequencyData d = exact_frf(g, 0.5, 80.0, 400);
  const VectorXd e = sim::gaussian(800, 1.0, 21);
  for (Eigen::Index k = 0; k < d.frequency_hz.size(); ++k) {
    const double sigma = 0.02 * std::abs(d.output(k, 0));  // 2 % of |H|, each line
    d.output(k, 0) += sigma / std::sqrt(2.0) * cd(e(2 * k), e(2 * k + 1));
    d.weight(k, 0) = 1.0 / sigma;
  }
  const TfestFit fit = fit_tfest(d, {.poles = 4, .zeros = 2});
  ASSERT_EQ(fit.frequency_hz.size(), 2u);
  const double f_true[2] = {6.0, 31.0}, z_true[2] = {0.02, 0.04};
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(std::abs(fit.frequency_hz[i] - f_true[i]), 3 * fit.frequency_std_hz[i]) << i;
    EXPECT_LT(std::abs(fit.damping_ratio[i] - z_true[i]), 3 * fit.damping_std[i]) << i;
    EXPECT_GT(fit.frequency_std_hz[i], 0.0);
    EXPECT_LT(fit.frequency_std_hz[i], 0.01 * f_true[i]);
  }
}

// Welch H1 from a noisy sampled record: the continuous model leaves out the ZOH's half-sample
// delay (5.6 degrees at 31 Hz), a bias beyond the noise, yet the modes come out within 0.5 % in
// frequency and 10 % in damping.
TEST(FitTfest, ModesOfAWelchEstimateFromASampledRecordAreWithinHalfAPercent) {
  const model::LinearModel g = model::c2d(two_modes(), kTs);
  const int n = 1 << 17;
  const VectorXd u = sim::random_binary(n, 1.0, 7, 1);
  VectorXd y = model::lsim(g, u).y.col(0);
  const double rms = std::sqrt(y.squaredNorm() / n);
  y += sim::gaussian(n, 0.05 * rms, 8);
  FrfOptions fo;
  fo.segment_length = 16384;
  const FrfEstimate e = estimate_frf(u, y, kTs, fo);
  const FrequencyData d = frequency_data(e, kTs, 0.0, 1.0, 60.0);
  const TfestFit fit = fit_tfest(d, {.poles = 4, .zeros = 2});
  ASSERT_EQ(fit.frequency_hz.size(), 2u);
  const double f_true[2] = {6.0, 31.0}, z_true[2] = {0.02, 0.04};
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(fit.frequency_hz[i] / f_true[i], 1.0, 0.005) << i;
    EXPECT_NEAR(fit.damping_ratio[i] / z_true[i], 1.0, 0.10) << i;
    EXPECT_TRUE(std::isfinite(fit.frequency_std_hz[i]) && fit.frequency_std_hz[i] > 0);
  }
}

// Torque -> hub angle of the IST rig: the rigid mode (1 / (J s^2)) as two fixed integrators and
// the first two flexible modes as free pairs, on the exact response below the third mode.
TEST(FitTfest, HoldsTheRigidModeAsFixedIntegratorsAndFindsTheFlexibleModes) {
  using model::OutputChannel;
  const model::LinearModel g =
      model::FlexibleLinkModel(model::preset("ist-rig"), 4).state_space({OutputChannel::kHub});
  const FrequencyData d = exact_frf(g, 1.0, 40.0, 400);
  const TfestFit fit = fit_tfest(d, {.poles = 4, .zeros = 4, .integrators = 2});
  const auto modes = sim::continuous_modes(g);
  ASSERT_EQ(fit.frequency_hz.size(), 2u);
  // The modes above the band leave a residual stiffness the 4 zeros absorb: 0.5 %.
  EXPECT_NEAR(fit.frequency_hz[0] / modes[0].first, 1.0, 0.005);
  EXPECT_NEAR(fit.frequency_hz[1] / modes[1].first, 1.0, 0.005);
  EXPECT_EQ(std::abs(fit.poles(0)), 0.0);
  EXPECT_EQ(std::abs(fit.poles(1)), 0.0);
  EXPECT_GT(fit.fit_percent, 95.0);
}

TEST(FitTfest, BadOptionsAreRefusedNamingThem) {
  const FrequencyData d = exact_frf(two_modes(), 0.5, 80.0, 50);
  const auto message = [&](TfestOptions o) { return sim::thrown([&] { fit_tfest(d, o); }); };
  EXPECT_NE(message({.poles = 0}).find("expected poles >= 1"), std::string::npos);
  EXPECT_NE(message({.poles = 2, .zeros = 3}).find("a proper model"), std::string::npos);
  EXPECT_NE(message({.poles = 2, .zeros = 0, .integrators = 0, .output = 1}).find("output 1"),
            std::string::npos);
  EXPECT_NE(message({.poles = 60, .zeros = 40}).find("weighted lines"), std::string::npos);
}

}  // namespace
}  // namespace flexid::ident
