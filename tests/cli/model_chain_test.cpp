// The chain, not the step: every model file a command writes is read by every command that
// takes a model (design, validate, report model, scenarios), and the seed's ch. 5 workflow
// (ARMAX + Tustin of the PD joint loop, then joint-angle stable inversion) runs end to end.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <utility>

#include "cli_runner.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/lsim.hpp"

namespace flexid {
namespace {

namespace fs = std::filesystem;
using test::CommandResult;
using test::run_flexid;

const std::string kData = std::string(FLEXID_SOURCE_DIR) + "/datasets/";

// The truth of the seed ch. 5 experiment: ist-rig (one element) under the joint PD
// tau = kp (theta_r - theta) - kv theta', joint reference -> tip. Non-minimum phase.
model::LinearModel true_joint_loop(double kp, double kv) {
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 1);
  const model::LinearModel plant =
      link.state_space({model::OutputChannel::kTip, model::OutputChannel::kHub});
  return control::joint_closed_loop(plant, {kp, kv, 0.0}).select({0}, {0});
}

// A PRBS joint-reference experiment on the true closed loop at 1 kHz, with tip noise, written
// as a flexid log whose sidecar records the PD gains (as the rig's joint-PD logs do).
void write_joint_loop_log(const std::string& path, const model::LinearModel& loop, double seconds,
                          double kp, double kv) {
  const double ts = 1e-3;
  const int n = static_cast<int>(seconds / ts);
  std::mt19937_64 g(11);
  std::normal_distribution<double> noise(0.0, 2e-5);
  // Two random binary sequences, +-0.015 rad in 200 ms bits and +-0.005 rad in 10 ms bits (the
  // shipped log's): the one-step prediction error at 1 kHz weighs a model error at frequency w
  // by |A(e^jwT)/C|^2, which vanishes towards DC (every pole is near z = 1), so the DC gain,
  // which sets where a planned motion ends, needs low-frequency power; the modes need the fast
  // bits.
  Eigen::VectorXd r(n);
  double slow = 0.0, fast = 0.0;
  for (int k = 0; k < n; ++k) {
    if (k % 200 == 0) slow = (g() & 1u) ? 0.015 : -0.015;
    if (k % 10 == 0) fast = (g() & 1u) ? 0.005 : -0.005;
    r(k) = slow + fast;
  }
  const Eigen::MatrixXd y = model::lsim(loop, r, ts).y;
  Eigen::MatrixXd data(n, 3);
  for (int k = 0; k < n; ++k) data.row(k) << k * ts, r(k), y(k, 0) + noise(g);
  datasets::LogMetadata m;
  m.source = "simulation";
  m.controller.type = "joint-pd";
  m.controller.gains = {{"kp", kp}, {"kv", kv}, {"velocity_filter_hz", 0.0}};
  datasets::write_log(path, datasets::Dataset({"time_s", "joint_ref_rad", "tip_m"}, data, ts), m);
}

// Identifies the joint loop from the log with `method`, designs the joint-angle inversion from
// the model file and replays the planned joint reference on the true closed loop: the largest
// deviation from the plan, and from yf after tf (held 2 s past the table), in metres.
std::pair<double, double> design_replay(const test::TempDir& dir, const std::string& model,
                                        const std::string& method, const model::LinearModel& truth,
                                        double kp, double kv, double yf, double tf) {
  std::string stem = method;
  std::replace(stem.begin(), stem.end(), ' ', '-');
  std::replace(stem.begin(), stem.end(), ',', '_');
  const std::string ctrl = dir.file(stem + "-inv.yaml");
  const CommandResult r =
      run_flexid("design inversion --joint-input --model " + model + " --yf " + std::to_string(yf) +
                 " --tf " + std::to_string(tf) + " --out " + ctrl);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  if (r.exit_code != 0) return {INFINITY, INFINITY};
  EXPECT_NE(r.output.find("Tustin image"), std::string::npos) << r.output;
  const datasets::YamlReader c = datasets::YamlReader::open(ctrl);
  EXPECT_EQ(c.text("mode"), "joint-input");
  EXPECT_EQ(c.number("kp"), kp);  // runs under the gains it was identified with
  EXPECT_EQ(c.number("kv"), kv);
  const Eigen::MatrixXd theta = c.matrix("theta_table"), plan = c.matrix("y_table");
  const double ts = c.number("sample_period_s");
  EXPECT_EQ(theta.size(), plan.size());
  EXPECT_GT(theta.size(), static_cast<Eigen::Index>(tf / ts));
  const Eigen::Index extra = static_cast<Eigen::Index>(2.0 / ts);
  Eigen::VectorXd u(theta.size() + extra);
  u.head(theta.size()) = Eigen::Map<const Eigen::VectorXd>(theta.data(), theta.size());
  u.tail(extra).setConstant(theta(theta.size() - 1));
  const Eigen::VectorXd y = model::lsim(truth, u, ts).y.col(0);
  double track = 0.0, after = 0.0;
  for (Eigen::Index k = 0; k < y.size(); ++k) {
    const double want = k < plan.size() ? plan(k) : yf;
    track = std::max(track, std::abs(y(k) - want));
    if (k * ts >= tf) after = std::max(after, std::abs(y(k) - yf));
  }
  std::printf(
      "joint-loop model (%s) + Tustin -> inversion, replayed on the truth: max tracking error "
      "%.3g m (%.3g %% of yf), after tf %.3g m (%.3g %%)\n",
      method.c_str(), track, 100 * track / std::abs(yf), after, 100 * after / std::abs(yf));
  return {track, after};
}

TEST(ModelChain, JointLoopModelIdentifiedFromItsLogGivesAnInversionThatTracksTheTrueLoop) {
  // Seed ch. 5: the PD-closed joint loop identified at 1 kHz (joint reference -> tip, non-
  // minimum phase), Tustin to continuous, the joint-angle plan by stable inversion on it (here
  // yf = -0.35 m in tf = 2.7 s), replayed on the system that made the data.
  test::TempDir dir;
  const double kp = 45.0, kv = 1.0, yf = -0.35, tf = 2.7;
  const model::LinearModel truth = true_joint_loop(kp, kv);
  const std::string log = dir.file("joint.csv");
  write_joint_loop_log(log, truth, 20.0, kp, kv);
  const auto identify = [&](const std::string& method, const std::string& orders) {
    const std::string model = dir.file(method + orders + ".yaml");
    const CommandResult r = run_flexid("identify " + method + " " + log + " --orders " + orders +
                                       " --input joint_ref_rad --output tip_m --estimate 0:16 "
                                       "--validate 16:20 --max-iterations 1000 --out " +
                                       model);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return model;
  };
  // What a perfect identification gives, the exact ZOH-sampled loop as a polynomial model file
  // (with the log's PD in it): the chain itself (Tustin, zero cleanup, joint-loop design, the
  // controller's tables) tracks to the task's tolerances; only Tustin's frequency warping
  // ((w T)^2 / 12 at the modes) separates it from the truth, and it keeps the DC gain.
  {
    const model::TransferFunction g = model::c2d(truth, 1e-3).transfer_function();
    datasets::ModelFile f;
    f.kind = datasets::ModelKind::kPolynomial;
    f.polynomial.a = g.den / g.den(0);
    f.polynomial.b = g.num / g.den(0);
    f.polynomial.b(0) = 0.0;  // strictly proper: the ZOH model's leading coefficient is 0
    f.polynomial.nk = 1;
    f.polynomial.sample_period_s = 1e-3;
    f.sample_period_s = 1e-3;
    f.inputs = {"joint_ref_rad"};
    f.outputs = {"tip_m"};
    f.joint_loop = model::JointPdGains{kp, kv, 0.0};
    datasets::save_model_file(dir.file("exact.yaml"), f);
  }
  const auto [track, after] =
      design_replay(dir, dir.file("exact.yaml"), "exact", truth, kp, kv, yf, tf);
  EXPECT_LT(track, 0.005 * std::abs(yf));
  EXPECT_LT(after, 0.002 * std::abs(yf));
  // Identified from the log by ARMAX + Tustin, and by OE, to the task's tolerances. ARMAX(6,6,6,1)
  // holds this white tip noise (C = A); measured 0.049 % of yf, 0.003 % after tf, as OE (the
  // prediction-error fits run in the difference basis and ARMAX also starts from OE; before,
  // LM ended 20 % above the noise floor and 0.96 % of yf off).
  const auto [ax_track, ax_after] =
      design_replay(dir, identify("armax", "6,6,6,1"), "armax 6,6,6,1", truth, kp, kv, yf, tf);
  EXPECT_LT(ax_track, 0.005 * std::abs(yf));
  EXPECT_LT(ax_after, 0.002 * std::abs(yf));
  const auto [oe_track, oe_after] =
      design_replay(dir, identify("oe", "6,6,1"), "oe 6,6,1", truth, kp, kv, yf, tf);
  EXPECT_LT(oe_track, 0.005 * std::abs(yf));
  EXPECT_LT(oe_after, 0.002 * std::abs(yf));
  // The seed's ARMAX(6,6,4,1) cannot hold white output noise (it needs C = A, of order 6); its
  // best fit is biased: 1.68 % of yf, measured, the same minimum (cost 4.094e-6) from the
  // default starts and from every C made of four of the ARMAX(6,6,6,1) noise roots. The bound
  // is about twice that: the chain runs, and the bias is the structure's, not the chain's.
  const auto [seed_track, seed_after] =
      design_replay(dir, identify("armax", "6,6,4,1"), "armax 6,6,4,1", truth, kp, kv, yf, tf);
  EXPECT_LT(seed_track, 0.035 * std::abs(yf));
  EXPECT_LT(seed_after, 0.035 * std::abs(yf));
}

// Every kind of model file the commands write, on the shipped data.
struct WrittenModels {
  std::string physical, greybox, armax_joint, oe, refined, live_rls;
};

WrittenModels write_models(const test::TempDir& dir) {
  WrittenModels m{dir.file("physical.yaml"), dir.file("greybox.yaml"), dir.file("armax.yaml"),
                  dir.file("oe.json"),       dir.file("refined.yaml"), ""};
  const auto ok = [](const std::string& args) {
    const CommandResult r = run_flexid(args);
    EXPECT_EQ(r.exit_code, 0) << args << "\n" << r.output;
  };
  ok("model --preset ist-rig --format yaml --out " + m.physical);
  ok("greybox " + kData + "ist-step-identification.csv --out " + m.greybox);
  ok("identify armax " + kData +
     "ist-joint-prbs-kp45.csv --input joint_ref_rad --output tip_m "
     "--estimate 0:3.5 --validate 3.5:5.1 --max-iterations 1000 --out " +
     m.armax_joint);
  ok("identify oe " + kData + "ist-prbs.csv --out " + m.oe);
  ok("refine " + kData +
     "ist-step-identification.csv --preset ist-rig --free EI,hub_inertia "
     "--quiet --out " +
     m.refined);
  const std::string run = dir.file("rls-run.csv");
  ok("rig run --backend sim:fast --no-realtime --controller " + dir.file("excite.yaml") +
     " --duration 1 --live-rls --out " + run);
  m.live_rls = run + ".rls-model.yaml";
  return m;
}

TEST(ModelChain, EveryModelFileACommandWritesFeedsEveryCommandThatReadsModels) {
  test::TempDir dir;
  // A controller to run for the live-RLS log: the torque-input inversion of the preset.
  ASSERT_EQ(run_flexid("design inversion --preset ist-rig --yf -0.2 --tf 1 --out " +
                       dir.file("excite.yaml"))
                .exit_code,
            0);
  const WrittenModels m = write_models(dir);
  ASSERT_TRUE(fs::exists(m.live_rls)) << m.live_rls;
  struct Case {
    std::string file, log;
    std::vector<std::string> designs;  // design commands expected to work (pf-imc: the pipeline's
                                       // wd = 7; the default 20 trips the rig's deflection limit)
    // Designs whose run on the rig the loop's safety limits may stop (exit 3, said so): the
    // controller file is read and run, the plant is protected.
    std::vector<std::string> may_trip = {};
  };
  const std::string step = kData + "ist-step-validation.csv";
  const std::vector<Case> cases = {
      {m.physical, step, {"inversion", "pf-imc --wd 7", "pf-normal", "inversion --joint-input"}},
      {m.greybox, step, {"inversion", "pf-imc --wd 7", "pf-normal", "inversion --joint-input"}},
      {m.refined, step, {"inversion", "pf-imc --wd 7"}},
      {m.live_rls, step, {"inversion", "pf-imc --wd 7"}},
      {m.armax_joint, kData + "ist-joint-prbs-kp45.csv", {"inversion --joint-input"}},
      // OE(6,6,1) of the PRBS log, converged (211 iterations; the former 100-iteration default
      // stopped it early): an NMP zero pair at 14.7 +- 322j sits next to its 317 rad/s pole pair,
      // and pf-imc designed on it bends the beam past the rig's 0.045 m deflection limit within
      // 0.3 s at every path rate tried (wd 3..7; the unconverged model's wd 5 peaked at 0.016 m).
      {m.oe,
       kData + "ist-prbs.csv",
       {"pf-imc --wd 5", "inversion", "inversion --kp 0 --kv 0"},
       {"pf-imc --wd 5"}},
  };
  int k = 0;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.file);
    CommandResult r = run_flexid("validate " + c.file + " " + c.log);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("simulation"), std::string::npos) << r.output;
    const std::string html = dir.file("report" + std::to_string(k) + ".html");
    r = run_flexid("report model " + c.file + " --log " + c.log + " --out " + html);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    for (const std::string& d : c.designs) {
      const std::string out = dir.file("ctrl" + std::to_string(k++) + ".yaml");
      r = run_flexid("design " + d + " --model " + c.file + " --yf -0.35 --tf 2.7 --out " + out);
      EXPECT_EQ(r.exit_code, 0) << d << "\n" << r.output;
      EXPECT_TRUE(fs::exists(out)) << d;
      // ... and every controller written runs on the (simulated) rig through the loop.
      r = run_flexid("rig run --backend sim:fast --no-realtime --controller " + out +
                     " --duration 0.3 --out " + out + ".run.csv");
      if (std::find(c.may_trip.begin(), c.may_trip.end(), d) != c.may_trip.end() &&
          r.exit_code == 4) {  // a safety trip: a fault, exit 4 (docs/cli.md)
        EXPECT_NE(r.output.find("tip deflection limit"), std::string::npos) << d << "\n"
                                                                            << r.output;
        EXPECT_TRUE(fs::exists(out + ".run.csv")) << d;  // the run up to the stop is logged
      } else {
        EXPECT_EQ(r.exit_code, 0) << d << "\n" << r.output;
      }
    }
    // Scenarios take any model file as their design model.
    const bool joint = c.file == m.armax_joint;
    const std::string scenario = dir.file("s" + std::to_string(k) + ".yaml");
    std::ofstream(scenario) << "name: chain\nplant: {preset: ist-rig}\ndesign: {model: \"" << c.file
                            << "\"}\ntask: {yf_m: -0.35, tf_s: 2.7, duration_s: 3}\n"
                            << "controllers:\n  c: {type: "
                            << (joint ? "inversion-joint" : "inversion")
                            << "}\nscenarios:\n  nominal: {}\n";
    if (c.file == m.oe) continue;  // no joint-angle output: the scenario's inversion needs one
    r = run_flexid("scenarios run " + scenario + " --out " + dir.file("sc" + std::to_string(k)));
    EXPECT_EQ(r.exit_code, 0) << r.output;
  }
}

