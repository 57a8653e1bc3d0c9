#include "flexid/model/sensors.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace flexid::model {
namespace {

TEST(Sensors, EncoderModelsX4QuadratureAt8000CountsPerRevolution) {
  FlexibleLinkModel link(preset("ist"), 1);
  SensorSuite s(link);
  EXPECT_EQ(s.counts_per_rev(), 8000);
  EXPECT_NEAR(s.encoder_resolution_rad(), 2 * M_PI / 8000, 1e-15);
  EXPECT_EQ(s.encoder_counts(0.0), 0);
  EXPECT_EQ(s.encoder_counts(2 * M_PI), 8000);
  EXPECT_EQ(s.encoder_counts(-2 * M_PI), -8000);
  const double res = s.encoder_resolution_rad();
  EXPECT_EQ(s.encoder_counts(0.4 * res), 0);
  EXPECT_EQ(s.encoder_counts(1.6 * res), 1);
  EXPECT_EQ(s.encoder_counts(-0.4 * res), -1);  // last edge passed going negative
  // Quantization error is within one count for any angle.
  for (double th = -3.0; th < 3.0; th += 0.0123) {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(3);
    q(0) = th;
    const SensorReading r = s.read(q, 0.0);
    EXPECT_LE(th - r.encoder_angle_rad, res + 1e-15);
    EXPECT_GE(th - r.encoder_angle_rad, -1e-12);
  }
}

TEST(Sensors, NoiselessGaugesReadGainTimesCurvaturePlusOffset) {
  FlexibleLinkModel link(preset("ist"), 2);
  SensorOptions o;
  for (double s : {0.045, 0.18, 0.32}) o.gauges.push_back({s, 2.5, 0.1, 0.0});
  SensorSuite sensors(link, o);
  Eigen::VectorXd q(5);
  q << 0.3, 0.01, 0.02, 0.03, 0.04;
  const SensorReading r = sensors.read(q, 1.0);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.gauges(i), 2.5 * link.curvature_row(o.gauges[i].position_m).dot(q) + 0.1, 1e-14);
  }
  EXPECT_NEAR(r.tip_truth_m, (0.075 + 0.5) * 0.3 + 0.03, 1e-14);
}

TEST(Sensors, GaugeNoiseIsGaussianWithTheConfiguredStandardDeviation) {
  FlexibleLinkModel link(preset("ist"), 1);
  SensorOptions o;
  o.gauges = {{0.045, 1.0, 0.0, 0.01}};
  SensorSuite sensors(link, o);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(3);
  const int n = 40000;
  double sum = 0, sum2 = 0, sum4 = 0;
  int within_one_sigma = 0;
  for (int i = 0; i < n; ++i) {
    const double v = sensors.read(q, 0.0).gauges(0);
    sum += v;
    sum2 += v * v;
    sum4 += v * v * v * v;
    within_one_sigma += std::abs(v) <= 0.01;
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.0, 4 * 0.01 / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(var), 0.01, 0.01 * 0.02);
  EXPECT_NEAR(sum4 / n / (var * var), 3.0, 0.1);  // normal kurtosis
  EXPECT_NEAR(static_cast<double>(within_one_sigma) / n, 0.682689, 0.01);
}

TEST(Sensors, SameSeedGivesSameReadingsAndOtherSeedsDiffer) {
  FlexibleLinkModel link(preset("ist"), 1);
  SensorOptions o;
  o.seed = 42;
  SensorSuite a(link, o), b(link, o);
  o.seed = 43;
  SensorSuite c(link, o);
  Eigen::VectorXd q(3);
  q << 0.1, 0.01, 0.03;
  bool any_diff = false;
  for (int i = 0; i < 100; ++i) {
    const SensorReading ra = a.read(q, i * 1e-3), rb = b.read(q, i * 1e-3),
                        rc = c.read(q, i * 1e-3);
    EXPECT_EQ(ra.gauges, rb.gauges);
    any_diff = any_diff || ra.gauges != rc.gauges;
  }
  EXPECT_TRUE(any_diff);
  a.reseed(42);
  SensorSuite fresh(link, {2000, 4, {}, 42});
  EXPECT_EQ(a.read(q, 0).gauges, fresh.read(q, 0).gauges);
}

// The Box-Muller transform on std::mt19937_64 (whose output the standard fixes: the 10000th
// draw of a default-seeded engine is 9981545732273789042) gives the same numbers everywhere.
TEST(Sensors, NoiseSequenceIsPinnedByTheStandardEngine) {
  std::mt19937_64 e;
  e.discard(9999);
  EXPECT_EQ(e(), 9981545732273789042ULL);
  GaussianNoise g(5489);
  std::mt19937_64 ref(5489);
  const double u1 = 1.0 - static_cast<double>(ref() >> 11) / 9007199254740992.0;
  const double u2 = static_cast<double>(ref() >> 11) / 9007199254740992.0;
  EXPECT_DOUBLE_EQ(g.next(), std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2));
  EXPECT_DOUBLE_EQ(g.next(), std::sqrt(-2 * std::log(u1)) * std::sin(2 * M_PI * u2));
}

TEST(Sensors, RejectsGaugesOffTheBeamAndBadEncoderSettings) {
  FlexibleLinkModel link(preset("ist"), 1);
  SensorOptions o;
  o.gauges = {{0.7, 1.0, 0.0, 0.0}};
  EXPECT_THROW(SensorSuite(link, o), std::invalid_argument);
  SensorOptions e;
  e.encoder_pulses_per_rev = 0;
  EXPECT_THROW(SensorSuite(link, e), std::invalid_argument);
}

}  // namespace
}  // namespace flexid::model
