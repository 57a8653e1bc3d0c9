// Scenario files and the scenario runner: metrics against closed forms, validation of bad
// files (naming the key), determinism for a seed and independence of the number of jobs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "flexid/studies/campaign.hpp"
#include "flexid/studies/campaign_state.hpp"
#include "flexid_test/temp_dir.hpp"

namespace {

using flexid::datasets::YamlReader;
using namespace flexid::studies;
using namespace flexid::rig;

const char* kSmallFile = R"(
name: small
task:
  yf_m: -0.1
  tf_s: 0.6
  duration_s: 0.8
controllers:
  joint:
    type: inversion-joint
scenarios:
  nominal: {}
  noisy:
    measurement_noise:
      fraction: 0.01
    white_noise_torque:
      power: 0.0001
      hold_s: 0.1
    repetitions: 2
  spread:
    model_error:
      parameter_spread:
        hub_inertia_kg_m2: 0.05
limits:
  rms_error_m: 0.01
monte_carlo:
  seed: 11
)";

ScenarioFile small(const std::string& text = kSmallFile) {
  return parse_scenario_file(YamlReader::parse(text, "small.yaml"));
}

std::string error_of(const std::string& text) {
  try {
    small(text);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

TEST(ScenarioFileParse, ReadsTaskControllersPerturbationsAndSeeds) {
  const ScenarioFile f = small();
  EXPECT_EQ(f.name, "small");
  EXPECT_EQ(f.task.tf_s, 0.6);
  ASSERT_EQ(f.controllers.size(), 1u);
  EXPECT_EQ(f.controllers[0].type, "inversion-joint");
  ASSERT_EQ(f.scenarios.size(), 3u);
  EXPECT_EQ(f.scenarios[1].name, "noisy");
  EXPECT_EQ(f.scenarios[1].repetitions, 2);
  EXPECT_EQ(f.scenarios[1].perturbation.measurement_noise_fraction, 0.01);
  EXPECT_EQ(f.scenarios[1].perturbation.noise_power, 0.0001);
  EXPECT_EQ(f.scenarios[2].perturbation.parameter_spread.at("hub_inertia_kg_m2"), 0.05);
  EXPECT_EQ(f.seed, 11u);
  EXPECT_EQ(f.limits.rms_error_m, 0.01);
  EXPECT_TRUE(std::isinf(f.limits.peak_torque_n_m));
}

TEST(ScenarioFileParse, ShippedFilesAreValid) {
  for (const char* name : {"seed-validation.yaml", "path-following.yaml"}) {
    const ScenarioFile f =
        load_scenario_file(std::string(FLEXID_SOURCE_DIR) + "/scenarios/" + name);
    EXPECT_FALSE(f.controllers.empty()) << name;
    EXPECT_FALSE(f.scenarios.empty()) << name;
  }
}

TEST(ScenarioFileParse, UnknownControllerTypeNamesTheKeyAndTheKnownTypes) {
  const std::string e = error_of(replace(kSmallFile, "type: inversion-joint", "type: lqr"));
  EXPECT_NE(e.find("controllers.joint.type"), std::string::npos) << e;
  EXPECT_NE(e.find("'lqr'"), std::string::npos) << e;
  EXPECT_NE(e.find("pf-imc"), std::string::npos) << e;
}

TEST(ScenarioFileParse, NegativeDurationNamesTheKey) {
  const std::string e = error_of(replace(kSmallFile, "duration_s: 0.8", "duration_s: -1"));
  EXPECT_NE(e.find("task.duration_s"), std::string::npos) << e;
}

TEST(ScenarioFileParse, MissingKeyNamesIt) {
  const std::string e = error_of(replace(kSmallFile, "  tf_s: 0.6\n", ""));
  EXPECT_NE(e.find("task.tf_s"), std::string::npos) << e;
  EXPECT_NE(e.find("missing"), std::string::npos) << e;
}

// Seen: the final tip position was yf_m in task files, --yf on the command line and
// tip_final_m in scenario files. One spelling now; a file with the old key is told the new one.
TEST(ScenarioFileParse, TheFinalTipPositionIsYfMAsInTaskFilesAndTheOldKeyIsNamed) {
  EXPECT_EQ(small().task.yf_m, -0.1);
  const std::string e = error_of(replace(kSmallFile, "yf_m:", "tip_final_m:"));
  EXPECT_NE(e.find("task.tip_final_m"), std::string::npos) << e;
  EXPECT_NE(e.find("renamed yf_m"), std::string::npos) << e;
}

TEST(ScenarioFileParse, MisspelledKeySuggestsTheClosest) {
  const std::string e = error_of(replace(kSmallFile, "repetitions: 2", "repetiitons: 2"));
  EXPECT_NE(e.find("scenarios.noisy.repetiitons"), std::string::npos) << e;
  EXPECT_NE(e.find("repetitions"), std::string::npos) << e;
}

TEST(ScenarioFileParse, DisturbanceEndingBeforeItStartsIsRejected) {
  std::string text = replace(kSmallFile, "  nominal: {}\n",
                             "  nominal:\n    disturbance:\n      start_s: 0.5\n      end_s: 0.2\n"
                             "      torque_Nm: 0.1\n");
  const std::string e = error_of(text);
  EXPECT_NE(e.find("scenarios.nominal.disturbance.end_s"), std::string::npos) << e;
}

TEST(ScenarioFileParse, PathFollowingWithoutPathIsRejected) {
  const std::string e = error_of(replace(kSmallFile, "type: inversion-joint", "type: pf-imc"));
  EXPECT_NE(e.find("task.path"), std::string::npos) << e;
}

TEST(ScenarioFileParse, NormalFormPathFollowingTakesAStableChainPole) {
  const ScenarioFile f = small(
      replace(kSmallFile, "type: inversion-joint", "type: pf-normal\n    chain_pole_rad_s: -80"));
  ASSERT_EQ(f.controllers.size(), 1u);
  EXPECT_EQ(f.controllers[0].type, "pf-normal");
  EXPECT_EQ(f.controllers[0].chain_pole_rad_s, -80.0);
  const std::string e = error_of(
      replace(kSmallFile, "type: inversion-joint", "type: pf-normal\n    chain_pole_rad_s: 5"));
  EXPECT_NE(e.find("controllers.joint.chain_pole_rad_s"), std::string::npos) << e;
  EXPECT_NE(e.find("< 0"), std::string::npos) << e;
}

TEST(ScenarioFileParse, PlantIntegratorIsExponentialByDefaultCvodesOnRequestAndOtherNamesRefused) {
  EXPECT_EQ(small().integrator, flexid::model::IntegrationMethod::kExponential);
  const std::string with_plant =
      replace(kSmallFile, "task:\n", "plant:\n  integrator: cvodes\ntask:\n");
  EXPECT_EQ(small(with_plant).integrator, flexid::model::IntegrationMethod::kAuto);
  const std::string e = error_of(replace(with_plant, "integrator: cvodes", "integrator: euler"));
  EXPECT_NE(e.find("plant.integrator"), std::string::npos) << e;
  EXPECT_NE(e.find("cvodes, exponential"), std::string::npos) << e;
}

TEST(ScenarioRunner, TheTwoIntegratorsGiveTheSameMetrics) {
  // The nominal joint inversion of kSmallFile with each integrator (run option override):
  // rms and peak error agree to 1e-5 of their size, the order of CVODES's own error at its
  // default tolerances (measured: peak 0.501 mm, 2.7e-9 m apart).
  ScenarioFile f = small();
  f.scenarios.resize(1);
  ScenarioRunOptions cv;
  cv.integrator = flexid::model::IntegrationMethod::kAuto;
  const auto a = run_scenarios(f, ScenarioRunOptions{});
  const auto b = run_scenarios(f, cv);
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_NEAR(a[0].rms_error_m, b[0].rms_error_m, 1e-5 * b[0].rms_error_m);
  EXPECT_NEAR(a[0].peak_error_m, b[0].peak_error_m, 1e-5 * b[0].peak_error_m);
  EXPECT_GT(a[0].rms_error_m, 0.0);
}

TEST(ScenarioRunner, NormalFormPathFollowerTracksTheNominalTaskOnTheNonlinearPlant) {
  // pf-normal on the one-element design preset against the nonlinear ist-rig plant: the task of
  // kSmallFile (0.1 m in 0.6 s), nominal only. Measured: 0.108 mm rms.
  ScenarioFile f = small(replace(kSmallFile, "type: inversion-joint", "type: pf-normal"));
  f.scenarios.resize(1);
  const auto r = run_scenarios(f, ScenarioRunOptions{});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].status, "ok");
  EXPECT_LT(r[0].rms_error_m, 1e-3);
}