TEST(ModelChain, ATipOnlyTorqueModelGivesAnInversionWhoseJointPdFollowsTheRigidAngle) {
  // An OE model of torque -> tip has no joint angle for the PD of seed sec. 3.3.1; it follows
  // theta_d = y_d / (r + L) of the rig (0.575 m for ist-rig), exact at rest, and the arm ends
  // where the plan does.
  test::TempDir dir;
  const std::string oe = dir.file("oe.json"), ctrl = dir.file("inv.yaml");
  ASSERT_EQ(run_flexid("identify oe " + kData + "ist-prbs.csv --max-iterations 1000 --out " + oe)
                .exit_code,
            0);
  const CommandResult r = run_flexid("design inversion --model " + oe +
                                     " --yf -0.35 --tf 2.7 --simulate --out " + ctrl);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("y_d / 0.575 m"), std::string::npos) << r.output;
  const datasets::YamlReader c = datasets::YamlReader::open(ctrl);
  const Eigen::MatrixXd theta = c.matrix("theta_table"), y = c.matrix("y_table");
  ASSERT_EQ(theta.size(), y.size());
  EXPECT_NEAR(theta(theta.size() - 1), -0.35 / 0.575, 1e-9);  // at rest: the rigid angle
  EXPECT_NEAR(theta(0), 0.0, 1e-12);
  // Run on the nonlinear simulated rig: it ends near yf (measured 0.40 mm stationary error).
  const std::size_t at = r.output.find("stationary error");
  ASSERT_NE(at, std::string::npos) << r.output;
  EXPECT_LT(std::stod(r.output.substr(r.output.find_first_of("0123456789", at))), 0.002)
      << r.output;
}

