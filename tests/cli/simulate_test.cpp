// End-to-end: flexid simulate writes a readable log, is reproducible, and never loses a file.
#include <gtest/gtest.h>

#include <fstream>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::slurp;
using flexid::test::TempDir;

TEST(SimulateCommand, WritesALogWithTruthTipAndSidecarThatTheReaderAccepts) {
  TempDir dir;
  const std::string out = dir.file("step.csv");
  const auto r = run_flexid(
      "simulate --preset ist-rig --input step:amplitude=-0.05,start=0.1 "
      "--duration 0.5 --ts 0.0005 --seed 3 --out " +
      out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto log = flexid::datasets::load_log(out);
  EXPECT_EQ(log.data.samples(), 1001);
  EXPECT_EQ(log.data.sample_period_s(), 0.0005);
  EXPECT_TRUE(log.data.has("tip_m"));
  EXPECT_TRUE(log.data.has("gauge3_per_m"));
  EXPECT_EQ(log.metadata.seed, "3");
  EXPECT_EQ(log.metadata.input, "step:amplitude=-0.05,start=0.1,offset=0");
  EXPECT_LT(log.data.column("tip_m")(1000), 0.0);  // negative torque turns the arm negative
}

TEST(SimulateCommand, SameSeedGivesTheSameLogAndAnotherSeedDifferentNoise) {
  TempDir dir;
  const std::string args =
      "simulate --input prbs:amplitude=0.02,hold=0.005 --duration 0.2 --quiet ";
  ASSERT_EQ(run_flexid(args + "--seed 9 --out " + dir.file("a.csv")).exit_code, 0);
  ASSERT_EQ(run_flexid(args + "--seed 9 --out " + dir.file("b.csv")).exit_code, 0);
  ASSERT_EQ(run_flexid(args + "--seed 10 --out " + dir.file("c.csv")).exit_code, 0);
  EXPECT_EQ(slurp(dir.file("a.csv")), slurp(dir.file("b.csv")));
  EXPECT_NE(slurp(dir.file("a.csv")), slurp(dir.file("c.csv")));
}

TEST(SimulateCommand, BothIntegratorsAgreeAndTheSidecarRecordsWhichOneRan) {
  // Default exponential, --integrator cvodes on request: the same 4-element PRBS run to a
  // fraction of an encoder count and within 1e-7 m of tip; the sidecar says which made the log.
  TempDir dir;
  const std::string args =
      "simulate --input prbs:amplitude=0.02,hold=0.02 --duration 0.5 --elements 4 --quiet ";
  ASSERT_EQ(run_flexid(args + "--out " + dir.file("e.csv")).exit_code, 0);
  ASSERT_EQ(run_flexid(args + "--integrator cvodes --out " + dir.file("c.csv")).exit_code, 0);
  const auto e = flexid::datasets::load_log(dir.file("e.csv"));
  const auto c = flexid::datasets::load_log(dir.file("c.csv"));
  EXPECT_EQ(e.metadata.extra.at("simulator_integrator"), "exponential");
  EXPECT_EQ(c.metadata.extra.at("simulator_integrator"), "cvodes");
  const Eigen::VectorXd te = e.data.column("tip_m"), tc = c.data.column("tip_m");
  ASSERT_EQ(te.size(), tc.size());
  EXPECT_LE((te - tc).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_GT(tc.cwiseAbs().maxCoeff(), 1e-3);  // the arm moved
  const auto bad = run_flexid(args + "--integrator rk4 --out " + dir.file("b.csv"));
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("--integrator"), std::string::npos) << bad.output;
  EXPECT_NE(bad.output.find("exponential"), std::string::npos) << bad.output;
}

TEST(SimulateCommand, RefusesToOverwriteWithoutForce) {
  TempDir dir;
  const std::string out = dir.file("keep.csv");
  { std::ofstream(out) << "precious\n"; }
  const auto r = run_flexid("simulate --input zero --duration 0.01 --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("refusing to overwrite"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(out), "precious\n");
  EXPECT_EQ(
      run_flexid("simulate --input zero --duration 0.01 --force --quiet --out " + out).exit_code,
      0);
}

TEST(SimulateCommand, BadInputSpecNamesTheParameter) {
  TempDir dir;
  const auto r =
      run_flexid("simulate --input step:amplitud=1 --duration 0.1 --out " + dir.file("x.csv"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("unknown parameter 'amplitud'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("did you mean 'amplitude'"), std::string::npos) << r.output;
}

TEST(SimulateCommand, SeedSizedTorqueStepStopsWithAValidityMessage) {
  // Seed sec. 4.3 used -2 N m on a rig with large joint friction; on the simulated arm it bends
  // the beam beyond the model's validity, which must be an error, not a log of nonsense.
  TempDir dir;
  const auto r = run_flexid("simulate --input step:amplitude=-2 --duration 1.4 --ts 0.0005 --out " +
                            dir.file("big.csv"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("validity"), std::string::npos) << r.output;
}

TEST(SimulateCommand, JointReferenceRunsUnderThePdLoopAndLogsTheReference) {
  TempDir dir;
  const std::string out = dir.file("pd.csv");
  const auto r = run_flexid(
      "simulate --input joint-step:amplitude=0.02,kp=45,kv=1 --duration 1 "
      "--quiet --out " +
      out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto d = flexid::datasets::read_log(out);
  const Eigen::VectorXd theta = d.column("joint_angle_rad");
  EXPECT_EQ(d.column("joint_ref_rad")(0), 0.02);
  // Settled on the reference within a few encoder counts (2 pi / 8000 rad each).
  EXPECT_NEAR(theta.tail(200).mean(), 0.02, 3 * 7.854e-4);
}

}  // namespace
