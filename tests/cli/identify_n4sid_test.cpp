// End-to-end: flexid identify n4sid on a simulated joint-loop log (joint reference -> tip and
// hub angle), then flexid validate and flexid design on the model file it writes, the design
// replayed on the system that made the data; and on the shipped open-loop PRBS log.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>

#include "cli_runner.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/lsim.hpp"
#include "flexid/model/params.hpp"

namespace flexid {
namespace {

using test::CommandResult;
using test::run_flexid;

const std::string kData = std::string(FLEXID_SOURCE_DIR) + "/datasets/";

// ist-rig (one element) under the joint PD tau = kp (r - theta) - kv theta': joint reference ->
// tip and hub angle.
model::LinearModel true_joint_loop(double kp, double kv) {
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 1);
  const model::LinearModel plant =
      link.state_space({model::OutputChannel::kTip, model::OutputChannel::kHub});
  return control::joint_closed_loop(plant, {kp, kv, 0.0});
}

// A joint-reference PRBS (slow and fast bits) on the true loop at 1 kHz with sensor noise,
// written as a flexid log whose sidecar records the PD gains.
void write_log(const std::string& path, const model::LinearModel& loop, double seconds, double kp,
               double kv) {
  const double ts = 1e-3;
  const int n = static_cast<int>(seconds / ts);
  std::mt19937_64 g(23);
  std::normal_distribution<double> noise(0.0, 1.0);
  Eigen::VectorXd r(n);
  double slow = 0.0, fast = 0.0;
  for (int k = 0; k < n; ++k) {
    if (k % 200 == 0) slow = (g() & 1u) ? 0.015 : -0.015;
    if (k % 10 == 0) fast = (g() & 1u) ? 0.005 : -0.005;
    r(k) = slow + fast;
  }
  const Eigen::MatrixXd y = model::lsim(loop, r, ts).y;
  Eigen::MatrixXd data(n, 4);
  for (int k = 0; k < n; ++k) {
    data.row(k) << k * ts, r(k), y(k, 0) + 2e-5 * noise(g), y(k, 1) + 1e-5 * noise(g);
  }
  datasets::LogMetadata m;
  m.source = "simulation";
  m.controller.type = "joint-pd";
  m.controller.gains = {{"kp", kp}, {"kv", kv}, {"velocity_filter_hz", 0.0}};
  datasets::write_log(
      path, datasets::Dataset({"time_s", "joint_ref_rad", "tip_m", "joint_angle_rad"}, data, ts),
      m);
}

nlohmann::json json_of(const std::string& args, int* exit_code) {
  const auto r = test::run_shell(std::string(FLEXID_BINARY) + " " + args, false);
  *exit_code = r.exit_code;
  try {
    return nlohmann::json::parse(r.output);
  } catch (const std::exception& e) {
    ADD_FAILURE() << args << ": not JSON: " << r.output;
    return nlohmann::json::object();
  }
}

TEST(IdentifyN4sidCli, JointLoopModelValidatesAndDesignsAnInversionThatTracksTheTrueLoop) {
  test::TempDir dir;
  const double kp = 45.0, kv = 1.0, yf = -0.35, tf = 2.7;
  const model::LinearModel truth = true_joint_loop(kp, kv);
  const std::string log = dir.file("joint.csv"), model = dir.file("n4sid.yaml");
  write_log(log, truth, 20.0, kp, kv);
  const std::string args = "identify n4sid " + log +
                           " --input joint_ref_rad --outputs tip_m,joint_angle_rad "
                           "--estimate 0:16 --validate 16:20 --out " +
                           model;
  const CommandResult r = run_flexid(args);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("singular values: 1:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("largest gap among orders 1..10"), std::string::npos) << r.output;
  std::printf("%s", r.output.c_str());

  const datasets::ModelFile f = datasets::load_model_file(model);
  ASSERT_EQ(f.kind, datasets::ModelKind::kStateSpace);
  EXPECT_EQ(f.method.rfind("n4sid", 0), 0u);
  EXPECT_EQ(f.inputs, std::vector<std::string>{"joint_ref_rad"});
  EXPECT_EQ(f.outputs, (std::vector<std::string>{"tip_m", "joint_angle_rad"}));
  EXPECT_EQ(f.sample_period_s, 1e-3);
  EXPECT_EQ(f.fit_data, "validation");
  ASSERT_TRUE(f.joint_loop);
  EXPECT_EQ(f.joint_loop->kp_n_m_per_rad, kp);
  // The loop has 6 states (rigid and two flexible modes, one element); all of them show.
  const int order = f.state_space.states();
  EXPECT_EQ(order, 6);
  EXPECT_GT(f.fit_percent, 99.5);  // measured 99.92 % (tip noise 2e-5 m)

  // The same numbers in --format json (another file, the first is kept: no --force).
  int code = 0;
  const CommandResult again = run_flexid(args);
  EXPECT_EQ(again.exit_code, 2) << again.output;
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  const nlohmann::json j = json_of(args + " --force --format json", &code);
  ASSERT_EQ(code, 0);
  const nlohmann::json& res = j["result"];
  EXPECT_EQ(res["order"], order);
  EXPECT_EQ(res["order_chosen"], "gap");
  EXPECT_EQ(res["singular_values"].size(), 2u * res["horizon"].get<std::size_t>());
  EXPECT_NEAR(res["validation_fit_percent"]["tip_m"].get<double>(), f.fit_percent, 1e-9);
  EXPECT_GT(res["validation_fit_percent"]["joint_angle_rad"].get<double>(), 99.5);
  EXPECT_TRUE(res["stable"].get<bool>());

  // validate on the held-out range: the tip fit (x0 fitted to the tip alone there, so at least
  // the identification's held-out figure, where x0 fits both outputs).
  const CommandResult v = run_flexid("validate " + model + " " + log + " --range 16:20");
  ASSERT_EQ(v.exit_code, 0) << v.output;
  std::smatch mt;
  const std::string vout = v.output;
  ASSERT_TRUE(std::regex_search(vout, mt, std::regex("([0-9.]+)% simulation, x0 estimated")))
      << vout;
  const double vfit = std::stod(mt[1]);
  EXPECT_GE(vfit, f.fit_percent - 0.01) << vout;
  EXPECT_LT(vfit, f.fit_percent + 1.0) << vout;
  const CommandResult vh =
      run_flexid("validate " + model + " " + log + " --range 16:20 --output joint_angle_rad");
  ASSERT_EQ(vh.exit_code, 0) << vh.output;

  // design: the joint-angle inversion from the model file, replayed on the true loop.
  const std::string ctrl = dir.file("inv.yaml");
  const CommandResult d =
      run_flexid("design inversion --joint-input --model " + model + " --yf " + std::to_string(yf) +
                 " --tf " + std::to_string(tf) + " --out " + ctrl);
  ASSERT_EQ(d.exit_code, 0) << d.output;
  const datasets::YamlReader c = datasets::YamlReader::open(ctrl);
  EXPECT_EQ(c.text("mode"), "joint-input");
  EXPECT_EQ(c.number("kp"), kp);
  const Eigen::MatrixXd theta = c.matrix("theta_table"), plan = c.matrix("y_table");
  const double ts = c.number("sample_period_s");
  const Eigen::Index extra = static_cast<Eigen::Index>(2.0 / ts);
  Eigen::VectorXd u(theta.size() + extra);
  u.head(theta.size()) = Eigen::Map<const Eigen::VectorXd>(theta.data(), theta.size());
  u.tail(extra).setConstant(theta(theta.size() - 1));
  const Eigen::VectorXd y = model::lsim(truth.select({0}, {0}), u, ts).y.col(0);
  double track = 0.0, after = 0.0;
  for (Eigen::Index k = 0; k < y.size(); ++k) {
    const double want = k < plan.size() ? plan(k) : yf;
    track = std::max(track, std::abs(y(k) - want));
    if (k * ts >= tf) after = std::max(after, std::abs(y(k) - yf));
  }
  std::printf(
      "n4sid joint-loop model -> inversion on the truth: max tracking error %.3g m "
      "(%.3g %% of yf), after tf %.3g m\n",
      track, 100 * track / std::abs(yf), after);
  // Measured: 0.062 % of yf while moving, 1.4e-6 m after tf (the ARMAX/OE chain's bounds in
  // model_chain_test are 0.5 % and 0.2 %).
  EXPECT_LT(track, 0.005 * std::abs(yf));
  EXPECT_LT(after, 0.002 * std::abs(yf));
}

TEST(IdentifyN4sidCli, ShippedTorquePrbsLogGivesAFiveOutputModelThatValidatesAndDesigns) {
  test::TempDir dir;
  const std::string log = kData + "ist-prbs.csv", model = dir.file("prbs.yaml");
  const CommandResult r = run_flexid(
      "identify n4sid " + log +
      " --outputs tip_m,joint_angle_rad,gauge1_per_m,gauge2_per_m,gauge3_per_m --order 6 "
      "--estimate 0:4 --validate 4:5.1 --out " +
      model);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::printf("%s", r.output.c_str());
  EXPECT_NE(r.output.find("order 6 (given by --order)"), std::string::npos) << r.output;
  const datasets::ModelFile f = datasets::load_model_file(model);
  ASSERT_EQ(f.outputs.size(), 5u);
  EXPECT_EQ(f.state_space.states(), 6);
  EXPECT_GT(f.fit_percent, 85.0);  // tip, held out: measured 91.8 % (open loop: the rigid
                                   // mode drifts, docs/identification.md)
  for (const char* out : {"tip_m", "joint_angle_rad", "gauge1_per_m"}) {
    const CommandResult v =
        run_flexid("validate " + model + " " + log + " --range 4:5.1 --output " + out);
    EXPECT_EQ(v.exit_code, 0) << out << "\n" << v.output;
  }
  const std::string ctrl = dir.file("inv.yaml");
  const CommandResult d =
      run_flexid("design inversion --model " + model + " --yf -0.2 --tf 1.5 --out " + ctrl);
  EXPECT_EQ(d.exit_code, 0) << d.output;
  const datasets::YamlReader c = datasets::YamlReader::open(ctrl);
  const Eigen::MatrixXd plan = c.matrix("y_table");
  EXPECT_NEAR(plan(plan.size() - 1), -0.2, 1e-3);
}

TEST(IdentifyN4sidCli, PolynomialOptionsAndBadColumnsAreClearErrors) {
  const std::string log = kData + "ist-prbs.csv";
  CommandResult r = run_flexid("identify n4sid " + log + " --orders 6,6,1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--orders apply to rls|arx|armax|oe only"), std::string::npos)
      << r.output;
  r = run_flexid("identify armax " + log + " --order 4");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--order apply to n4sid only"), std::string::npos) << r.output;
  r = run_flexid("identify n4sid " + log + " --outputs tip_m,nope_m");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("no column 'nope_m'"), std::string::npos) << r.output;
  r = run_flexid("identify n4sid " + log + " --horizon 3000");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("too few for horizon 3000"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace flexid
