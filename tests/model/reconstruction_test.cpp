#include "flexid/model/reconstruction.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "flexid/model/simulator.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::model {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

std::vector<GaugeCalibration> ist_gauges(double noise) {
  return {{0.045, 1.3, 0.02, noise}, {0.18, 0.9, -0.01, noise}, {0.32, 1.1, 0.0, noise}};
}

TEST(Reconstruction, NoiselessGaugesRecoverElasticCoordinatesExactly) {
  FlexibleLinkModel link(preset("ist"), 1);
  SensorOptions o;
  o.gauges = ist_gauges(0.0);
  SensorSuite sensors(link, o);
  CoordinateReconstructor rec(link, o.gauges);
  VectorXd q(3);
  q << 0.7, 0.012, 0.035;
  const SensorReading r = sensors.read(q, 0.0);
  const VectorXd qh = rec.reconstruct(r.encoder_angle_rad, r.gauges);
  EXPECT_NEAR(qh(0), q(0), sensors.encoder_resolution_rad());
  EXPECT_TRUE(test::matrices_near(qh.tail(2), q.tail(2), 1e-10, 1e-14));
}

TEST(Reconstruction, TwoGaugesSufficeForOneElement) {
  FlexibleLinkModel link(preset("ist"), 1);
  auto g = ist_gauges(0.0);
  g.pop_back();
  CoordinateReconstructor rec(link, g);
  VectorXd q(3);
  q << 0.0, -0.02, -0.05;
  VectorXd readings(2);
  for (int i = 0; i < 2; ++i) {
    readings(i) = g[i].gain_per_inv_m * link.curvature_row(g[i].position_m).dot(q) + g[i].offset;
  }
  EXPECT_TRUE(test::matrices_near(rec.reconstruct(0.0, readings).tail(2), q.tail(2), 1e-10, 1e-14));
}

TEST(Reconstruction, RejectsTooFewGaugesForTheElasticCoordinates) {
  FlexibleLinkModel link(preset("ist"), 2);  // 4 elastic coordinates, 3 gauges
  try {
    CoordinateReconstructor rec(link, ist_gauges(1e-3));
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("need at least 4"), std::string::npos) << e.what();
  }
}

// With gauge noise sigma the estimate's error has covariance (H^T W H)^-1: the empirical
// covariance over many readings matches it and the error is within the noise level.
TEST(Reconstruction, NoisyGaugesRecoverElasticCoordinatesWithinTheNoiseLevel) {
  FlexibleLinkModel link(preset("ist"), 1);
  SensorOptions o;
  o.gauges = ist_gauges(2e-3);
  o.seed = 7;
  SensorSuite sensors(link, o);
  CoordinateReconstructor rec(link, o.gauges);
  VectorXd q(3);
  q << 0.2, 0.01, 0.03;
  const int n = 20000;
  MatrixXd cov = MatrixXd::Zero(2, 2);
  VectorXd mean = VectorXd::Zero(2);
  SensorReading r;
  VectorXd qh(3);
  for (int i = 0; i < n; ++i) {
    sensors.read(q, 0.0, r);
    rec.reconstruct(r.encoder_angle_rad, r.gauges, qh);
    const VectorXd e = qh.tail(2) - q.tail(2);
    mean += e / n;
    cov += e * e.transpose() / n;
  }
  const MatrixXd& predicted = rec.elastic_covariance();
  EXPECT_TRUE(test::matrices_near(cov, predicted, 0.05, 0.05 * predicted.cwiseAbs().maxCoeff()));
  EXPECT_LT(std::abs(mean(0)), 4 * std::sqrt(predicted(0, 0) / n));
  // Within the noise level: a 2e-3 1/m curvature noise is a tip-deflection error of
  // ~sqrt(cov) ~ 1e-4 m, 1 % of the 1 cm deflection.
  EXPECT_LT(std::sqrt(predicted(0, 0)), 0.02 * q(1));
}

TEST(SavitzkyGolay, OfflineDerivativesAreExactForCubics) {
  const double ts = 1e-3;
  const int n = 200;
  MatrixXd x(n, 1);
  for (int i = 0; i < n; ++i) {
    const double t = i * ts;
    x(i, 0) = 1.0 - 2.0 * t + 30.0 * t * t - 50.0 * t * t * t;
  }
  const Derivatives d = savitzky_golay(x, ts, {10, 3});
  for (int i = 0; i < n; ++i) {  // including the end windows
    const double t = i * ts;
    EXPECT_NEAR(d.value(i, 0), x(i, 0), 1e-10);
    EXPECT_NEAR(d.first(i, 0), -2.0 + 60.0 * t - 150.0 * t * t, 1e-7);
    EXPECT_NEAR(d.second(i, 0), 60.0 - 300.0 * t, 1e-4);
  }
}

