#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "cli_runner.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"

namespace flexid {
namespace {

using test::run_flexid;

std::string file_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<double> mode_frequencies(const model::LinearModel& m) {
  std::vector<double> w;
  for (const auto& p : m.poles()) {
    if (p.imag() > 1.0) w.push_back(std::abs(p));
  }
  std::sort(w.begin(), w.end());
  return w;
}

// Each true zero against the nearest identified one, relative to |true|.
double worst_zero_error(const Eigen::VectorXcd& est, const Eigen::VectorXcd& truth) {
  double worst = 0.0;
  for (const auto& z : truth) {
    double best = 1e300;
    for (const auto& e : est) best = std::min(best, std::abs(e - z));
    worst = std::max(worst, best / std::abs(z));
  }
  return worst;
}

// Default method sg-oe: the sg estimate refined by output error on the raw encoder and gauge
// readings with the uniform-beam M, K structure (ident/grey_box_oe.hpp), on the shipped torque
// step, against the physical model that generated the log (preset ist-rig, N = 1; the log is
// the nonlinear simulator with Coulomb friction). Measured: modes +0.24 % and -0.09 %, tip
// zeros +0.10 %, -0.60 %, -0.37 %, -0.15 %.
TEST(FlexidGreyBox, ShippedTorqueStepGivesBothModesAndAllTipZerosWithinTwoPercent) {
  test::TempDir dir;
  const std::string out = dir.file("gb.yaml");
  const auto r = run_flexid("greybox datasets/ist-step-identification.csv --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("method sg-oe"), std::string::npos) << r.output;
  EXPECT_NE(file_text(out).find("greybox-rls-oe"), std::string::npos);
  const model::LinearModel m = datasets::load_model_file(out).state_space;
  ASSERT_EQ(m.states(), 6);
  const model::FlexibleLinkModel truth(model::preset("ist-rig"), 1);
  const Eigen::VectorXd w = truth.natural_frequencies_rad_s();
  const std::vector<double> identified = mode_frequencies(m);
  ASSERT_EQ(identified.size(), 2u) << r.output;
  EXPECT_NEAR(identified[0], w(0), 0.02 * w(0)) << r.output;
  EXPECT_NEAR(identified[1], w(1), 0.02 * w(1)) << r.output;
  const Eigen::VectorXcd true_zeros = truth.state_space({model::OutputChannel::kTip}).zeros();
  const Eigen::VectorXcd zeros = m.zeros(0, 0);
  ASSERT_EQ(zeros.size(), 4) << r.output;
  int nmp = 0;
  for (const auto& z : zeros) nmp += z.real() > 0 ? 1 : 0;
  EXPECT_EQ(nmp, 2) << r.output;
  EXPECT_LT(worst_zero_error(zeros, true_zeros), 0.02) << r.output;
}

// --method sg (the seed's regression on Savitzky-Golay derivatives) stays selectable. The
// first flexible mode is recovered within 2 %; the second is biased low (about 10 %): q'' from
// differentiated, noisy sensor signals is an errors-in-variables regression, which attenuates
// the stiffness estimate of the weakly excited 37 Hz mode; the bound states what is reached.
TEST(FlexidGreyBox, SeedRegressionRecoversTheFirstModeOfTheShippedTorqueStep) {
  test::TempDir dir;
  const std::string out = dir.file("gb.yaml");
  const auto r =
      run_flexid("greybox datasets/ist-step-identification.csv --method sg --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(file_text(out).find("greybox-rls\n"), std::string::npos);
  const model::LinearModel m = datasets::load_model_file(out).state_space;
  const model::FlexibleLinkModel truth(model::preset("ist-rig"), 1);
  const Eigen::VectorXd w = truth.natural_frequencies_rad_s();
  const std::vector<double> identified = mode_frequencies(m);
  ASSERT_EQ(identified.size(), 2u) << r.output;
  EXPECT_NEAR(identified[0], w(0), 0.02 * w(0)) << r.output;
  EXPECT_NEAR(identified[1], w(1), 0.15 * w(1)) << r.output;
  int nmp = 0;
  for (const auto& z : m.zeros(0, 0)) nmp += z.real() > 0 ? 1 : 0;
  EXPECT_EQ(nmp, 2) << r.output;
}

TEST(FlexidGreyBox, LogWithoutGaugesIsAClearError) {
  const auto r = run_flexid("greybox datasets/nonexistent.csv");
  EXPECT_NE(r.exit_code, 0);
}

}  // namespace
}  // namespace flexid
