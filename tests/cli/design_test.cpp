#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

#include "cli_runner.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"

namespace flexid::test {
namespace {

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
  const CommandResult r = run_flexid("design pf-normal --preset ist-rig --yf -0.35 --tf 2.7 --out " +
                                     out + " --simulate --duration 4");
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

TEST(CliDesign, ModelWithoutMeasuredOutputsIsRejected) {
  TempDir dir;
  const std::string m = (dir.path() / "tip.yaml").string();
  datasets::save_linear_model(m, model::FlexibleLinkModel(model::preset("ist"), 1).state_space());
  const CommandResult r = run_flexid("design pf-imc --model " + m + " --out " + (dir.path() / "c.yaml").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("measured output"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace flexid::test
