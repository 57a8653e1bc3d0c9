#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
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

// The seed ch. 5 chain with its uncertainty: ARMAX of the PD joint loop on the shipped log (the
// file carries the whole covariance), then the joint-reference plan on 40 models drawn from it.
TEST(CliDesign, UncertaintyPropagatesTheIdentifiedCovarianceToTheJointReferencePlan) {
  TempDir dir;
  const std::string model = (dir.path() / "armax.yaml").string();
  const std::string env = (dir.path() / "envelope.csv").string();
  const std::string log = std::string(FLEXID_SOURCE_DIR) + "/datasets/ist-joint-prbs-kp45.csv";
  CommandResult r = run_flexid("identify armax " + log +
                               " --input joint_ref_rad --output tip_m --estimate 0:3.5 "
                               "--validate 3.5:5.1 --out " +
                               model);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const datasets::ModelFile m = datasets::load_model_file(model);
  const Eigen::Index n = m.estimate.values.size();
  ASSERT_EQ(m.estimate.correlations.rows(), n);
  EXPECT_LT((m.estimate.correlations - m.estimate.correlations.transpose()).cwiseAbs().maxCoeff(),
            1e-12);
  EXPECT_LT((m.estimate.correlations.diagonal().array() - 1.0).abs().maxCoeff(), 1e-12);
  EXPECT_LE(m.estimate.correlations.cwiseAbs().maxCoeff(), 1.0 + 1e-12);

  const std::string design = "design inversion --joint-input --model " + model +
                             " --yf -0.35 --tf 2.7 --uncertainty 40 --uncertainty-out " + env;
  r = run_flexid(design);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("40 models drawn from the parameter covariance"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("unstable zero"), std::string::npos) << r.output;
  std::ifstream f(env);
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line, "t_s,nominal,mean,std,p2_5,p97_5,min,max");
  int rows = 0;
  double last_nominal = 0.0, last_t = -1.0;
  while (std::getline(f, line)) {
    double v[8];
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2],
                          &v[3], &v[4], &v[5], &v[6], &v[7]),
              8)
        << line;
    EXPECT_GT(v[0], last_t);
    EXPECT_GE(v[3], 0.0);
    EXPECT_LE(v[6], v[4] + 1e-12);
    EXPECT_LE(v[4], v[5] + 1e-12);
    EXPECT_LE(v[5], v[7] + 1e-12);
    last_t = v[0];
    last_nominal = v[1];
    ++rows;
  }
  EXPECT_GT(rows, 2700);         // the plan runs past tf = 2.7 s at 1 ms
  EXPECT_LT(last_nominal, 0.0);  // at rest after the motion, on yf's side
  // A second run does not overwrite the envelope without --force.
  r = run_flexid(design);
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find(env), std::string::npos) << r.output;
}

TEST(CliDesign, UncertaintyOfAPhysicalModelNamesWhatItNeeds) {
  const CommandResult r =
      run_flexid("design inversion --preset ist --yf 0.3 --tf 1.5 --uncertainty 10");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("--uncertainty needs --model FILE"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace flexid::test
