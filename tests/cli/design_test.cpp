#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "cli_runner.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"

namespace flexid::test {
namespace {

// Without --out or --simulate there is nothing to keep: said at once, before any planning (it
// used to plan, print the plan and only then refuse).
TEST(CliDesign, WithoutOutOrSimulateItIsAUsageErrorBeforeAnyPlanning) {
  const CommandResult r = run_flexid("design inversion --preset ist --yf 0.3 --tf 1.5");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("nothing to do: give --out"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("plan:"), std::string::npos) << r.output;
}

TEST(CliDesign, InversionWritesAFiniteControllerFileAndSimulates) {
  TempDir dir;
  const std::string out = (dir.path() / "inv.yaml").string();
  const CommandResult r =
      run_flexid("design inversion --preset ist --yf -0.35 --tf 2.7 --out " + out + " --simulate");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("stationary error"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("peak torque"), std::string::npos) << r.output;
  std::ifstream f(out);
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find("nan"), std::string::npos);
  EXPECT_EQ(text.find(".nan"), std::string::npos);
  const datasets::YamlReader doc = datasets::YamlReader::open(out);
  EXPECT_EQ(doc.text("type"), "inversion");
  EXPECT_DOUBLE_EQ(doc.number("sample_period_s"), 1e-3);
  const Eigen::MatrixXd u = doc.matrix("u_table");
  EXPECT_GT(u.size(), 2700);
  EXPECT_TRUE(u.allFinite());
  EXPECT_NEAR(doc.number("kp"), 4.0, 0);
}

TEST(CliDesign, PathFollowingWritesScheduleAndPath) {
  TempDir dir;
  const std::string out = (dir.path() / "imc.yaml").string();
  const CommandResult r = run_flexid("design pf-imc --preset ist --path arc --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const datasets::YamlReader doc = datasets::YamlReader::open(out);
  EXPECT_EQ(doc.text("type"), "pf-imc");
  EXPECT_EQ(doc.child("path").text("kind"), "arc");
  EXPECT_EQ(doc.matrix("L_table").rows(), 51);
  EXPECT_TRUE(doc.matrix("K").allFinite());
}

TEST(CliDesign, NormalFormPathFollowingWritesAFiniteControllerAndSimulates) {
  TempDir dir;
  const std::string out = (dir.path() / "pfn.yaml").string();
  const CommandResult r =
      run_flexid("design pf-normal --preset ist-rig --yf -0.35 --tf 2.7 --out " + out +
                 " --simulate --duration 4");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("2 unstable zero(s)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("residual vibration"), std::string::npos) << r.output;
  std::ifstream f(out);
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find("nan"), std::string::npos);
  const datasets::YamlReader doc = datasets::YamlReader::open(out);
  EXPECT_EQ(doc.text("type"), "pf-normal");
  EXPECT_EQ(doc.integer("relative_degree"), 2);
  const Eigen::MatrixXd table = doc.matrix("path_table");
  EXPECT_GT(table.rows(), 2700);
  EXPECT_EQ(table.cols(), 1 + 3 + 4);
  EXPECT_TRUE(table.allFinite());
  EXPECT_TRUE(doc.child("leader").matrix("E_H").allFinite());
}

TEST(CliDesign, NormalFormWithoutATaskIsAUsageError) {
  const CommandResult r = run_flexid("design pf-normal --preset ist --out /nonexistent/x.yaml");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--yf and --tf"), std::string::npos) << r.output;
}

TEST(CliDesign, ImpossiblePlanIsAClearErrorAndWritesNothing) {
  TempDir dir;
  const std::string out = (dir.path() / "bad.yaml").string();
  const CommandResult r = run_flexid("design inversion --preset ist --yf 0.1 --tf -1 --out " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("tf must be > 0"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(out));
}

// A torque -> tip model alone (an identified OE model, say): the rig measures the tip only
// through the encoder and gauges, so path following observes it through that reconstruction
// and still reaches the path's end on the simulated rig. A model whose output the rig cannot
// measure or reconstruct is rejected, naming what is missing.
TEST(CliDesign, TipOnlyModelIsObservedThroughTheReconstructedTipAndOtherOutputsAreRejected) {
  TempDir dir;
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kStateSpace;
  f.state_space = model::FlexibleLinkModel(model::preset("ist-rig"), 1).state_space();
  f.inputs = {"torque_Nm"};
  f.outputs = {"tip_m"};
  const std::string m = (dir.path() / "tip.yaml").string();
  datasets::save_model_file(m, f);
  const std::string c = (dir.path() / "c.yaml").string();
  CommandResult r = run_flexid("design pf-imc --model " + m + " --out " + c +
                               " --yf 0.2 --wd 7 --simulate --duration 6");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const datasets::YamlReader doc = datasets::YamlReader::open(c);
  EXPECT_EQ(doc.child("observer").matrix("channels")(0), 4.0);  // the reconstructed tip
  EXPECT_EQ(doc.child("observer").matrix("tip_weights").size(), 4);
  const auto at = r.output.find("stationary error");
  ASSERT_NE(at, std::string::npos) << r.output;
  EXPECT_LT(std::abs(std::stod(r.output.substr(at + 22))), 0.01) << r.output;
  f.outputs = {"sim_speed_m_s"};
  datasets::save_model_file(m, f, true);
  r = run_flexid("design pf-imc --model " + m + " --out " + (dir.path() / "c2.yaml").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("no output named 'tip'"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace flexid::test
