// End-to-end: flexid identify closed-loop on a log of the nonlinear simulated rig under the PD
// joint loop (flexid simulate --input joint-prbs:...): indirect and direct estimates agree, the
// plant it writes (torque input) feeds flexid validate and flexid design; a disagreement exits 1,
// a reference that misses the modes is warned about, and logs without the reference or the gains
// are refused naming what is missing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>

#include "cli_runner.hpp"
#include "flexid/datasets/model_file.hpp"

namespace flexid {
namespace {

using test::CommandResult;
using test::run_flexid;

const std::string kData = std::string(FLEXID_SOURCE_DIR) + "/datasets/";

// 20 s of the shipped joint-loop log's reference (PRBS, 10 ms bits, 9-bit MLS) at half its
// amplitude, so that the tip stays within the model's validity for the whole run.
std::string simulate_prbs_log(const test::TempDir& dir) {
  const std::string log = dir.file("joint-prbs.csv");
  const CommandResult s = run_flexid(
      "simulate --input joint-prbs:amplitude=0.01,bits=9,hold=0.01,kp=45,kv=1 --duration 20 "
      "--ts 0.001 --seed 6 --out " +
      log);
  EXPECT_EQ(s.exit_code, 0) << s.output;
  return log;
}

nlohmann::json json_of(const std::string& args, int* exit_code) {
  const auto r = test::run_shell(std::string(FLEXID_BINARY) + " " + args, false);
  *exit_code = r.exit_code;
  try {
    return nlohmann::json::parse(r.output);
  } catch (const std::exception&) {
    ADD_FAILURE() << args << ": not JSON: " << r.output;
    return nlohmann::json::object();
  }
}

TEST(IdentifyClosedLoopCli, TheMethodsAgreeAndThePlantValidatesAndDesigns) {
  test::TempDir dir;
  const std::string log = simulate_prbs_log(dir), plant = dir.file("plant.yaml");
  const CommandResult r = run_flexid("identify closed-loop " + log + " --out " + plant);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::printf("%s", r.output.c_str());
  EXPECT_NE(r.output.find("recorded in the log"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("verdict: agree"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("does not excite"), std::string::npos) << r.output;

  // The written plant: torque in, the outputs out, no joint loop (it is the open-loop plant).
  const datasets::ModelFile f = datasets::load_model_file(plant);
  EXPECT_EQ(f.kind, datasets::ModelKind::kStateSpace);
  EXPECT_EQ(f.method.rfind("closed-loop indirect", 0), 0u) << f.method;
  EXPECT_EQ(f.inputs, std::vector<std::string>{"torque_Nm"});
  EXPECT_EQ(f.outputs, (std::vector<std::string>{"joint_angle_rad", "tip_m"}));
  EXPECT_FALSE(f.joint_loop);
  EXPECT_EQ(f.state_space.states(), 6);  // the rigid mode and two flexible modes
  EXPECT_EQ(f.sample_period_s, 1e-3);
  EXPECT_NE(f.command.find("identify closed-loop"), std::string::npos);
  ASSERT_EQ(f.logs.size(), 1u);

  // The same run as JSON: the modes (ist-rig: 7.80 and 37.08 Hz in the linear model; the
  // nonlinear simulator's friction moves the first to 7.95 Hz in both estimates).
  int code = 0;
  const nlohmann::json j = json_of("identify closed-loop " + log + " --format json", &code);
  ASSERT_EQ(code, 0);
  const nlohmann::json& res = j["result"];
  EXPECT_TRUE(res["agree"].get<bool>());
  EXPECT_TRUE(res["excited"].get<bool>());
  EXPECT_EQ(res["gains"]["source"], "log");
  EXPECT_EQ(res["gains"]["kp_n_m_per_rad"], 45.0);
  EXPECT_EQ(res["gains"]["velocity_filter_hz"], 200.0);
  EXPECT_EQ(res["closed_loop"]["order"], 7);
  EXPECT_EQ(res["indirect"]["states"], 6);
  ASSERT_EQ(res["modes"].size(), 2u);
  const double truth[] = {7.8015, 37.0801};
  for (std::size_t i = 0; i < 2; ++i) {
    const nlohmann::json& m = res["modes"][i];
    const double fi = m["indirect_hz"].get<double>(), fd = m["direct_hz"].get<double>();
    std::printf("mode %zu: indirect %.4f Hz, direct %.4f Hz, %.3f %% apart; linear model %.4f Hz\n",
                i + 1, fi, fd, m["frequency_disagreement_percent"].get<double>(), truth[i]);
    EXPECT_LT(m["frequency_disagreement_percent"].get<double>(), 2.0);
    EXPECT_LT(std::abs(fi - truth[i]) / truth[i], 0.03);
    EXPECT_LT(std::abs(fd - truth[i]) / truth[i], 0.03);
  }

  // validate: the plant driven by the logged torque reproduces the tip (x0 estimated).
  const CommandResult v = run_flexid("validate " + plant + " " + log + " --output tip_m");
  ASSERT_EQ(v.exit_code, 0) << v.output;
  std::smatch mt;
  ASSERT_TRUE(std::regex_search(v.output, mt, std::regex("([0-9.]+)% simulation"))) << v.output;
  EXPECT_GT(std::stod(mt[1]), 80.0) << v.output;  // measured 91.4 %
  // design: a stable inversion of the torque -> tip plant.
  const std::string ctrl = dir.file("inv.yaml");
  const CommandResult d =
      run_flexid("design inversion --model " + plant + " --yf -0.2 --tf 1.5 --out " + ctrl);
  EXPECT_EQ(d.exit_code, 0) << d.output;
  EXPECT_TRUE(std::filesystem::exists(ctrl));
}

TEST(IdentifyClosedLoopCli, ADisagreementBeyondTheToleranceExitsOneAndStillWritesThePlant) {
  test::TempDir dir;
  const std::string log = simulate_prbs_log(dir), plant = dir.file("plant.yaml");
  const CommandResult r =
      run_flexid("identify closed-loop " + log + " --agreement-percent 0.0001 --out " + plant);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("verdict: DISAGREE"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("the indirect and direct estimates disagree"), std::string::npos)
      << r.output;
  EXPECT_TRUE(std::filesystem::exists(plant));
}

TEST(IdentifyClosedLoopCli, ASlowSinusoidalReferenceIsWarnedAboutAndTheBandCheckSaysWhy) {
  test::TempDir dir;
  const std::string log = dir.file("sine.csv");
  ASSERT_EQ(run_flexid("simulate --input joint-sine:amplitude=0.02,frequency=0.5,kp=45,kv=1 "
                       "--duration 20 --out " +
                       log)
                .exit_code,
            0);
  const CommandResult r = run_flexid("identify closed-loop " + log + " --order 7 --band-hz 5:45");
  std::printf("%s", r.output.c_str());
  EXPECT_EQ(r.exit_code, 1) << r.output;  // nothing the data support agrees
  EXPECT_NE(r.output.find("does not excite the band of interest 5.00..45.00 Hz"), std::string::npos)
      << r.output;
}

TEST(IdentifyClosedLoopCli, LogsWithoutTheReferenceOrTheGainsAreRefusedNamingThem) {
  test::TempDir dir;
  // An open-loop log: no joint reference.
  CommandResult r = run_flexid("identify closed-loop " + kData + "ist-prbs.csv");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("no column 'joint_ref_rad'"), std::string::npos) << r.output;
  // The shipped joint-loop log without its sidecar: no recorded gains.
  const std::string bare = dir.file("bare.csv");
  std::filesystem::copy_file(kData + "ist-joint-prbs-kp45.csv", bare);
  r = run_flexid("identify closed-loop " + bare);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("no joint-PD gains recorded"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--kp, --kv and --velocity-filter-hz"), std::string::npos) << r.output;
  r = run_flexid("identify closed-loop " + bare + " --kp 45");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--kp without --kv"), std::string::npos) << r.output;
  // Outputs without the angle the loop feeds back; options of other methods.
  const std::string log = kData + "ist-joint-prbs-kp45.csv";
  r = run_flexid("identify closed-loop " + log + " --outputs tip_m");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("expected the joint angle joint_angle_rad among the outputs"),
            std::string::npos)
      << r.output;
  r = run_flexid("identify closed-loop " + log + " --orders 6,6,4,1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--orders do not apply"), std::string::npos) << r.output;
  r = run_flexid("identify armax " + log + " --kp 45");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--kp applies to closed-loop only"), std::string::npos) << r.output;
  r = run_flexid("identify closed-loop " + log + " --direct-output gauge9_per_m");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--direct-output: 'gauge9_per_m' is not among the outputs"),
            std::string::npos)
      << r.output;
}

TEST(IdentifyClosedLoopCli, GainsGivenOnTheCommandLineStandInForALogWithoutThem) {
  test::TempDir dir;
  const std::string bare = dir.file("bare.csv");
  std::filesystem::copy_file(simulate_prbs_log(dir), bare);
  int code = 0;
  const nlohmann::json j = json_of(
      "identify closed-loop " + bare + " --kp 45 --kv 1 --velocity-filter-hz 200 --format json",
      &code);
  EXPECT_EQ(code, 0);
  EXPECT_EQ(j["result"]["gains"]["source"], "options");
  EXPECT_TRUE(j["result"]["agree"].get<bool>());
  EXPECT_LT(j["result"]["controller_mismatch_percent"].get<double>(), 1e-6);
  // The wrong filter is caught by the controller check (the loop ran at 200 Hz).
  const nlohmann::json w =
      json_of("identify closed-loop " + bare + " --kp 45 --kv 1 --format json", &code);
  EXPECT_GT(w["result"]["controller_mismatch_percent"].get<double>(), 1.0);
}

}  // namespace
}  // namespace flexid
