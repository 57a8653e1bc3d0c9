// The physical model at any number of elements: `flexid model` for every output from 1 to 32
// elements, and designs on a many-element model's lowest modes (--modes, design.modes) that run
// on the simulated 8-element rig as well as the one-element design.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "cli_runner.hpp"
#include "flexid/datasets/yaml_io.hpp"

namespace flexid {
namespace {

using test::CommandResult;
using test::run_flexid;

TEST(CliElements, ModelPrintsPolesAndZerosForEveryOutputFromOneToThirtyTwoElements) {
  for (int n : {1, 3, 5, 7, 12, 32}) {
    for (const char* out : {"tip", "hub", "gauge1", "gauge2", "gauge3"}) {
      const CommandResult r =
          run_flexid("model --preset ist --elements " + std::to_string(n) + " --output " + out);
      ASSERT_EQ(r.exit_code, 0) << n << " " << out << "\n" << r.output;
      EXPECT_NE(r.output.find("zeros:"), std::string::npos) << n << " " << out;
      EXPECT_EQ(r.output.find("nan"), std::string::npos) << n << " " << out;
    }
  }
}

// Per controller: rms tracking error of a scenario run, from its summary.csv ("" when it did not
// pass).
std::map<std::string, double> scenario_rms(const test::TempDir& dir, const std::string& design,
                                           const std::string& tag) {
  const std::string file = dir.file(tag + ".yaml"), out = dir.file(tag);
  std::ofstream(file) << "name: " << tag << "\nplant: {preset: ist-rig, elements: 8}\n"
                      << "design: {model: physical.yaml" << design << "}\n"
                      << "task:\n  yf_m: -0.35\n  tf_s: 2.7\n  duration_s: 4\n"
                      << "  path: {kind: smooth_step, yf: -0.35, wd: 7, speed: 1}\n"
                      << "controllers:\n  inversion: {type: inversion}\n  pf-imc: {type: pf-imc}\n"
                      << "  pf-normal: {type: pf-normal}\n"
                      << "scenarios:\n  nominal: {}\n";
  const CommandResult r = run_flexid("scenarios run " + file + " --out " + out);
  EXPECT_TRUE(r.exit_code == 0 || r.exit_code == 1) << r.output;
  std::map<std::string, double> rms;
  std::ifstream csv(out + "/summary.csv");
  std::string line;
  // Columns by name (docs/scenarios.md): run,controller,scenario,...,rms_error_m,...,pass,...
  const auto split = [](const std::string& text) {
    std::vector<std::string> cells;
    std::stringstream ss(text);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    return cells;
  };
  std::getline(csv, line);
  const std::vector<std::string> header = split(line);
  const auto column = [&](const std::string& name) {
    return static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const std::size_t controller = column("controller"), rms_col = column("rms_error_m"),
                    pass = column("pass");
  EXPECT_LT(pass, header.size()) << line;
  while (std::getline(csv, line)) {
    const std::vector<std::string> cells = split(line);
    if (cells.size() <= pass) continue;
    if (cells[pass] == "pass") rms[cells[controller]] = std::stod(cells[rms_col]);
  }
  return rms;
}

TEST(CliElements, DesignsOnTheLowestModesOfAnEightElementModelTrackTheEightElementRig) {
  test::TempDir dir;
  ASSERT_EQ(run_flexid("model --preset ist-rig --format yaml --out " + dir.file("physical.yaml"))
                .exit_code,
            0);
  const auto one = scenario_rms(dir, ", elements: 1", "one");
  // Measured (rms tracking error on the 8-element rig): inversion 0.680 mm from one element and
  // from 2, 4 and 8 elements (by default their two lowest modes) and --modes 2; pf-imc from one
  // element faults at 0.57 s with the deflection past 0.1 L (the 8-element rig's higher modes),
  // from the two lowest modes of 2, 4 and 8 elements 0.966, 0.998 and 0.971 mm; pf-normal
  // 9.73 mm from one element, 0.331, 0.240 and 0.253 mm from 2, 4 and 8.
  ASSERT_TRUE(one.count("inversion"));
  ASSERT_TRUE(one.count("pf-normal"));
  int tag = 0;
  for (const char* design :
       {", elements: 2", ", elements: 4", ", elements: 8", ", elements: 8, modes: 2"}) {
    const auto rms = scenario_rms(dir, design, "d" + std::to_string(++tag));
    ASSERT_TRUE(rms.count("inversion")) << design;
    EXPECT_LE(rms.at("inversion"), 1.05 * one.at("inversion")) << design;
    ASSERT_TRUE(rms.count("pf-imc")) << design;
    EXPECT_LT(rms.at("pf-imc"), 2e-3) << design;
    ASSERT_TRUE(rms.count("pf-normal")) << design;
    EXPECT_LT(rms.at("pf-normal"), 1e-3) << design;
    EXPECT_LE(rms.at("pf-normal"), one.at("pf-normal")) << design;
  }
}

TEST(CliElements, DesignModesTruncatesAndReportsWhatTheDroppedModesHeld) {
  test::TempDir dir;
  const CommandResult r = run_flexid(
      "design inversion --preset ist-rig --elements 8 --modes 2 --yf 0.3 --tf 1.5 "
      "--out " +
      dir.file("c.yaml"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("modal truncation: kept the rigid mode and 2 flexible mode(s)"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("peak bound"), std::string::npos) << r.output;
  // More modes than the elements have, and --modes on a model that is not physical.
  const CommandResult many = run_flexid(
      "design inversion --preset ist-rig --elements 2 --modes 9 "
      "--yf 0.3 --tf 1.5 --out " +
      dir.file("d.yaml"));
  EXPECT_EQ(many.exit_code, 2);
  EXPECT_NE(many.output.find("2 element(s) have 4"), std::string::npos) << many.output;
  ASSERT_EQ(run_flexid("identify oe " + std::string(FLEXID_SOURCE_DIR) +
                       "/datasets/ist-prbs.csv --out " + dir.file("oe.yaml"))
                .exit_code,
            0);
  const CommandResult poly =
      run_flexid("design inversion --model " + dir.file("oe.yaml") +
                 " --modes 2 --kp 0 --kv 0 --yf 0.3 --tf 1.5 --out " + dir.file("e.yaml"));
  EXPECT_EQ(poly.exit_code, 2);
  EXPECT_NE(poly.output.find("--modes applies to physical models"), std::string::npos)
      << poly.output;
}

TEST(CliElements, ManyElementDesignsDefaultToTwoModesAndAPlanThatCannotHoldIsRefusedNamed) {
  test::TempDir dir;
  // Four elements by default: their two lowest modes (below pi / T), said so.
  const CommandResult r = run_flexid(
      "design inversion --preset ist-rig --elements 4 --yf 0.3 "
      "--tf 1.5 --out " +
      dir.file("c.yaml"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("design modes: the lowest 2 below the loop's Nyquist frequency"),
            std::string::npos)
      << r.output;
  // Seven modes (every one below pi / T at eight elements) plan in special coordinates with the
  // fast unstable zeros replaced by end pins; the y_d of such plans once reached 6.5 km (and
  // y_d 3e17 m through monomials before that) and was written. All sixteen modes, zeros up to
  // 5e4 rad/s, are refused, named, and nothing is written.
  EXPECT_EQ(run_flexid("design inversion --preset ist-rig --elements 8 --modes 7 --yf 0.3 --tf 1.5 "
                       "--out " +
                       dir.file("seven.yaml"))
                .exit_code,
            0);
  const datasets::YamlReader seven = datasets::YamlReader::open(dir.file("seven.yaml"));
  const Eigen::MatrixXd y = seven.matrix("y_table");
  EXPECT_LE(y.cwiseAbs().maxCoeff(), 0.3 * (1 + 1e-6));
  const std::string out = dir.file("d.yaml");
  const CommandResult all = run_flexid(
      "design inversion --preset ist-rig --elements 8 --modes 16 "
      "--yf 0.3 --tf 1.5 --out " +
      out);
  EXPECT_EQ(all.exit_code, 2) << all.output;
  EXPECT_NE(all.output.find("Unstable zeros:"), std::string::npos) << all.output;
  EXPECT_NE(all.output.find("--modes"), std::string::npos) << all.output;
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(CliElements, ASeedConstraintPlanWhoseTorqueDivergesAfterTfIsRefusedAndNothingWritten) {
  // Seed eq. (3.20)'s 12 conditions leave the unstable zero dynamics free after tf: the torque
  // table grew to 1.2e83 N m by its end and was written without a word.
  test::TempDir dir;
  const std::string out = dir.file("c.yaml");
  const CommandResult r = run_flexid(
      "design inversion --preset ist --yf 0.3 --tf 1.5 "
      "--seed-constraints --out " +
      out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("does not come to rest after tf"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(out));
  // The default conditions hold it at rest.
  EXPECT_EQ(run_flexid("design inversion --preset ist --yf 0.3 --tf 1.5 --out " + out).exit_code,
            0);
}

}  // namespace
}  // namespace flexid