TEST(ModelChain, TheCommandsOfTheModelFileIssueWorkOrSayWhatIsMissing) {
  test::TempDir dir;
  const std::string physical = dir.file("m.yaml"), armax = dir.file("armax-joint.yaml");
  ASSERT_EQ(run_flexid("model --preset ist --format yaml --out " + physical).exit_code, 0);
  // A physical model file feeds design, validate and report model.
  CommandResult r = run_flexid("design inversion --model " + physical +
                               " --yf -0.35 --tf 2.7 --out " + dir.file("c1.yaml"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = run_flexid("validate " + physical + " " + kData + "ist-step-validation.csv");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // The pipeline's ARMAX of the joint loop: the joint-input design runs; without --joint-input
  // the error says what to add.
  ASSERT_EQ(run_flexid("identify armax " + kData +
                       "ist-joint-prbs-kp45.csv --input joint_ref_rad "
                       "--output tip_m --estimate 0:3.5 --validate 3.5:5.1 --max-iterations 1000 "
                       "--out " +
                       armax)
                .exit_code,
            0);
  r = run_flexid("design inversion --model " + armax + " --yf -0.35 --tf 2.7 --out " +
                 dir.file("c2.yaml"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--joint-input"), std::string::npos) << r.output;
  r = run_flexid("design pf-imc --model " + armax + " --out " + dir.file("c3.yaml"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("needs a torque-input model"), std::string::npos) << r.output;
  // The report of a joint-loop model uses its own input, scores its validation range and shows
  // the standard deviations.
  const std::string html = dir.file("armax.html");
  r = run_flexid("report model " + armax + " --log " + kData + "ist-joint-prbs-kp45.csv --out " +
                 html);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string text = test::slurp(html);
  EXPECT_NE(text.find("input joint_ref_rad"), std::string::npos);
  EXPECT_NE(text.find("validation range (3.5 to 5.1 s)"), std::string::npos);
  EXPECT_EQ(text.find("simulation fit -"), std::string::npos);  // no negative fits
  // A fit whose covariance is singular is still saved, sigma as .inf with the warning in it.
  const std::string one = dir.file("const.csv");
  {
    std::ofstream f(one);
    f << "time_s,torque_Nm,tip_m\n";
    for (int k = 0; k < 400; ++k)
      f << k * 1e-3 << "," << ((k / 20) % 2 ? 1 : -1) << "," << 0.5 * ((k / 20) % 2 ? 1 : -1)
        << "\n";
  }
  r = run_flexid("identify armax " + one + " --orders 4,4,2,1 --out " + dir.file("singular.yaml"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  ASSERT_TRUE(fs::exists(dir.file("singular.yaml"))) << r.output;
  const datasets::ModelFile s = datasets::load_model_file(dir.file("singular.yaml"));
  ASSERT_EQ(s.estimate.standard_deviations.size(), s.estimate.values.size());
  EXPECT_TRUE(s.estimate.standard_deviations.array().isInf().all());  // a square wave of
  // period 40 ms excites too few frequencies for ten parameters
  bool warned = false;
  for (const auto& w : s.warnings)
    warned = warned || w.find("covariance is singular") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(ModelChain, BadModelFilesGiveALocatedErrorAndExitTwo) {
  test::TempDir dir;
  const std::string good = dir.file("good.yaml");
  ASSERT_EQ(run_flexid("model --preset ist --format yaml --out " + good).exit_code, 0);
  std::string text = test::slurp(good);
  const auto variant = [&](const std::string& name, const std::string& from,
                           const std::string& to) {
    std::string t = text;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
    return dir.write(name, t);
  };
  struct Bad {
    std::string file, expect;
  };
  const std::vector<Bad> bad = {
      {variant("missing.yaml", "kind: physical\n", ""), "missing.yaml: kind: missing key 'kind'"},
      {variant("kind.yaml", "kind: physical", "kind: polynomial"),
       "kind.yaml: physical: a polynomial model has no 'physical' section"},
      {variant("nan.yaml", "hub_inertia_kg_m2: ", "hub_inertia_kg_m2: .nan #"), "hub_inertia"},
      {dir.write("size.yaml",
                 "format: flexid-model\nformat_version: 1\nkind: state_space\ninputs: [torque_Nm]\n"
                 "outputs: [tip_m]\nsample_period_s: 0\nstate_space:\n  A: [[0, 1], [0, 0]]\n"
                 "  B: [[0], [1]]\n  C: [[1, 0, 0]]\n"),
       "size.yaml: state_space.C: expected a 1x2 matrix"},
  };
  for (const Bad& b : bad) {
    for (const std::string& cmd :
         {"design inversion --yf -0.35 --tf 2.7 --out " + dir.file("c.yaml") + " --model " + b.file,
          "validate " + b.file + " " + kData + "ist-step-validation.csv",
          "report model " + b.file + " --log " + kData + "ist-step-validation.csv --out " +
              dir.file("r.html")}) {
      const CommandResult r = run_flexid(cmd);
      EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.output;
      EXPECT_NE(r.output.find(b.expect), std::string::npos) << cmd << "\n" << r.output;
    }
  }
  // The wrong kind for the command: a controller file given as a model.
  const std::string ctrl = dir.file("ctrl.yaml");
  ASSERT_EQ(run_flexid("design inversion --preset ist --yf -0.3 --tf 2 --out " + ctrl).exit_code,
            0);
  const CommandResult r = run_flexid("validate " + ctrl + " " + kData + "ist-step-validation.csv");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("a controller file"), std::string::npos) << r.output;
}

// Files other tools read: PyYAML safe_load, OpenCV's cv2.FileStorage and JSON.
TEST(ModelChain, ModelControllerAndSidecarFilesLoadInPyYamlOpenCvAndJson) {
  const char* python = "/usr/bin/python3";
  if (!fs::exists(python)) GTEST_SKIP() << "no /usr/bin/python3 (scripts/setup.sh installs it)";
  test::TempDir dir;
  const std::string physical = dir.file("m.yaml"), json = dir.file("m.json"),
                    armax = dir.file("a.yaml"), ctrl = dir.file("c.yaml"),
                    run = dir.file("run.csv");
  ASSERT_EQ(run_flexid("model --preset ist --format yaml --out " + physical).exit_code, 0);
  ASSERT_EQ(run_flexid("model --preset ist --format yaml --out " + json).exit_code, 0);
  ASSERT_EQ(run_flexid("identify armax " + kData +
                       "ist-joint-prbs-kp45.csv --input joint_ref_rad "
                       "--output tip_m --orders 4,4,2,1 --out " +
                       armax)
                .exit_code,
            0);
  ASSERT_EQ(run_flexid("design inversion --model " + physical + " --yf -0.3 --tf 2 --out " + ctrl)
                .exit_code,
            0);
  ASSERT_EQ(run_flexid("rig run --backend sim:fast --no-realtime --controller " + ctrl +
                       " --duration 0.5 --out " + run)
                .exit_code,
            0);
  const std::string script = dir.write("check.py", R"(
import json, sys, yaml, cv2
physical, js, armax, ctrl, sidecar = sys.argv[1:6]
for path in (physical, armax, ctrl, sidecar):
    doc = yaml.safe_load(open(path))
    assert isinstance(doc, dict), path
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    assert fs.isOpened(), path
m = yaml.safe_load(open(physical))
assert m["kind"] == "physical" and m["physical"]["elements"] == 1
A = m["details"]["A"]
assert len(A) == 6 and all(len(r) == 6 for r in A) and all(isinstance(x, float) for r in A for x in r)
fs = cv2.FileStorage(physical, cv2.FILE_STORAGE_READ)
assert fs.getNode("details").getNode("A").at(3).at(1).real() == A[3][1] != 0
j = json.load(open(js))
assert j["physical"]["params"]["beam_length_m"] == m["physical"]["params"]["beam_length_m"]
fj = cv2.FileStorage(js, cv2.FILE_STORAGE_READ)
assert fj.getNode("kind").string() == "physical"
a = yaml.safe_load(open(armax))
assert a["kind"] == "polynomial" and len(a["polynomial"]["a"]) == 5 and a["joint_loop"]["kp"] == 45
assert len(a["estimate"]["standard_deviations"]) == len(a["estimate"]["parameters"])
c = yaml.safe_load(open(ctrl))
assert c["type"] == "inversion" and len(c["u_table"]) > 1000
s = yaml.safe_load(open(sidecar))
assert s["format"] == "flexid-log"
print("ok")
)");
  const std::string cmd = std::string(python) + " " + script + " " + physical + " " + json + " " +
                          armax + " " + ctrl + " " + datasets::sidecar_path(run) + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) out += buf;
  const int status = pclose(p);
  EXPECT_EQ(WEXITSTATUS(status), 0) << out;
  EXPECT_NE(out.find("ok"), std::string::npos) << out;
}

}  // namespace
}  // namespace flexid
