// Uncertainty propagation (ident/uncertainty.hpp): closed forms for one-parameter cases, the
// linearization against Monte Carlo through sample_models, and the predicted pole spread against
// the spread of ARX estimates over independent noise realizations.
#include "flexid/ident/uncertainty.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "flexid/ident/pem.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

using model::PolynomialModel;

PolynomialModel first_order(double a1, double b1, double ts = 0.01) {
  PolynomialModel m;
  m.a = Eigen::Vector2d(1.0, a1);
  m.b = Eigen::Vector2d(0.0, b1);
  m.nk = 1;
  m.sample_period_s = ts;
  return m;
}

// A lightly damped resonance: poles 0.95 e^{+-j0.3}, B = 0.2 q^-1 + 0.1 q^-2 (a zero at -0.5).
PolynomialModel resonance() {
  PolynomialModel m;
  m.a = sim::poly_q(sim::conj_pairs({{0.95, 0.3}}));
  m.b = Eigen::Vector3d(0.0, 0.2, 0.1);
  m.nk = 1;
  m.sample_period_s = 0.01;
  return m;
}

Eigen::MatrixXd some_covariance(int n, double scale) {
  // A full covariance with correlations: L L' with a fixed lower-triangular L.
  Eigen::MatrixXd l = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j <= i; ++j) l(i, j) = (i == j ? 1.0 : 0.3 * std::cos(1.0 + i + 2 * j));
  }
  return scale * scale * l * l.transpose();
}

TEST(ResponseBand, OnlyTheGainUncertainGivesItsRelativeDeviationInDecibelsAtEveryFrequency) {
  // G = b1 z^-1 / (1 + a1 z^-1): d|G|/|G| = db1/b1 whatever the frequency, and the phase does
  // not move.
  const PolynomialModel m = first_order(-0.8, 0.5);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  cov(1, 1) = 0.01 * 0.01;
  const Eigen::Vector3d f(0.0, 5.0, 40.0);
  const ResponseBand band = response_band(m, cov, f);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(band.magnitude_db_std(i), 20.0 / std::log(10.0) * 0.01 / 0.5, 1e-12);
    EXPECT_NEAR(band.phase_deg_std(i), 0.0, 1e-6);  // sqrt of round-off
  }
  EXPECT_NEAR(band.magnitude_db(0), 20.0 * std::log10(0.5 / 0.2), 1e-12);
}

TEST(ResponseBand, OnlyThePoleUncertainAtZeroFrequencyGivesTheClosedFormDerivative) {
  // At z = 1, G = b / (1 + a): d|G| / |G| = -da / (1 + a).
  const PolynomialModel m = first_order(-0.8, 0.5);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  cov(0, 0) = 0.002 * 0.002;
  const ResponseBand band = response_band(m, cov, Eigen::VectorXd::Zero(1));
  EXPECT_NEAR(band.magnitude_db_std(0), 20.0 / std::log(10.0) * 0.002 / 0.2, 1e-12);
}

TEST(ResponseBand, MatchesTheSpreadOfSampledModelsWhereTheLinearizationHolds) {
  const PolynomialModel m = resonance();
  const Eigen::MatrixXd cov = some_covariance(m.parameter_count(), 2e-4);
  Eigen::VectorXd f(4);
  f << 0.5, 4.0, 4.77, 20.0;  // below, near and at the resonance (0.3 rad / (2 pi T) = 4.77 Hz)
  const ResponseBand band = response_band(m, cov, f);
  const std::vector<PolynomialModel> draws = sample_models(m, cov, 20000, 7);
  for (Eigen::Index i = 0; i < f.size(); ++i) {
    double s1 = 0.0, s2 = 0.0, p1 = 0.0, p2 = 0.0;
    for (const auto& d : draws) {
      const ResponseBand one = response_band(d, cov, f.segment(i, 1));
      const double db = one.magnitude_db(0);
      double ph = one.phase_deg(0) - band.phase_deg(i);
      ph -= 360.0 * std::round(ph / 360.0);
      s1 += db;
      s2 += db * db;
      p1 += ph;
      p2 += ph * ph;
    }
    const double n = static_cast<double>(draws.size());
    const double sd_db = std::sqrt(s2 / n - (s1 / n) * (s1 / n));
    const double sd_ph = std::sqrt(p2 / n - (p1 / n) * (p1 / n));
    // Monte Carlo noise is 1/sqrt(2n) = 0.5 %; the rest is second-order terms.
    EXPECT_NEAR(sd_db / band.magnitude_db_std(i), 1.0, 0.05) << "at " << f(i) << " Hz";
    EXPECT_NEAR(sd_ph / band.phase_deg_std(i), 1.0, 0.05) << "at " << f(i) << " Hz";
  }
}

