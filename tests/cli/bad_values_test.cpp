// Numeric options outside their documented range are refused with a message that names the
// option and the range, and nothing is written (issue 15's "silently accepted" cases).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cli_runner.hpp"

namespace flexid {
namespace {

using test::CommandResult;
using test::run_flexid;

struct BadValue {
  std::string args, expected;
};

TEST(CliBadValues, OutOfRangeNumbersAreRefusedNamingTheOptionAndWriteNothing) {
  test::TempDir dir;
  const std::string ctrl = dir.file("c.yaml"), out = dir.file("out.csv");
  ASSERT_EQ(run_flexid("design inversion --preset ist --yf 0.3 --tf 1.5 --out " + ctrl).exit_code,
            0);
  const std::string run =
      "rig run --backend sim:fast --no-realtime --controller " + ctrl + " --out " + out + " ";
  const std::vector<BadValue> cases = {
      // Calibration skipped: the arm started at 0.97 rad while the controller assumed 0.
      {run + "--calibration-samples 0", "--calibration-samples"},
      {run + "--calibration-samples -1", "--calibration-samples"},
      {run + "--rate-limit inf", "--rate-limit: expected a finite value in (0, 1e+09] N m/s"},
      {run + "--rate-limit nan", "--rate-limit"},
      {run + "--torque-limit 0", "--torque-limit"},
      {run + "--tip-limit -0.1", "--tip-limit"},
      {run + "--duration 1e9", "--duration"},
      {run + "--period 0", "--period"},
      {"simulate --preset ist --duration 1e9 --out " + out, "--duration: expected a finite value"},
      {"design inversion --preset ist --yf 1e6 --tf 2 --out " + dir.file("d.yaml"),
       "beyond the arm's reach"},
      {"design inversion --preset ist --yf 0.3 --tf -1 --out " + dir.file("d.yaml"), "--tf"},
      {"identify arx " + std::string(FLEXID_SOURCE_DIR) +
           "/datasets/ist-prbs.csv --ts 1e-12 --out " + dir.file("d.yaml"),
       "--ts: expected a finite value in [1e-06, 3600] s"},
      // bad_alloc was all it said.
      {"model --preset ist --elements 100000", "--elements: Value 100000 not in range 1 to 64"},
      {"simulate --preset ist --elements 65 --out " + out, "--elements"},
  };
  for (const BadValue& c : cases) {
    const CommandResult r = run_flexid(c.args);
    EXPECT_NE(r.exit_code, 0) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.expected), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args;
    EXPECT_FALSE(std::filesystem::exists(dir.file("d.yaml"))) << c.args;
  }
}

// A key the controller type does not read (here a torque limit a user hoped it would honour)
// was dropped silently; every key must be one the controller type reads.
TEST(CliBadValues, AControllerFileWithAnUnknownKeyIsRefusedNamingItAndTheKnownKeys) {
  test::TempDir dir;
  const std::string ctrl = dir.file("c.yaml");
  ASSERT_EQ(run_flexid("design inversion --preset ist --yf 0.3 --tf 1.5 --out " + ctrl).exit_code,
            0);
  std::string text = test::slurp(ctrl);
  text.replace(text.find("rate_filter_s:"), 14, "torque_limit: 0.5\nrate_filter_s:");
  std::ofstream(dir.file("typo.yaml")) << text;
  const CommandResult r = run_flexid("rig run --backend sim:fast --no-realtime --controller " +
                                     dir.file("typo.yaml") + " --out " + dir.file("r.csv"));
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("typo.yaml: torque_limit: unknown key 'torque_limit' for controller type "
                          "inversion (known here: type, sample_period_s, mode, kp, kv"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.file("r.csv")));
}

TEST(CliBadValues, APredictionHorizonBeyondTheDataIsRefusedNotScoredAHundredPercent) {
  test::TempDir dir;
  const std::string data = std::string(FLEXID_SOURCE_DIR) + "/datasets/ist-prbs.csv";
  const std::string model = dir.file("oe.yaml");
  ASSERT_EQ(run_flexid("identify oe " + data + " --orders 2,2,1 --out " + model).exit_code, 0);
  const CommandResult r = run_flexid("validate " + model + " " + data + " --horizon 100000");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("horizon k = 100000 must be below"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("100.00 %"), std::string::npos) << r.output;
}

TEST(CliBadValues, EscapeSequencesFromAJunkHeaderAreShownEscapedNotSentToTheTerminal) {
  test::TempDir dir;
  const std::string log = dir.file("junk.csv");
  std::ofstream(log) << "time_s,\x1b[31mred\x1b[0m\r,tip_m\n0,1,2\n0.001,1,2\n";
  const CommandResult r = run_flexid("identify oe " + log + " --input nope");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_EQ(r.output.find('\x1b'), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find('\r'), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\\x1b[31mred\\x1b[0m"), std::string::npos) << r.output;  // \r: trimmed
}

}  // namespace
}  // namespace flexid
