#include "flexid/model/linear_model.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "flexid/model/lsim.hpp"
#include "flexid/model/polynomial.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::model {
namespace {

using flexid::test::matrices_near;
using flexid::test::roots_near;
using Mat = Eigen::MatrixXd;

LinearModel first_order(double a) {
  return LinearModel(Mat::Constant(1, 1, -a), Mat::Constant(1, 1, a), Mat::Constant(1, 1, 1.0),
                     Mat::Zero(1, 1));
}

LinearModel oscillator(double wn, double zeta) {
  Mat a(2, 2), b(2, 1), c(1, 2);
  a << 0, 1, -wn * wn, -2 * zeta * wn;
  b << 0, wn * wn;
  c << 1, 0;
  return LinearModel(a, b, c, Mat::Zero(1, 1));
}

TEST(C2d, ZohOfFirstOrderLagMatchesClosedForm) {
  const double a = 7.0, t = 0.01;
  const LinearModel d = c2d(first_order(a), t);
  EXPECT_NEAR(d.a()(0, 0), std::exp(-a * t), 1e-14);
  EXPECT_NEAR(d.b()(0, 0), 1.0 - std::exp(-a * t), 1e-14);
  EXPECT_EQ(d.sample_period_s(), t);
}

TEST(C2d, ZohOfDoubleIntegratorMatchesClosedForm) {
  Mat a(2, 2), b(2, 1);
  a << 0, 1, 0, 0;
  b << 0, 1;
  const double t = 0.002;
  const LinearModel d = c2d(LinearModel(a, b, Mat::Identity(2, 2), Mat::Zero(2, 1)), t);
  Mat ad(2, 2), bd(2, 1);
  ad << 1, t, 0, 1;
  bd << t * t / 2, t;
  EXPECT_TRUE(matrices_near(d.a(), ad, 1e-13, 1e-15));
  EXPECT_TRUE(matrices_near(d.b(), bd, 1e-13, 1e-18));
}

TEST(C2d, ZohMapsPolesThroughExponential) {
  const double wn = 40.0, zeta = 0.05, t = 1e-3;
  const LinearModel d = c2d(oscillator(wn, zeta), t);
  const std::complex<double> s(-zeta * wn, wn * std::sqrt(1 - zeta * zeta));
  Eigen::VectorXcd expected(2);
  expected << std::exp(s * t), std::exp(std::conj(s) * t);
  EXPECT_TRUE(roots_near(d.poles(), expected, 1e-12));
}

TEST(C2d, TustinOfFirstOrderLagMatchesBilinearSubstitution) {
  const double a = 5.0, t = 0.02, k = 2.0 / t;
  const LinearModel d = c2d(first_order(a), t, {DiscretizationMethod::kTustin});
  // a / (k (z-1)/(z+1) + a) = a (z + 1) / ((k + a) z + (a - k))
  const TransferFunction tf = d.transfer_function();
  EXPECT_NEAR(tf.den(1) / tf.den(0), (a - k) / (k + a), 1e-13);
  EXPECT_NEAR(tf.num(0) / tf.den(0), a / (k + a), 1e-13);
  EXPECT_NEAR(tf.num(1) / tf.den(0), a / (k + a), 1e-13);
}

TEST(C2d, TustinWithPrewarpMatchesFrequencyResponseAtPrewarpFrequency) {
  const double wn = 200.0, zeta = 0.02, t = 5e-3, w0 = 150.0;
  const LinearModel g = oscillator(wn, zeta);
  const LinearModel warped = c2d(g, t, {DiscretizationMethod::kTustin, w0});
  const LinearModel plain = c2d(g, t, {DiscretizationMethod::kTustin});
  const auto exact = g.frequency_response(w0)(0, 0);
  EXPECT_NEAR(std::abs(warped.frequency_response(w0)(0, 0) - exact), 0.0, 1e-10 * std::abs(exact));
  // Without prewarp the bilinear map distorts frequencies this close to the resonance.
  EXPECT_GT(std::abs(plain.frequency_response(w0)(0, 0) - exact), 1e-3 * std::abs(exact));
}

TEST(D2c, ZohAndTustinRoundTripToTenDigits) {
  const LinearModel g = oscillator(60.0, 0.1);
  for (auto method : {DiscretizationMethod::kZoh, DiscretizationMethod::kTustin}) {
    for (double w0 : {0.0, 30.0}) {
      if (method == DiscretizationMethod::kZoh && w0 > 0) continue;
      const DiscretizationOptions o{method, w0};
      const LinearModel back = d2c(c2d(g, 1e-3, o), o);
      EXPECT_TRUE(matrices_near(back.a(), g.a(), 1e-10, 1e-10));
      EXPECT_TRUE(matrices_near(back.b(), g.b(), 1e-10, 1e-10));
      EXPECT_TRUE(matrices_near(back.c(), g.c(), 1e-10, 1e-10));
      EXPECT_TRUE(matrices_near(back.d(), g.d(), 1e-10, 1e-10));
    }
  }
}

TEST(D2c, ZohInverseOfFirstOrderMatchesLogarithm) {
  const double p = 0.9, t = 0.1;
  const LinearModel d(Mat::Constant(1, 1, p), Mat::Constant(1, 1, 1 - p), Mat::Constant(1, 1, 1),
                      Mat::Zero(1, 1), t);
  const LinearModel c = d2c(d);
  EXPECT_NEAR(c.a()(0, 0), std::log(p) / t, 1e-12);
  EXPECT_NEAR(c.dc_gain(), 1.0, 1e-12);
}

TEST(D2c, ZohRejectsPoleOnNegativeRealAxis) {
  const LinearModel d(Mat::Constant(1, 1, -0.5), Mat::Constant(1, 1, 1), Mat::Constant(1, 1, 1),
                      Mat::Zero(1, 1), 0.01);
  EXPECT_THROW(d2c(d), std::domain_error);
  EXPECT_NO_THROW(d2c(d, {DiscretizationMethod::kTustin}));
}

TEST(Resample, HalfMillisecondToOneMillisecondEqualsDirectDiscretization) {
  const LinearModel g = oscillator(233.0, 0.01);
  const LinearModel fine = c2d(g, 0.5e-3), direct = c2d(g, 1e-3);
  const LinearModel resampled = resample(fine, 1e-3);
  EXPECT_TRUE(matrices_near(resampled.a(), direct.a(), 1e-12, 1e-13));
  EXPECT_TRUE(matrices_near(resampled.b(), direct.b(), 1e-12, 1e-13));
  EXPECT_EQ(resampled.sample_period_s(), 1e-3);
}

TEST(Resample, NonIntegerRatioEqualsDirectDiscretization) {
  const LinearModel g = oscillator(50.0, 0.2);
  const LinearModel resampled = resample(c2d(g, 1e-3), 0.7e-3);
  const LinearModel direct = c2d(g, 0.7e-3);
  EXPECT_TRUE(matrices_near(resampled.a(), direct.a(), 1e-10, 1e-11));
  EXPECT_TRUE(matrices_near(resampled.b(), direct.b(), 1e-10, 1e-11));
}

TEST(TransferFunction, RealizationRoundTripsPolesZerosAndGain) {
  TransferFunction tf;
  // 3 (s - 2)(s + 3) / ((s + 1)(s + 4)(s + 5))
  tf.num = 3.0 * poly_mul((Eigen::VectorXd(2) << 1, -2).finished(),
                          (Eigen::VectorXd(2) << 1, 3).finished());
  tf.den = poly_mul(
      poly_mul((Eigen::VectorXd(2) << 1, 1).finished(), (Eigen::VectorXd(2) << 1, 4).finished()),
      (Eigen::VectorXd(2) << 1, 5).finished());
  const LinearModel m = LinearModel::from_transfer_function(tf);
  Eigen::VectorXcd zeros(2), poles(3);
  zeros << 2.0, -3.0;
  poles << -1.0, -4.0, -5.0;
  EXPECT_TRUE(roots_near(m.zeros(), zeros, 1e-10));
  EXPECT_TRUE(roots_near(m.poles(), poles, 1e-10));
  EXPECT_EQ(m.relative_degree(), 1);
  EXPECT_NEAR(m.dc_gain(), 3.0 * (-2.0) * 3.0 / 20.0, 1e-12);
  const TransferFunction back = m.transfer_function();
  EXPECT_TRUE(matrices_near(back.num.tail(3), tf.num, 1e-10, 1e-12));
  EXPECT_TRUE(matrices_near(back.den, tf.den, 1e-10, 1e-12));
  const std::complex<double> s(0.3, 2.0);
  EXPECT_NEAR(std::abs(m.frequency_response(2.0)(0, 0) - tf.evaluate({0.0, 2.0})), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(back.evaluate(s) - tf.evaluate(s)), 0.0, 1e-12);
}

TEST(Feedback, UnityFeedbackAroundIntegratorGivesFirstOrderLag) {
  const LinearModel integrator(Mat::Zero(1, 1), Mat::Constant(1, 1, 2.0), Mat::Constant(1, 1, 1),
                               Mat::Zero(1, 1));
  const LinearModel unity(Mat(0, 0), Mat(0, 1), Mat(1, 0), Mat::Constant(1, 1, 1.0));
  const LinearModel cl = feedback(integrator, unity);
  EXPECT_NEAR(cl.poles()(0).real(), -2.0, 1e-14);
  EXPECT_NEAR(cl.dc_gain(), 1.0, 1e-14);
}

TEST(Series, CascadeMultipliesTransferFunctions) {
  const LinearModel g1 = first_order(3.0), g2 = oscillator(10.0, 0.3);
  const LinearModel g = series(g1, g2);
  for (double w : {0.5, 3.0, 12.0}) {
    const auto expected = g1.frequency_response(w)(0, 0) * g2.frequency_response(w)(0, 0);
    EXPECT_NEAR(std::abs(g.frequency_response(w)(0, 0) - expected), 0.0, 1e-12);
  }
}

TEST(Lsim, StepResponseOfFirstOrderLagMatchesExponential) {
  const double a = 4.0, t = 0.01;
  const LsimResult r = lsim(first_order(a), Mat::Ones(200, 1), t);
  for (int k : {0, 10, 199}) EXPECT_NEAR(r.y(k, 0), 1.0 - std::exp(-a * t * k), 1e-12);
}

TEST(LinearModel, RejectsInconsistentSizesAndNonFiniteEntries) {
  EXPECT_THROW(LinearModel(Mat::Zero(2, 2), Mat::Zero(3, 1), Mat::Zero(1, 2), Mat::Zero(1, 1)),
               std::invalid_argument);
  Mat a = Mat::Zero(1, 1);
  a(0, 0) = NAN;
  EXPECT_THROW(LinearModel(a, Mat::Zero(1, 1), Mat::Zero(1, 1), Mat::Zero(1, 1)),
               std::invalid_argument);
  EXPECT_THROW(c2d(first_order(1.0), -1e-3), std::invalid_argument);
}

}  // namespace
}  // namespace flexid::model