TEST(PoleZeroConfidence, AFirstOrderPoleHasThePoleParametersDeviationOnTheRealAxis) {
  // A = 1 + a1 z^-1: the pole is -a1, so its deviation is a1's and it stays real.
  const PolynomialModel m = first_order(-0.9, 0.5);
  Eigen::Matrix2d cov;
  cov << 0.003 * 0.003, 0.0, 0.0, 0.01 * 0.01;
  const PoleZeroConfidence pz = pole_zero_confidence(m, cov);
  ASSERT_EQ(pz.poles.size(), 1u);
  EXPECT_NEAR(pz.poles[0].value.real(), 0.9, 1e-12);
  EXPECT_NEAR(std::sqrt(pz.poles[0].covariance(0, 0)), 0.003, 1e-12);
  EXPECT_NEAR(pz.poles[0].covariance(1, 1), 0.0, 1e-18);
  EXPECT_TRUE(pz.zeros.empty());  // b has one coefficient: no finite zero
}

TEST(PoleZeroConfidence, ComplexPolesAndAZeroMatchTheCovarianceOfSampledModelsRoots) {
  const PolynomialModel m = resonance();
  const Eigen::MatrixXd cov = some_covariance(m.parameter_count(), 1e-4);
  const PoleZeroConfidence pz = pole_zero_confidence(m, cov);
  ASSERT_EQ(pz.poles.size(), 2u);
  ASSERT_EQ(pz.zeros.size(), 1u);
  const RootConfidence& upper = pz.poles[0].value.imag() > 0 ? pz.poles[0] : pz.poles[1];
  EXPECT_NEAR(std::abs(upper.value), 0.95, 1e-12);
  EXPECT_NEAR(pz.zeros[0].value.real(), -0.5, 1e-12);
  Eigen::Matrix2d c_pole = Eigen::Matrix2d::Zero();
  double zero_var = 0.0;
  const std::vector<PolynomialModel> draws = sample_models(m, cov, 20000, 3);
  for (const auto& d : draws) {
    const PoleZeroConfidence one = pole_zero_confidence(d, cov);
    const std::complex<double> p =
        one.poles[0].value.imag() > 0 ? one.poles[0].value : one.poles[1].value;
    const Eigen::Vector2d dp(p.real() - upper.value.real(), p.imag() - upper.value.imag());
    c_pole += dp * dp.transpose();
    zero_var += std::pow(one.zeros[0].value.real() + 0.5, 2);
  }
  c_pole /= static_cast<double>(draws.size());
  zero_var /= static_cast<double>(draws.size());
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(std::sqrt(c_pole(i, i) / upper.covariance(i, i)), 1.0, 0.05) << i;
  }
  EXPECT_NEAR(c_pole(0, 1) / std::sqrt(c_pole(0, 0) * c_pole(1, 1)),
              upper.covariance(0, 1) / std::sqrt(upper.covariance(0, 0) * upper.covariance(1, 1)),
              0.05);
  EXPECT_NEAR(std::sqrt(zero_var / pz.zeros[0].covariance(0, 0)), 1.0, 0.05);
}

