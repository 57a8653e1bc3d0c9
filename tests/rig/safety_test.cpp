// The rig's safety supervisor against what its limits mean: clamp and slew of the torque, soft
// joint limits, the tip deflection reconstructed from the gauges (against the beam model's own
// deflection of a known elastic state), latched trips and the ramp to zero.
#include "flexid/rig/safety.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "flexid/model/flexible_link.hpp"

namespace flexid::rig {
namespace {

constexpr double kTs = 1e-3;

SensorSample at_rest(double t = 0.0) {
  SensorSample s;
  s.time_s = t;
  return s;
}

SafetySupervisor supervisor(const SafetyLimits& l = {}) {
  return SafetySupervisor(l, tip_deflection_weights(model::preset("ist-rig")), kTs);
}

TEST(SafetySupervisor, TorqueIsSlewedAtTheRateLimitThenClampedAtTheTorqueLimit) {
  SafetyLimits l;
  l.torque_limit_n_m = 2.0;
  l.torque_rate_limit_n_m_per_s = 400.0;  // 0.4 N m per 1 ms tick
  SafetySupervisor s = supervisor(l);
  const double expected[] = {0.4, 0.8, 1.2, 1.6, 2.0, 2.0, 2.0};
  for (double e : expected) EXPECT_NEAR(s.filter_torque(5.0, at_rest()), e, 1e-12);
  EXPECT_EQ(s.rate_limited_ticks(), 4u);  // the fifth step (1.6 -> 2) is exactly the limit
  EXPECT_EQ(s.clamped_ticks(), 7u);
  // Down again, also slewed: 2 -> -2 takes 10 ticks.
  for (int k = 0; k < 9; ++k) s.filter_torque(-5.0, at_rest());
  EXPECT_NEAR(s.last_torque_n_m(), 2.0 - 9 * 0.4, 1e-12);
  EXPECT_NEAR(s.filter_torque(-5.0, at_rest()), -2.0, 1e-12);
  EXPECT_EQ(s.tripped(), Trip::kNone);
}

TEST(SafetySupervisor, JointSoftLimitTripsLatchesAndRampsTheTorqueToZero) {
  SafetyLimits l;
  l.stop_ramp_s = 0.05;  // 50 ticks
  SafetySupervisor s = supervisor(l);
  for (int k = 0; k < 10; ++k) s.filter_torque(1.0, at_rest());
  ASSERT_NEAR(s.last_torque_n_m(), 1.0, 1e-12);
  SensorSample out = at_rest(0.5);
  out.joint_angle_rad = l.joint_max_rad + 0.01;
  const double first = s.filter_torque(1.0, out);
  EXPECT_EQ(s.tripped(), Trip::kJointLimit);
  EXPECT_NE(std::string(s.message()).find("joint angle 1.8100 rad outside"), std::string::npos)
      << s.message();
  EXPECT_NEAR(first, 1.0 - 1.0 / 50, 1e-12);  // linear ramp over stop_ramp_s
  int ticks = 1;
  while (!s.stopped() && ticks < 1000) {
    const double tau = s.filter_torque(1.0, at_rest());  // back in range: still latched
    EXPECT_GE(tau, 0.0);
    ++ticks;
  }
  EXPECT_EQ(ticks, 50);
  EXPECT_EQ(s.filter_torque(1.0, at_rest()), 0.0);
  EXPECT_EQ(s.tripped(), Trip::kJointLimit);
  s.clear();
  EXPECT_EQ(s.tripped(), Trip::kNone);
  EXPECT_NEAR(s.filter_torque(0.1, at_rest()), 0.1, 1e-12);
}

TEST(SafetySupervisor, TipDeflectionFromTheGaugesEqualsTheBeamModelsAndTripsAboveTheLimit) {
  const model::PhysicalParams p = model::preset("ist-rig");
  const model::FlexibleLinkModel link(p, 1);
  // A known elastic state (tip deflection v, tip slope v'): the gauges read the model's
  // curvature there, and the supervisor must recover the model's deflection at L exactly.
  Eigen::Vector3d q(0.0, 0.03, 0.09);
  SensorSample g = at_rest(1.0);
  for (int i = 0; i < 3; ++i)
    g.curvature_per_m[i] = link.curvature_row(p.gauge_positions_m[i]).dot(q);
  const double truth = link.deflection_row(p.beam_length_m).dot(q);
  SafetyLimits l;
  l.tip_deflection_limit_m = 0.045;
  SafetySupervisor s = supervisor(l);
  s.filter_torque(0.0, g);
  EXPECT_NEAR(s.estimated_tip_deflection_m(), truth, 1e-12 * std::abs(truth) + 1e-15);
  EXPECT_EQ(s.tripped(), Trip::kNone) << truth;
  for (auto& c : g.curvature_per_m) c *= 2.0;  // twice the deflection: 60 mm > 45 mm
  s.filter_torque(0.0, g);
  EXPECT_EQ(s.tripped(), Trip::kTipDeflection);
  EXPECT_NE(std::string(s.message()).find("tip deflection"), std::string::npos);
}

TEST(SafetySupervisor, NonFiniteCommandIsAControllerFaultAndATimeoutCutsTheTorqueAtOnce) {
  SafetySupervisor s = supervisor();
  for (int k = 0; k < 5; ++k) s.filter_torque(0.5, at_rest());
  s.filter_torque(NAN, at_rest());
  EXPECT_EQ(s.tripped(), Trip::kControllerFault);
  EXPECT_GT(s.last_torque_n_m(), 0.0);  // ramped, not cut: the state is known
  // The first trip wins: a later one does not replace it.
  s.trip(Trip::kSensorTimeout, "late");
  EXPECT_EQ(s.tripped(), Trip::kControllerFault);

  SafetySupervisor t = supervisor();
  for (int k = 0; k < 5; ++k) t.filter_torque(0.5, at_rest());
  t.trip(Trip::kSensorTimeout, "no sample for 2 periods");
  EXPECT_EQ(t.filter_torque(0.5, at_rest()), 0.0);  // state unknown: no ramp
  EXPECT_TRUE(t.stopped());
}

TEST(SafetySupervisor, JointReferenceIsKeptInsideTheSoftLimitsAndIsNanAfterATrip) {
  SafetyLimits l;
  l.joint_min_rad = -1.0;
  l.joint_max_rad = 1.0;
  SafetySupervisor s = supervisor(l);
  EXPECT_NEAR(s.filter_reference(0.3, at_rest()), 0.3, 1e-15);
  EXPECT_NEAR(s.filter_reference(5.0, at_rest()), 1.0 - 0.05 * 2.0, 1e-15);  // 5 % margin
  EXPECT_NEAR(s.filter_reference(-5.0, at_rest()), -1.0 + 0.05 * 2.0, 1e-15);
  s.filter_reference(INFINITY, at_rest());
  EXPECT_EQ(s.tripped(), Trip::kControllerFault);
  EXPECT_TRUE(std::isnan(s.filter_reference(0.3, at_rest())));
}

TEST(SafetySupervisor, InconsistentLimitsAreRejected) {
  const Eigen::Vector3d w = tip_deflection_weights(model::preset("ist-rig"));
  SafetyLimits l;
  l.joint_min_rad = 1.0;
  l.joint_max_rad = -1.0;
  EXPECT_THROW(SafetySupervisor(l, w, kTs), std::invalid_argument);
  SafetyLimits r;
  r.torque_rate_limit_n_m_per_s = 0.0;
  EXPECT_THROW(SafetySupervisor(r, w, kTs), std::invalid_argument);
  EXPECT_THROW(SafetySupervisor(SafetyLimits{}, w, 0.0), std::invalid_argument);
  model::PhysicalParams two = model::preset("ist-rig");
  two.gauge_positions_m.pop_back();
  EXPECT_THROW(tip_deflection_weights(two), std::invalid_argument);
}

}  // namespace
}  // namespace flexid::rig
