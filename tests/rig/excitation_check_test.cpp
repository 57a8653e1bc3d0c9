// rig::check_excitation: the linear prediction against the nonlinear simulated experiment (an
// independent integration of the same physics) in its linear range, and the limits it names.
#include "flexid/rig/excitation_check.hpp"

#include <gtest/gtest.h>

#include "flexid/datasets/experiment.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::rig {
namespace {

// ist-rig without its Coulomb and static friction (the linear model has neither), viscous kept.
model::PhysicalParams smooth_rig() {
  model::PhysicalParams p = model::preset("ist-rig");
  p.joint_coulomb_friction_n_m = 0.0;
  p.joint_static_friction_n_m = 0.0;
  return p;
}

datasets::ExperimentSummary simulate(const std::string& input, double duration_s,
                                     double velocity_filter_hz = 0.0) {
  flexid::test::TempDir dir;
  datasets::ExperimentOptions o;
  o.preset.clear();
  o.params = smooth_rig();
  o.input = input;
  o.duration_s = duration_s;
  o.elements = 2;
  o.velocity_filter_hz = velocity_filter_hz;
  return datasets::run_experiment(o, dir.file("x.csv"));
}

TEST(CheckExcitation, PredictsTheSimulatedPeakDeflectionOfAnOpenLoopMultisine) {
  const std::string input =
      "multisine:amplitude=0.02,f0=0.5,f1=40,count=80,spacing=linear,phases=crest";
  ExcitationCheckOptions o;
  o.duration_s = 4.0;
  const ExcitationCheck c =
      check_excitation(datasets::Excitation::parse(input), smooth_rig(), SafetyLimits{}, o);
  const datasets::ExperimentSummary s = simulate(input, 4.0);
  ASSERT_GT(s.max_abs_tip_deflection_m, 1e-4);
  EXPECT_NEAR(c.predicted_peak_tip_deflection_m / s.max_abs_tip_deflection_m, 1.0, 0.05);
  EXPECT_NEAR(c.predicted_peak_torque_n_m, 0.02, 0.02 * 0.005);
  EXPECT_TRUE(c.violations.empty());
  EXPECT_NEAR(c.simulated_s, 4.0, 1e-9);
}

TEST(CheckExcitation, PredictsThePdTorqueAndDeflectionOfAJointReference) {
  const std::string input = "joint-square:amplitude=0.02,period=2,kp=45,kv=1";
  ExcitationCheckOptions o;
  o.duration_s = 3.0;
  const ExcitationCheck c =
      check_excitation(datasets::Excitation::parse(input), smooth_rig(), SafetyLimits{}, o);
  const datasets::ExperimentSummary s = simulate(input, 3.0, 200.0);
  EXPECT_TRUE(c.joint_reference);
  // 0.9 N m at the steps, below the simulated rig's 2 N m saturation. The experiment's PD has
  // the rig's 200 Hz velocity filter (an unfiltered difference of the 8000-count encoder puts
  // kv x 0.79 rad/s of noise per count on the torque), which the check leaves out: 10 %.
  EXPECT_NEAR(c.predicted_peak_torque_n_m / s.max_abs_torque_n_m, 1.0, 0.1);
  EXPECT_NEAR(c.predicted_peak_tip_deflection_m / s.max_abs_tip_deflection_m, 1.0, 0.1);
}

TEST(CheckExcitation, NamesTheTorqueAndDeflectionLimitsItBreaks) {
  SafetyLimits limits;
  limits.torque_limit_n_m = 0.5;
  limits.tip_deflection_limit_m = 1e-4;
  const ExcitationCheck c = check_excitation(
      datasets::Excitation::parse("sine:amplitude=0.6,frequency=7"), smooth_rig(), limits);
  ASSERT_EQ(c.violations.size(), 2u);
  EXPECT_NE(c.violations[0].find("peak torque 0.6 N m exceeds the torque limit 0.5 N m"),
            std::string::npos)
      << c.violations[0];
  EXPECT_NE(c.violations[1].find("beyond the limit 0.0001 m"), std::string::npos)
      << c.violations[1];
  EXPECT_THROW(check_excitation(datasets::Excitation::parse("zero"), smooth_rig(), limits,
                                {.sample_period_s = 0.0}),
               std::invalid_argument);
}

}  // namespace
}  // namespace flexid::rig
