// The one joint PD loop (model/joint_loop.hpp) against closed forms: the filtered difference of
// a ramp, the plain difference at 0 Hz, the time-constant form of the same filter, the torque
// law of seed eq. (3.22).
#include "flexid/model/joint_loop.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace flexid::model {
namespace {

TEST(JointPdLoop, VelocityOfARampApproachesItsSlopeAsOneMinusThePolePower) {
  // theta_k = s k Ts: every difference is s, so v_k = a v_{k-1} + (1 - a) s, v_0 = 0, whose
  // solution is v_k = s (1 - a^k).
  const double ts = 1e-3, slope = 0.7, hz = 200.0;
  const JointPdLoop loop({600.0, 8.0, hz}, ts);
  const double a = std::exp(-2.0 * std::numbers::pi * hz * ts);
  EXPECT_DOUBLE_EQ(loop.filter_pole(), a);
  JointPdState s;
  loop.reset(s, 0.0);
  for (int k = 0; k <= 50; ++k) {
    loop.update(s, slope * k * ts, 0.0);
    EXPECT_NEAR(s.velocity_rad_s, slope * (1.0 - std::pow(a, k)), 1e-12) << "sample " << k;
  }
}

TEST(JointPdLoop, ZeroHertzIsThePlainBackwardDifference) {
  const double ts = 2e-3;
  const JointPdLoop loop({1.0, 1.0, 0.0}, ts);
  EXPECT_EQ(loop.filter_pole(), 0.0);
  JointPdState s;
  loop.reset(s, 0.1);
  loop.update(s, 0.1, 0.0);
  EXPECT_EQ(s.velocity_rad_s, 0.0);  // the first sample after reset: no motion yet
  loop.update(s, 0.1 + 3e-4, 0.0);
  EXPECT_NEAR(s.velocity_rad_s, 3e-4 / ts, 1e-12);
  loop.update(s, 0.1 + 2e-4, 0.0);
  EXPECT_NEAR(s.velocity_rad_s, -1e-4 / ts, 1e-12);
}

TEST(JointPdLoop, TorqueIsKpTimesTheErrorPlusKvTimesTheRateError) {
  // tau = kp (theta_r - theta) + kv (theta_r' - v) (seed eq. 3.22 with rate feedforward).
  const double ts = 1e-3, kp = 45.0, kv = 1.5;
  const JointPdLoop loop({kp, kv, 0.0}, ts);
  JointPdState s;
  loop.reset(s, 0.0);
  const double tau = loop.update(s, 1e-3, 0.2, 0.5);  // v = 1e-3 / 1e-3 = 1 rad/s
  EXPECT_NEAR(tau, kp * (0.2 - 1e-3) + kv * (0.5 - 1.0), 1e-12);
  EXPECT_NEAR(loop.update(s, 1e-3, 0.0), kp * (0.0 - 1e-3) - kv * 0.0, 1e-12);
}

TEST(JointPdLoop, TheTimeConstantFormIsTheSameFilter) {
  // v += Ts / (tau + Ts) (diff - v) has the pole tau / (tau + Ts).
  const double ts = 1e-3;
  for (const double tau : {1e-4, 2e-3, 0.05, 10.0}) {
    const double hz = velocity_filter_hz_for_time_constant(tau, ts);
    EXPECT_NEAR(velocity_filter_pole(hz, ts), tau / (tau + ts), 1e-15) << "tau " << tau;
    EXPECT_NEAR(velocity_filter_time_constant_s(hz, ts), tau, 1e-12 * std::max(1.0, tau));
  }
  // The rig's 2 ms at 1 kHz: a = 2/3, f = ln(1.5) / (2 pi 1e-3) = 64.53 Hz.
  EXPECT_NEAR(velocity_filter_hz_for_time_constant(2e-3, 1e-3),
              std::log(1.5) / (2e-3 * std::numbers::pi), 1e-9);
  EXPECT_EQ(velocity_filter_hz_for_time_constant(0.0, ts), 0.0);
  EXPECT_EQ(velocity_filter_time_constant_s(0.0, ts), 0.0);
}

TEST(JointPdLoop, BadGainsAndPeriodsAreRefusedNamingThem) {
  const auto message = [](const JointPdGains& g, double ts) {
    try {
      JointPdLoop loop(g, ts);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message({-1.0, 1.0, 0.0}, 1e-3).find("kp must be"), std::string::npos);
  EXPECT_NE(message({1.0, NAN, 0.0}, 1e-3).find("kv must be"), std::string::npos);
  EXPECT_NE(message({1.0, 1.0, -5.0}, 1e-3).find("velocity_filter_hz"), std::string::npos);
  EXPECT_NE(message({1.0, 1.0, 0.0}, 0.0).find("sample period"), std::string::npos);
  EXPECT_THROW(velocity_filter_hz_for_time_constant(-1e-3, 1e-3), std::invalid_argument);
}

}  // namespace
}  // namespace flexid::model