TEST(ScenarioRunner, DeterministicForASeedAndIndependentOfJobs) {
  const ScenarioFile f = small();
  ScenarioRunOptions one, two;
  two.jobs = 2;
  const std::string a = scenario_summary_csv(run_scenarios(f, one));
  const std::string b = scenario_summary_csv(run_scenarios(f, one));
  const std::string c = scenario_summary_csv(run_scenarios(f, two));
  EXPECT_EQ(a, b);
  EXPECT_EQ(a, c);
  // Another seed changes the noisy runs (not the nominal one).
  ScenarioFile g = f;
  g.seed = 12;
  const auto r1 = run_scenarios(f, one), r2 = run_scenarios(g, one);
  EXPECT_EQ(r1[0].rms_error_m, r2[0].rms_error_m);
  EXPECT_NE(r1[1].rms_error_m, r2[1].rms_error_m);
  // Repetitions of a noisy scenario differ from each other.
  EXPECT_NE(r1[1].rms_error_m, r1[2].rms_error_m);
}

TEST(ScenarioRunner, NominalJointInversionTracksAndDisturbanceWindowRaisesTheError) {
  std::string text = replace(kSmallFile, "  spread:\n",
                             "  push:\n    disturbance:\n      start_s: 0.2\n      end_s: 0.5\n"
                             "      torque_Nm: 0.05\n  spread:\n");
  ScenarioRunOptions o;
  o.keep_logs = true;
  const auto r = run_scenarios(small(text), o);
  ASSERT_EQ(r.size(), 5u);
  EXPECT_EQ(r[0].status, "ok");
  EXPECT_TRUE(r[0].pass) << r[0].failed;
  EXPECT_LT(r[0].rms_error_m, 1e-3);
  EXPECT_EQ(r[3].scenario, "push");
  EXPECT_GT(r[3].peak_error_m, 2 * r[0].peak_error_m);
  // The log's reference ends at the task's target.
  EXPECT_NEAR(r[0].log(r[0].log.rows() - 1, 2), -0.1, 1e-9);
}

