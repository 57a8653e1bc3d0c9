// End-to-end: flexid refine on the shipped IST logs writes parameters that flexid model and
// flexid simulate read back; bad input is a usage error.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <string>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/model/params.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::TempDir;

TEST(RefineCommand, RefinesShippedStepAndPrbsLogsAndWritesParametersModelReadsBack) {
  TempDir dir;
  const std::string out = (dir.path() / "refined.yaml").string();
  const auto r = run_flexid(
      "refine datasets/ist-step-identification.csv datasets/ist-prbs.csv --preset ist-rig "
      "--free EI,rhoA,hub_inertia --out " +
      out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("iteration"), std::string::npos) << r.output;  // progress
  EXPECT_NE(r.output.find("hub_inertia"), std::string::npos);
  EXPECT_NE(r.output.find("fit per channel"), std::string::npos);
  const auto p = flexid::datasets::load_params(out);
  // The logs were simulated with ist-rig: the refined values stay at its parameters.
  EXPECT_NEAR(p.youngs_modulus_pa / 209e9, 1.0, 5e-3);
  EXPECT_NEAR(p.hub_inertia_kg_m2 / 1.32e-3, 1.0, 5e-3);
  const auto m = run_flexid("model --params " + out);
  EXPECT_EQ(m.exit_code, 0) << m.output;
  const auto s = run_flexid("simulate --params " + out +
                            " --input step:amplitude=0.01 --duration 0.05 --quiet --out " +
                            (dir.path() / "sim.csv").string());
  EXPECT_EQ(s.exit_code, 0) << s.output;
  // No overwrite without --force.
  const auto again = run_flexid("refine datasets/ist-prbs.csv --free EI --quiet --out " + out);
  EXPECT_EQ(again.exit_code, 2) << again.output;
  EXPECT_NE(again.output.find("--force"), std::string::npos);
}

// A joint-PD experiment run by the rig loop records its loop (kp, kv and the velocity filter) as
// typed gains, the logged command is that loop's on the logged angle and reference (the filter
// written out independently), and refine accepts the log and moves a hub inertia 25 % off to the
// simulated rig's. (Before the loop had one owner the rig recorded no gains and refine refused
// the log.) Torque and rate limits are opened so the loop stays linear; what is left of the
// error is refine's mean-corrected encoder inside the loop against the rig's quantized one.
TEST(RefineCommand, RefinesAJointPdLogFromRigExciteWithTheLoopItRecorded) {
  TempDir dir;
  const std::string log = (dir.path() / "joint.csv").string();
  const auto run = run_flexid(
      "rig excite --backend sim:fast --no-realtime --preset ist-rig --rate-limit 1e6 "
      "--torque-limit 10 --input joint-prbs:amplitude=0.01,bits=9,hold=0.05,kp=20,kv=0.5 "
      "--duration 2 --out " +
      log);
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const auto meta = flexid::datasets::read_log_metadata((dir.path() / "joint.yaml").string());
  EXPECT_EQ(meta.controller.type, "joint-pd");
  ASSERT_EQ(meta.controller.gains.count("kp"), 1u);
  EXPECT_EQ(meta.controller.gains.at("kp"), 20.0);
  EXPECT_EQ(meta.controller.gains.at("kv"), 0.5);
  // The rig's 2 ms rate filter at 1 kHz: pole 2/3, ln(1.5) / (2 pi 1 ms) = 64.53 Hz.
  const double hz = meta.controller.gains.at("velocity_filter_hz");
  EXPECT_NEAR(hz, std::log(1.5) / (2e-3 * M_PI), 1e-9);

  // The logged command is tau = kp (ref - theta) - kv v with the rig's filter written out here,
  // not through model::JointPdLoop: v += Ts / (tau_f + Ts) (diff - v), tau_f = 2 ms, Ts = 1 ms.
  const flexid::datasets::Dataset d = flexid::datasets::read_log(log);
  const Eigen::VectorXd theta = d.column("joint_angle_rad"), ref = d.column("joint_ref_rad"),
                        cmd = d.column("torque_cmd_Nm");
  const double ts = 1e-3, alpha = ts / (2e-3 + ts);
  ASSERT_NEAR(d.sample_period_s(), ts, 1e-15);
  double v = 0.0, worst = 0.0;
  const int pd_rows = d.samples() - 60;  // before the ramp to zero at the end of the run
  for (int k = 0; k < pd_rows; ++k) {
    if (k > 0) v += alpha * ((theta(k) - theta(k - 1)) / ts - v);
    worst = std::max(worst, std::abs(20.0 * (ref(k) - theta(k)) - 0.5 * v - cmd(k)));
  }
  EXPECT_LT(worst, 1e-12) << "the logged command is not the recorded loop's";

  flexid::model::PhysicalParams start = flexid::model::preset("ist-rig");
  const double true_hub = start.hub_inertia_kg_m2;
  start.hub_inertia_kg_m2 *= 1.25;
  const std::string start_file = (dir.path() / "start.yaml").string();
  flexid::datasets::save_params(start_file, start);
  const std::string out = (dir.path() / "refined.yaml").string();
  const auto r = run_flexid("refine " + log + " --params " + start_file +
                            " --free hub_inertia --quiet --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NEAR(flexid::datasets::load_params(out).hub_inertia_kg_m2 / true_hub, 1.0, 0.02)
      << r.output;
}

TEST(RefineCommand, UnknownParameterNameIsAUsageErrorNamingTheKnownOnes) {
  const auto r = run_flexid("refine datasets/ist-prbs.csv --free EI,stiffness --quiet");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown parameter 'stiffness'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("coulomb_friction"), std::string::npos) << r.output;
}

}  // namespace
