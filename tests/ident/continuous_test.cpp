#include "flexid/ident/continuous.hpp"

#include <gtest/gtest.h>

#include "flexid/model/polynomial.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::ident {
namespace {

using flexid::test::matrices_near;
using model::DiscretizationMethod;

model::TransferFunction first_order(double b, double a, double ts) {
  // G(z) = b / (z - a).
  model::TransferFunction g;
  g.num = Eigen::Vector2d(0.0, b);
  g.den = Eigen::Vector2d(1.0, -a);
  g.sample_period_s = ts;
  return g;
}

TEST(ToContinuous, TustinOfFirstOrderMatchesClosedForm) {
  const double b = 0.2, a = 0.9, ts = 1e-3, k = 2.0 / ts;
  const ContinuousModel c =
      to_continuous(first_order(b, a, ts), {.method = DiscretizationMethod::kTustin});
  // z = (k + s)/(k - s): G(s) = b (k - s) / ((1 + a) s + k (1 - a)).
  ASSERT_EQ(c.poles.size(), 1);
  EXPECT_NEAR(c.poles(0).real(), -k * (1 - a) / (1 + a), 1e-9 * k);
  ASSERT_EQ(c.zeros.size(), 1);
  EXPECT_NEAR(c.zeros(0).real(), k, 1e-6 * k);
  EXPECT_TRUE(c.non_minimum_phase[0]);
  EXPECT_TRUE(c.discretization_artifact[0]);
  EXPECT_EQ(c.non_minimum_phase_count(), 0);
  EXPECT_EQ(c.non_minimum_phase_count(true), 1);
  const std::complex<double> s(0.0, 37.0);
  const std::complex<double> expected = b * (k - s) / ((1 + a) * s + k * (1 - a));
  EXPECT_NEAR(std::abs(c.tf.evaluate(s) - expected), 0.0, 1e-9 * std::abs(expected));
}

TEST(ToContinuous, ZohInverseOfFirstOrderMatchesClosedForm) {
  // ZOH of beta/(s - p): a = e^{pT}, b = beta (e^{pT} - 1)/p.
  const double ts = 1e-3, p = -50.0, beta = 3.0;
  const double a = std::exp(p * ts), b = beta * (a - 1.0) / p;
  const ContinuousModel c =
      to_continuous(first_order(b, a, ts), {.method = DiscretizationMethod::kZoh});
  EXPECT_NEAR(c.poles(0).real(), p, 1e-9 * std::abs(p));
  EXPECT_EQ(c.zeros.size(), 0);
  EXPECT_NEAR(c.tf.evaluate(0.0).real(), -beta / p, 1e-9);
  EXPECT_EQ(c.method, "zoh");
}

TEST(ToContinuous, PrewarpedTustinMatchesTheFrequencyResponseAtThePrewarpFrequency) {
  // A lightly damped resonance at 120 rad/s discretized at 5 ms by ZOH.
  model::TransferFunction gc;
  gc.num = Eigen::Vector3d(0.0, 0.0, 120.0 * 120.0);
  gc.den = Eigen::Vector3d(1.0, 2.0 * 0.05 * 120.0, 120.0 * 120.0);
  const double ts = 5e-3, w = 100.0;
  const model::LinearModel d = model::c2d(model::LinearModel::from_transfer_function(gc), ts);
  const ContinuousModel c =
      to_continuous(d, {.method = DiscretizationMethod::kTustin, .prewarp_rad_s = w});
  const std::complex<double> gd = d.frequency_response(w)(0, 0);
  const std::complex<double> gcw = c.tf.evaluate({0.0, w});
  EXPECT_NEAR(std::abs(gcw - gd), 0.0, 1e-9 * std::abs(gd));
  EXPECT_NE(c.method.find("prewarp"), std::string::npos);
}

TEST(ToContinuous, ZohInverseRecoversNonMinimumPhaseZerosOfAFlexibleArmLikeSystem) {
  // G(s) = 50 (s - 40)(s + 300) / ((s + 2)(s^2 + 2 0.02 60 s + 3600)(s + 80)): one NMP zero.
  const Eigen::VectorXd num =
      50.0 * model::poly_mul(Eigen::Vector2d(1, -40), Eigen::Vector2d(1, 300));
  Eigen::VectorXd den = model::poly_mul(Eigen::Vector2d(1, 2), Eigen::Vector3d(1, 2.4, 3600));
  den = model::poly_mul(den, Eigen::Vector2d(1, 80));
  model::TransferFunction gc;
  gc.num = num;
  gc.den = den;
  const model::LinearModel d = model::c2d(model::LinearModel::from_transfer_function(gc), 1e-3);
  const ContinuousModel c = to_continuous(d, {.method = DiscretizationMethod::kZoh});
  ASSERT_EQ(c.zeros.size(), 2);
  EXPECT_EQ(c.non_minimum_phase_count(), 1);
  const Eigen::VectorXcd nmp = c.non_minimum_phase_zeros();
  EXPECT_NEAR(nmp(0).real(), 40.0, 1e-6);
  Eigen::VectorXd poles_re(4);
  for (int i = 0; i < 4; ++i) poles_re(i) = c.poles(i).real();
  std::sort(poles_re.data(), poles_re.data() + 4);
  EXPECT_NEAR(poles_re(0), -80.0, 1e-6);
  EXPECT_NEAR(poles_re(1), -2.0, 1e-6);
  EXPECT_NEAR(poles_re(3), -1.2, 1e-6);  // The resonance -zeta w +- j w sqrt(1 - zeta^2).
}

TEST(ToContinuous, ZohInverseRefusesNegativeRealPoles) {
  EXPECT_THROW(to_continuous(first_order(1.0, -0.5, 1e-3), {.method = DiscretizationMethod::kZoh}),
               std::domain_error);
  model::TransferFunction g = first_order(1.0, 0.5, 0.0);
  EXPECT_THROW(to_continuous(g), std::invalid_argument);
}

}  // namespace
}  // namespace flexid::ident