// The same scenarios through the rig loop on the simulated backend (calibration, 8000-count
// encoder, torque and rate limits, the log written and read back) track like the in-process
// run: the loop adds quantization and a calibrated start, not a different closed loop.
TEST(ScenarioRunner, SimBackendThroughTheRigLoopAgreesWithTheInProcessRun) {
  const std::string text = replace(kSmallFile, "  spread:\n",
                                   "  push:\n    disturbance:\n      start_s: 0.2\n"
                                   "      end_s: 0.5\n      torque_Nm: 0.05\n  spread:\n");
  const ScenarioFile f = small(text);
  ScenarioRunOptions direct, loop;
  direct.keep_logs = loop.keep_logs = true;
  loop.backend = "sim:fast";
  loop.jobs = 2;
  // The in-process run has no host-side torque clamp or slew limit (the simulated rig's own
  // actuator limit applies to both). Slewing a noisy command at the default 400 N m/s turns
  // white noise into large low-frequency torque errors: measured 13-17 mm RMS instead of 1.2 mm
  // on the noisy scenario, which is the loop's limits working, not a difference of closed loops.
  loop.limits.torque_limit_n_m = 100.0;
  loop.limits.torque_rate_limit_n_m_per_s = 1e7;
  const auto dir = std::filesystem::temp_directory_path() /
                   ("flexid-scenario-backend-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  loop.log_dir = dir.string();
  const auto a = run_scenarios(f, direct);
  const auto b = run_scenarios(f, loop);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE(a[i].scenario + " " + std::to_string(a[i].repetition));
    EXPECT_EQ(b[i].status, "ok");
    EXPECT_TRUE(std::filesystem::exists(dir / (b[i].controller + "-" + b[i].scenario + "-" +
                                               std::to_string(b[i].repetition) + ".csv")));
    const Eigen::Index n = std::min(a[i].log.rows(), b[i].log.rows());
    ASSERT_GT(n, 700);
    const double worst = (a[i].log.col(1).head(n) - b[i].log.col(1).head(n)).cwiseAbs().maxCoeff();
    std::printf("%s rep %d: rms %.3g (direct) %.3g (loop) m, worst tip difference %.3g m\n",
                a[i].scenario.c_str(), a[i].repetition, a[i].rms_error_m, b[i].rms_error_m, worst);
    // Measured 0.4-0.7 mm: encoder quantization and the calibrated start.
    EXPECT_LT(worst, 0.02 * 0.1) << "2 % of the 0.1 m motion";
  }
  EXPECT_TRUE(b[0].pass) << b[0].failed;
  EXPECT_LT(b[0].rms_error_m, 1e-3);
  EXPECT_EQ(b[3].scenario, "push");
  EXPECT_GT(b[3].peak_error_m, 2 * b[0].peak_error_m);
  // A second run into the same directory does not replace the logs unless told.
  EXPECT_THROW(run_scenarios(f, loop), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

TEST(ScenarioRunner, BackendsThatCannotRunAScenarioAreRejectedBeforeAnyRun) {
  ScenarioRunOptions o;
  o.backend = "udp://127.0.0.1:9";
  try {
    run_scenarios(small(), o);
    ADD_FAILURE() << "parameter spread on udp accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scenarios.spread.parameter_spread"), std::string::npos)
        << e.what();
  }
  o.backend = "replay:run.csv";
  EXPECT_THROW(run_scenarios(small(), o), std::invalid_argument);
  o.backend = "tcp://x";
  EXPECT_THROW(run_scenarios(small(), o), std::invalid_argument);
}

}  // namespace