TEST(PoleZeroConfidence, ARepeatedRootHasNoFirstOrderDeviation) {
  PolynomialModel m = first_order(0.0, 1.0);
  m.a = Eigen::Vector3d(1.0, -1.6, 0.64);  // (1 - 0.8 q^-1)^2
  const PoleZeroConfidence pz = pole_zero_confidence(m, 1e-6 * Eigen::Matrix3d::Identity());
  ASSERT_EQ(pz.poles.size(), 2u);
  EXPECT_FALSE(pz.poles[0].covariance.allFinite());
  EXPECT_TRUE(confidence_ellipse(pz.poles[0], 2.0).empty());
}

TEST(PoleZeroConfidence, ZohMapToTheSPlaneScalesByOneOverTzAndMatchesSampledPoles) {
  const PolynomialModel m = resonance();
  const Eigen::MatrixXd cov = some_covariance(m.parameter_count(), 1e-4);
  const PoleZeroConfidence s = to_s_plane(pole_zero_confidence(m, cov), SPlaneMap::kZoh);
  const RootConfidence& upper = s.poles[0].value.imag() > 0 ? s.poles[0] : s.poles[1];
  EXPECT_NEAR(upper.value.real(), std::log(0.95) / 0.01, 1e-9);
  EXPECT_NEAR(upper.value.imag(), 0.3 / 0.01, 1e-9);
  double var_re = 0.0;
  const std::vector<PolynomialModel> draws = sample_models(m, cov, 20000, 11);
  for (const auto& d : draws) {
    const PoleZeroConfidence one = to_s_plane(pole_zero_confidence(d, cov), SPlaneMap::kZoh);
    const std::complex<double> p =
        one.poles[0].value.imag() > 0 ? one.poles[0].value : one.poles[1].value;
    var_re += std::pow(p.real() - upper.value.real(), 2);
  }
  var_re /= static_cast<double>(draws.size());
  EXPECT_NEAR(std::sqrt(var_re / upper.covariance(0, 0)), 1.0, 0.05);
}

TEST(PoleZeroConfidence, TustinMapOfARealRootHasTheBilinearDerivative) {
  // s = (2/T)(z - 1)/(z + 1): ds/dz = 4 / (T (z + 1)^2) on the real axis.
  const PolynomialModel m = first_order(-0.9, 0.5, 0.001);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  cov(0, 0) = 1e-6;
  const PoleZeroConfidence s = to_s_plane(pole_zero_confidence(m, cov), SPlaneMap::kTustin);
  EXPECT_NEAR(s.poles[0].value.real(), 2000.0 * (0.9 - 1.0) / 1.9, 1e-9);
  EXPECT_NEAR(std::sqrt(s.poles[0].covariance(0, 0)), 1e-3 * 4.0 / (0.001 * 1.9 * 1.9), 1e-9);
}

TEST(PoleZeroConfidence, PredictedPoleSpreadMatchesTheSpreadOfArxEstimatesOverNoiseRealizations) {
  // The covariance sigma^2 (Phi' Phi)^-1 of one fit predicts how far the next realization's
  // estimate lands: the property the ellipses claim.
  PolynomialModel truth;
  truth.a = sim::poly_q(sim::conj_pairs({{0.9, 0.4}}));
  truth.b = Eigen::Vector3d(0.0, 0.5, 0.25);
  truth.sample_period_s = 0.01;
  const int n = 2000, runs = 200;
  const Eigen::VectorXd u = sim::random_binary(n, 1.0, 5);
  ArxOptions o;
  o.na = 2;
  o.nb = 2;
  o.residual_tests = false;
  const std::complex<double> p0 = std::polar(0.9, 0.4);  // the true upper pole
  double predicted = 0.0, spread = 0.0;
  for (int r = 0; r < runs; ++r) {
    // ARX noise (C = 1): y = B/A u + 1/A e.
    const Eigen::VectorXd y = sim::simulate_armax(truth, u, sim::gaussian(n, 0.1, 100 + r));
    const ArxFit fit = fit_arx(u, y, truth.sample_period_s, o);
    const PoleZeroConfidence pz = pole_zero_confidence(fit.model, fit.covariance);
    const RootConfidence& up = pz.poles[0].value.imag() > 0 ? pz.poles[0] : pz.poles[1];
    predicted += up.modulus_std * up.modulus_std;
    spread += std::pow(std::abs(up.value) - std::abs(p0), 2);
  }
  // 200 realizations: the empirical deviation is within ~10 % (1/sqrt(2 * 200) = 5 % sd).
  EXPECT_NEAR(std::sqrt(spread / predicted), 1.0, 0.15);
}

