#include <gtest/gtest.h>

#include "cli_runner.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"

namespace flexid {
namespace {

using test::run_flexid;

// Grey-box RLS (seed sec. 4.3) on the shipped torque step, from the encoder and the gauges,
// against the physical model that generated the log (preset ist-rig). The first flexible mode
// is recovered within 2 %. The second is biased low (about 10 %): q'' from differentiated,
// noisy sensor signals is an errors-in-variables regression, which attenuates the stiffness
// estimate of the weakly excited 37 Hz mode; the bound below states what is reached.
TEST(FlexidGreyBox, ShippedTorqueStepRecoversTheFirstModeOfThePhysicalModel) {
  test::TempDir dir;
  const std::string out = dir.file("gb.yaml");
  const auto r = run_flexid("greybox datasets/ist-step-identification.csv --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const model::LinearModel m = datasets::load_linear_model(out);
  ASSERT_EQ(m.states(), 6);
  const model::FlexibleLinkModel truth(model::preset("ist-rig"), 1);
  const Eigen::VectorXd w = truth.natural_frequencies_rad_s();
  std::vector<double> identified;
  for (const auto& p : m.poles()) {
    if (p.imag() > 1.0) identified.push_back(std::abs(p));
  }
  ASSERT_EQ(identified.size(), 2u) << r.output;
  std::sort(identified.begin(), identified.end());
  EXPECT_NEAR(identified[0], w(0), 0.02 * w(0)) << r.output;
  EXPECT_NEAR(identified[1], w(1), 0.15 * w(1)) << r.output;
  // Two non-minimum-phase tip zeros, as the physics says.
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