namespace flexid::studies {
namespace {

TEST(CampaignShards, ShardKOfNHoldsTheIndicesCongruentToKMinusOne) {
  EXPECT_EQ(shard_runs("1/3", 7), (std::vector<std::size_t>{0, 3, 6}));
  EXPECT_EQ(shard_runs("3/3", 7), (std::vector<std::size_t>{2, 5}));
  EXPECT_TRUE(shard_runs("5/5", 3).empty());
  for (const char* bad : {"0/3", "4/3", "3", "a/b", "1/3x", "-1/3"}) {
    EXPECT_THROW(shard_runs(bad, 7), std::invalid_argument) << bad;
  }
}

TEST(CampaignShards, MergeOrdersRowsByRunAndReportsMissingRunsAndConflicts) {
  CampaignState a{.scenario_file = "s.yaml",
                  .scenario_sha256 = "h",
                  .runs_total = 4,
                  .shard = "1/2",
                  .finished_runs = {0, 2}};
  CampaignState b = a;
  b.shard = "2/2";
  b.finished_runs = {3};
  const std::string header =
      "controller,scenario,repetition,seed,rms_error_m,peak_error_m,"
      "residual_vibration_m,peak_torque_Nm,settling_time_s,pass,failed,"
      "status\n";
  const CampaignPart pa = campaign_part("A", a,
                                        header +
                                            "c,s,0,1,0,0,0,0,0,pass,,ok\n"
                                            "c,s,2,3,0,0,0,0,0,fail,rms_error_m,ok\n");
  const CampaignPart pb = campaign_part("B", b, header + "c,s,3,4,0,0,0,0,0,pass,,ok\n");
  const MergedCampaign m = merge_campaign_parts({pb, pa});
  EXPECT_EQ(m.state.finished_runs, (std::vector<std::size_t>{0, 2, 3}));
  EXPECT_EQ(m.missing, (std::vector<std::size_t>{1}));
  EXPECT_EQ(m.failed, 1);
  EXPECT_EQ(m.summary_csv, header +
                               "c,s,0,1,0,0,0,0,0,pass,,ok\nc,s,2,3,0,0,0,0,0,fail,"
                               "rms_error_m,ok\nc,s,3,4,0,0,0,0,0,pass,,ok\n");
  // The same run with another row: two campaigns mixed up.
  CampaignState c = b;
  c.finished_runs = {2};
  const CampaignPart pc = campaign_part("C", c, header + "c,s,2,9,0,0,0,0,0,pass,,ok\n");
  EXPECT_THROW(merge_campaign_parts({pa, pc}), std::invalid_argument);
  CampaignState d = b;
  d.scenario_sha256 = "other";
  EXPECT_THROW(
      merge_campaign_parts({pa, campaign_part("D", d, header + "c,s,3,4,0,0,0,0,0,pass,,ok\n")}),
      std::invalid_argument);
  // Rows and campaign.yaml that disagree.
  EXPECT_THROW(campaign_part("E", a, header + "c,s,0,1,0,0,0,0,0,pass,,ok\n"),
               std::invalid_argument);
}

TEST(CampaignShards, CampaignStateRoundTripsThroughItsYaml) {
  flexid::test::TempDir dir;
  const CampaignState s{.scenario_file = "x.yaml",
                        .scenario_sha256 = "abc",
                        .runs_total = 1000000,
                        .shard = "2/64",
                        .finished_runs = {1, 65, 999937}};
  std::ofstream(dir.file("campaign.yaml")) << campaign_state_yaml(s);
  const CampaignState r = read_campaign_state(dir.path().string());
  EXPECT_EQ(r.scenario_file, s.scenario_file);
  EXPECT_EQ(r.scenario_sha256, s.scenario_sha256);
  EXPECT_EQ(r.runs_total, s.runs_total);
  EXPECT_EQ(r.shard, s.shard);
  EXPECT_EQ(r.finished_runs, s.finished_runs);
}

}  // namespace
}  // namespace flexid::studies