TEST(SampleModels, DrawsHaveTheGivenMeanAndCovarianceAndAreReproducible) {
  const PolynomialModel m = resonance();
  const Eigen::MatrixXd cov = some_covariance(m.parameter_count(), 1e-2);
  const std::vector<PolynomialModel> a = sample_models(m, cov, 40000, 21);
  const std::vector<PolynomialModel> b = sample_models(m, cov, 3, 21);
  EXPECT_EQ(a[2].parameters(), b[2].parameters());
  const Eigen::VectorXd theta = m.parameters();
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(theta.size());
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(theta.size(), theta.size());
  for (const auto& d : a) {
    const Eigen::VectorXd x = d.parameters() - theta;
    mean += x;
    c += x * x.transpose();
  }
  mean /= a.size();
  c /= a.size();
  for (Eigen::Index i = 0; i < theta.size(); ++i) {
    EXPECT_LT(std::abs(mean(i)), 4.0 * std::sqrt(cov(i, i) / a.size())) << i;
    EXPECT_NEAR(c(i, i) / cov(i, i), 1.0, 0.05) << i;
  }
}

TEST(SampleModels, RefusesACovarianceThatIsNotPositiveSemiDefinite) {
  const PolynomialModel m = first_order(-0.5, 1.0);
  Eigen::Matrix2d cov;
  cov << 1.0, 2.0, 2.0, 1.0;
  EXPECT_NE(sim::thrown([&] { sample_models(m, cov, 2); }).find("not positive semi-definite"),
            std::string::npos);
  EXPECT_NE(
      sim::thrown([&] { sample_models(m, Eigen::Matrix3d::Identity(), 2); }).find("expected 2x2"),
      std::string::npos);
}

TEST(ParameterCovariance, IsDRDAndNamesAParameterTheDataDoNotDetermine) {
  datasets::ParameterEstimate e;
  e.names = {"a1", "b1"};
  e.values = Eigen::Vector2d(-0.5, 1.0);
  e.standard_deviations = Eigen::Vector2d(0.1, 0.2);
  e.correlations = Eigen::Matrix2d::Identity();
  e.correlations(0, 1) = e.correlations(1, 0) = -0.5;
  const Eigen::MatrixXd c = parameter_covariance(e, "m.yaml");
  EXPECT_NEAR(c(0, 0), 0.01, 1e-15);
  EXPECT_NEAR(c(0, 1), -0.5 * 0.1 * 0.2, 1e-15);
  e.standard_deviations(1) = INFINITY;
  const std::string msg = sim::thrown([&] { parameter_covariance(e, "m.yaml"); });
  EXPECT_NE(msg.find("m.yaml: parameter b1"), std::string::npos) << msg;
}

TEST(ConfidenceEllipse, PointsLieAtTheGivenMahalanobisDistance) {
  RootConfidence r;
  r.value = {0.5, 0.2};
  r.covariance << 4e-4, 1e-4, 1e-4, 1e-4;
  const auto pts = confidence_ellipse(r, 2.0, 36);
  ASSERT_EQ(pts.size(), 37u);
  const Eigen::Matrix2d inv = r.covariance.inverse();
  for (const auto& p : pts) {
    const Eigen::Vector2d d(p.real() - 0.5, p.imag() - 0.2);
    EXPECT_NEAR(std::sqrt(d.dot(inv * d)), 2.0, 1e-9);
  }
}

}  // namespace
}  // namespace flexid::ident
