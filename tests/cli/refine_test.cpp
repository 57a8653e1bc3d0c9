// End-to-end: flexid refine on the shipped IST logs writes parameters that flexid model and
// flexid simulate read back; bad input is a usage error.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "cli_runner.hpp"
#include "flexid/datasets/params_io.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::TempDir;

TEST(RefineCommand, RefinesShippedStepAndPrbsLogsAndWritesParametersModelReadsBack) {
  TempDir dir;
  const std::string out = (dir.path() / "refined.yaml").string();
  const auto r = run_flexid(
      "refine datasets/ist-step-identification.csv datasets/ist-prbs.csv --preset ist-rig "
      "--free EI,rhoA,hub_inertia --out " + out);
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
  const auto s = run_flexid("simulate --params " + out + " --input step:amplitude=0.01 --duration 0.05 --quiet --out " +
                            (dir.path() / "sim.csv").string());
  EXPECT_EQ(s.exit_code, 0) << s.output;
  // No overwrite without --force.
  const auto again = run_flexid("refine datasets/ist-prbs.csv --free EI --quiet --out " + out);
  EXPECT_EQ(again.exit_code, 2) << again.output;
  EXPECT_NE(again.output.find("--force"), std::string::npos);
}

TEST(RefineCommand, UnknownParameterNameIsAUsageErrorNamingTheKnownOnes) {
  const auto r = run_flexid("refine datasets/ist-prbs.csv --free EI,stiffness --quiet");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown parameter 'stiffness'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("coulomb_friction"), std::string::npos) << r.output;
}

}  // namespace