TEST(SavitzkyGolay, CausalVariantIsExactForCubicsAtTheNewestSample) {
  const double ts = 1e-3;
  CausalSavitzkyGolay sg(2, ts, {8, 3});
  for (int i = 0; i < 100; ++i) {
    const double t = i * ts;
    VectorXd x(2);
    x << t * t * t, 3.0 - t;
    sg.push(x);
    if (!sg.ready()) continue;
    EXPECT_NEAR(sg.value()(0), t * t * t, 1e-10);
    EXPECT_NEAR(sg.first()(0), 3 * t * t, 1e-7);
    EXPECT_NEAR(sg.second()(0), 6 * t, 1e-4);
    EXPECT_NEAR(sg.first()(1), -1.0, 1e-8);
  }
  EXPECT_TRUE(sg.ready());
}

// End to end: simulate the rig, read noisy sensors, reconstruct q, q', q'' offline and compare
// with the simulator's true state and acceleration. The window must pass the second bending
// mode (233 rad/s = 37 Hz): order 4 over 21 samples has its -3 dB point near 120 Hz at 1 kHz.
TEST(Reconstruction, RecoversSimulatedTrajectoryAndDerivativesFromSensors) {
  PhysicalParams p = preset("ist-rig");
  Simulator sim(p);
  SensorOptions o;
  o.gauges = ist_gauges(1e-3);
  o.seed = 3;
  SensorSuite sensors(sim.link(), o);
  CoordinateReconstructor rec(sim.link(), o.gauges);
  const int n = 1500;
  VectorXd angle(n);
  MatrixXd gauges(n, 3), q_true(n, 3), qd_true(n, 3), qdd_true(n, 3);
  SensorReading r;
  for (int i = 0; i < n; ++i) {
    sim.step(0.04 * std::sin(2 * M_PI * 1.5 * i * 1e-3) + 0.02);
    sensors.read(sim.state().q, sim.time_s(), r);
    angle(i) = r.encoder_angle_rad;
    gauges.row(i) = r.gauges.transpose();
    q_true.row(i) = sim.state().q.transpose();
    qd_true.row(i) = sim.state().qdot.transpose();
    qdd_true.row(i) = sim.acceleration().transpose();
  }
  const SavitzkyGolayOptions sg{12, 4};
  const ReconstructedTrajectory tr = reconstruct_trajectory(rec, angle, gauges, 1e-3, sg);
  // The same filter on the true coordinates separates the filter's bias from the noise.
  const Derivatives clean = savitzky_golay(q_true, 1e-3, sg);
  auto rms = [](const MatrixXd& a) { return std::sqrt(a.squaredNorm() / a.size()); };
  const auto mid = [&](const MatrixXd& m, int c) { return m.col(c).segment(100, n - 200); };
  // Noise std per coordinate: encoder quantization res/sqrt(12); gauges via the covariance.
  VectorXd sigma(3);
  sigma(0) = sensors.encoder_resolution_rad() / std::sqrt(12.0);
  sigma(1) = std::sqrt(rec.elastic_covariance()(0, 0));
  sigma(2) = std::sqrt(rec.elastic_covariance()(1, 1));
  const double g1 =
      savitzky_golay_weights(sg.half_window, sg.polynomial_order, 1, sg.half_window).norm() / 1e-3;
  const double g2 =
      savitzky_golay_weights(sg.half_window, sg.polynomial_order, 2, sg.half_window).norm() / 1e-6;
  for (int c = 0; c < 3; ++c) {
    // Filter bias on the noiseless signal is small...
    EXPECT_LT(rms(mid(clean.first, c) - mid(qd_true, c)), 0.02 * rms(mid(qd_true, c))) << c;
    EXPECT_LT(rms(mid(clean.second, c) - mid(qdd_true, c)), 0.1 * rms(mid(qdd_true, c))) << c;
    // ...and the rest is the sensor noise propagated through the filter weights.
    // (The encoder reads the last edge passed: its error is uniform on [0, res), rms res/sqrt 3
    // including the half-count bias, which the derivatives do not see.)
    const double value_sigma =
        c == 0 ? sensors.encoder_resolution_rad() / std::sqrt(3.0) : sigma(c);
    EXPECT_LT(rms(mid(tr.q, c) - mid(q_true, c)), 1.2 * value_sigma) << c;
    EXPECT_LT(rms(mid(tr.qdot, c) - mid(clean.first, c)), 1.5 * sigma(c) * g1) << c;
    EXPECT_LT(rms(mid(tr.qddot, c) - mid(clean.second, c)), 1.5 * sigma(c) * g2) << c;
  }
}

}  // namespace
}  // namespace flexid::model
