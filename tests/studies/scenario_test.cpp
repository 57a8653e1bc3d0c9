// Scenario files and the scenario runner: metrics against closed forms, validation of bad
// files (naming the key), determinism for a seed and independence of the number of jobs.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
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

std::string row(std::size_t run, const char* pass = "pass", std::uint64_t seed = 1) {
  return std::to_string(run) + ",c,s," + std::to_string(run) + "," + std::to_string(seed) +
         ",0,0,0,0,0," + pass + "," + (std::string(pass) == "fail" ? "rms_error_m" : "") + ",ok\n";
}

std::string write_rows(const flexid::test::TempDir& dir, const std::string& name,
                       const std::vector<std::size_t>& runs, const char* tail = "") {
  std::string text = campaign_summary_header();
  for (const std::size_t r : runs) text += row(r, r % 5 == 2 ? "fail" : "pass");
  std::ofstream(dir.file(name), std::ios::binary) << text << tail;
  return dir.file(name);
}

std::string slurp_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// Rows of any number of files (a summary, journals in completion order) come out once each, in
// run order; the runs no file has are reported as ranges of the scope's runs.
TEST(CampaignMerge, OrdersRowsByRunDedupesAndReportsMissingRanges) {
  flexid::test::TempDir dir;
  const auto a = write_rows(dir, "a.csv", {0, 2, 9});
  const auto b = write_rows(dir, "b.csv", {8, 3, 2});  // out of order, run 2 twice (same row)
  CampaignMergeOptions o;
  o.runs_total = 12;
  const CampaignMerge m = merge_campaign_rows({a, b}, dir.file("out.csv"), o, false);
  EXPECT_EQ(m.rows, 5u);
  EXPECT_EQ(m.failed, 1u);  // run 2
  EXPECT_EQ(m.missing, 7u);
  using R = std::vector<std::pair<std::size_t, std::size_t>>;
  EXPECT_EQ(m.missing_ranges, (R{{1, 1}, {4, 7}, {10, 11}}));
  EXPECT_EQ(format_run_ranges(m.missing_ranges, m.missing), "1, 4-7, 10-11");
  EXPECT_EQ(format_run_ranges(m.missing_ranges, m.missing, 2), "1, 4-7, ... (7 runs in all)");
  EXPECT_EQ(slurp_file(dir.file("out.csv")),
            campaign_summary_header() + row(0) + row(2, "fail") + row(3) + row(8) + row(9));
  // Without overwrite an existing output is refused; the inputs are never touched.
  EXPECT_THROW(merge_campaign_rows({a}, dir.file("out.csv"), o, false), std::runtime_error);
  // In a shard's scope (2/3: runs 1, 4, 7, 10) a missing range counts the shard's runs.
  const auto s = write_rows(dir, "s.csv", {1, 10});
  o.shard = "2/3";
  const CampaignMerge ms = merge_campaign_rows({s}, dir.file("shard.csv"), o, false);
  EXPECT_EQ(ms.missing, 2u);
  EXPECT_EQ(ms.missing_ranges, (R{{4, 7}}));
  // A row outside the shard is another shard's: refused naming the file and line.
  try {
    merge_campaign_rows({a}, dir.file("x.csv"), o, false);
    ADD_FAILURE() << "run 0 is not in shard 2/3";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("a.csv:2: run 0 is not in shard 2/3"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.csv")));
}

TEST(CampaignMerge, RefusesOneRunWithTwoDifferentRowsNamingBothFiles) {
  flexid::test::TempDir dir;
  const auto a = write_rows(dir, "a.csv", {0, 1});
  std::ofstream(dir.file("b.csv")) << campaign_summary_header() << row(1, "pass", 99);
  CampaignMergeOptions o;
  o.runs_total = 2;
  try {
    merge_campaign_rows({a, dir.file("b.csv")}, dir.file("out.csv"), o, false);
    ADD_FAILURE() << "two rows for run 1";
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("run 1 differs between"), std::string::npos) << w;
    EXPECT_NE(w.find("a.csv:3"), std::string::npos) << w;
    EXPECT_NE(w.find("b.csv:2"), std::string::npos) << w;
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("out.csv")));
  // missing_is_error (merging shards): the runs nobody has, and no output.
  o.runs_total = 5;
  o.missing_is_error = true;
  try {
    merge_campaign_rows({a}, dir.file("out.csv"), o, false);
    ADD_FAILURE() << "runs 2-4 are missing";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("3 of 5 run(s) are in none of the directories: run 2-4"),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("out.csv")));
}

// A process killed mid-write leaves a last line without its newline: that run is not finished
// (it runs again on --resume). Anything else malformed is named by file, line and column.
TEST(CampaignMerge, ATornLastLineIsNotAFinishedRunAndBadRowsAreNamed) {
  flexid::test::TempDir dir;
  const auto torn = write_rows(dir, "torn.csv", {0, 1}, "2,c,s,2,1,0,0,0");
  const std::vector<char> done = finished_runs({torn}, 4);
  EXPECT_EQ(done, (std::vector<char>{1, 1, 0, 0}));
  std::ofstream(dir.file("empty.csv")) << "";
  std::ofstream(dir.file("half-header.csv")) << "run,controller,sce";
  EXPECT_EQ(finished_runs({dir.file("empty.csv"), dir.file("half-header.csv")}, 2),
            (std::vector<char>{0, 0}));
  std::ofstream(dir.file("bad.csv")) << campaign_summary_header() << row(0) << "x" << row(1);
  try {
    finished_runs({dir.file("bad.csv")}, 4);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bad.csv:3, column 1 (run): expected a run number"),
              std::string::npos)
        << e.what();
  }
  std::ofstream(dir.file("far.csv")) << campaign_summary_header() << row(7);
  EXPECT_THROW(finished_runs({dir.file("far.csv")}, 4), std::invalid_argument);
  std::ofstream(dir.file("other.csv")) << "controller,scenario\n" << row(0);
  try {
    finished_runs({dir.file("other.csv")}, 4);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("other.csv:1: expected the campaign summary header"),
              std::string::npos)
        << e.what();
  }
}

// A journal far out of run order (one slow run while the others finish) is sorted in pieces
// and the pieces merged in passes: the same summary as from an ordered file, whatever the
// heap size and fan-in.
TEST(CampaignMerge, AJournalOutOfOrderIsSortedInPiecesToTheSameSummary) {
  flexid::test::TempDir dir;
  std::vector<std::size_t> shuffled(1000);
  for (std::size_t i = 0; i < shuffled.size(); ++i) shuffled[i] = (i * 389) % 1000;  // a cycle
  std::vector<std::size_t> ordered(1000);
  for (std::size_t i = 0; i < ordered.size(); ++i) ordered[i] = i;
  const auto j = write_rows(dir, "journal.csv", shuffled);
  const auto sorted = write_rows(dir, "sorted.csv", ordered);
  CampaignMergeOptions o;
  o.runs_total = 1000;
  for (const std::size_t chunk : {1, 7, 64, 100000}) {
    o.sort_chunk_rows = chunk;
    o.merge_fan_in = chunk < 10 ? 3 : 64;  // hundreds of pieces, merged three at a time
    const std::string out = dir.file("out" + std::to_string(chunk) + ".csv");
    const CampaignMerge m = merge_campaign_rows({j}, out, o, false);
    EXPECT_EQ(m.rows, 1000u);
    EXPECT_EQ(m.missing, 0u);
    EXPECT_EQ(slurp_file(out), slurp_file(sorted)) << chunk;
  }
  // The pieces are temporary: only the inputs and the outputs remain.
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 6u);
}

// The merge streams: its peak memory does not grow with the number of rows (measured in a child
// process by its maximum resident set size, 20 000 rows against 400 000).
TEST(CampaignMerge, PeakMemoryDoesNotGrowWithTheNumberOfRows) {
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer keeps freed memory resident (its quarantine, 256 MB): the peak resident
  // size then measures the allocations made, not the memory held. Release builds measure it.
  GTEST_SKIP() << "peak RSS is not the merge's memory under AddressSanitizer";
#endif
  flexid::test::TempDir dir;
  const auto peak_kib = [&](std::size_t n) -> long {
    // Two journals of interleaved runs, each slightly out of order (as two threads write).
    std::ofstream a(dir.file("a.csv")), b(dir.file("b.csv"));
    a << campaign_summary_header();
    b << campaign_summary_header();
    for (std::size_t i = 0; i < n; i += 4) {
      a << row(i + 2) << row(i);
      b << row(i + 3) << row(i + 1);
    }
    a.close();
    b.close();
    const pid_t child = fork();
    if (child == 0) {
      CampaignMergeOptions o;
      o.runs_total = n;
      o.sort_chunk_rows = 4096;
      const CampaignMerge m =
          merge_campaign_rows({dir.file("a.csv"), dir.file("b.csv")}, dir.file("out.csv"), o, true);
      _exit(m.rows == n ? 0 : 1);
    }
    int status = 0;
    struct rusage usage {};
    wait4(child, &status, 0, &usage);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << n;
    return usage.ru_maxrss;
  };
  const long few = peak_kib(20000), many = peak_kib(400000);
  // 380 000 more rows of ~60 bytes would be ~22 MB if held (measured: ~0.2 MB more).
  EXPECT_LT(many - few, 1024) << few << " KiB vs " << many << " KiB";
  RecordProperty("peak_kib_20000_rows", static_cast<int>(few));
  RecordProperty("peak_kib_400000_rows", static_cast<int>(many));
}

TEST(CampaignShards, CampaignStateRoundTripsThroughItsYaml) {
  flexid::test::TempDir dir;
  const CampaignState s{.scenario_file = "x.yaml",
                        .scenario_sha256 = "abc",
                        .runs_total = 1000000,
                        .shard = "2/64",
                        .runs_finished = 999,
                        .runs_failed = 3,
                        .missing_runs = "1-63, 65"};
  std::ofstream(dir.file("campaign.yaml")) << campaign_state_yaml(s);
  const CampaignState r = read_campaign_state(dir.path().string());
  EXPECT_EQ(r.scenario_file, s.scenario_file);
  EXPECT_EQ(r.scenario_sha256, s.scenario_sha256);
  EXPECT_EQ(r.runs_total, s.runs_total);
  EXPECT_EQ(r.shard, s.shard);
  EXPECT_EQ(r.runs_finished, s.runs_finished);
  EXPECT_EQ(r.runs_failed, s.runs_failed);
  EXPECT_EQ(r.missing_runs, s.missing_runs);
  std::ofstream(dir.file("campaign.yaml")) << "scenario_file: a\nscenario_sha256: b\n"
                                           << "runs_total: 4\nshard: \"5/3\"\n";
  EXPECT_THROW(read_campaign_state(dir.path().string()), std::invalid_argument);
}

// A run that throws (here: its log file exists and would be overwritten) is reported through
// on_error and the campaign goes on; the others are returned.
TEST(RunScenarios, ARunThatThrowsIsReportedAndTheOthersAreKept) {
  flexid::test::TempDir dir;
  const ScenarioFile f = small();
  ScenarioRunOptions o;
  o.jobs = 2;
  o.backend = "sim:fast";
  o.log_dir = dir.path().string();
  std::ofstream(dir.file("joint-noisy-1.csv")) << "a user's file\n";
  std::vector<std::pair<std::size_t, std::string>> errors;
  o.on_error = [&](std::size_t run, const std::string& e) { errors.emplace_back(run, e); };
  const auto r = run_scenarios(f, o);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].first, 2u);
  EXPECT_NE(errors[0].second.find("joint x noisy #1 (run 2)"), std::string::npos)
      << errors[0].second;
  ASSERT_EQ(r.size(), scenario_run_count(f) - 1);
  for (std::size_t i = 0; i < r.size(); ++i) EXPECT_EQ(r[i].run_index, i < 2 ? i : i + 1);
  EXPECT_EQ(slurp_file(dir.file("joint-noisy-1.csv")), "a user's file\n");
  // Without on_error the first such error is thrown once the others are done.
  std::filesystem::remove_all(dir.file("joint-nominal-0.csv"));
  o.on_error = nullptr;
  o.overwrite_logs = false;
  EXPECT_THROW(run_scenarios(f, o), std::invalid_argument);
}

// keep_results off: nothing is returned, every row reaches on_result once.
TEST(RunScenarios, StreamedResultsReachOnResultOnceEachAndAreNotKept) {
  const ScenarioFile f = small();
  ScenarioRunOptions o;
  o.jobs = 2;
  const std::string kept = scenario_summary_csv(run_scenarios(f, o));
  o.keep_results = false;
  std::vector<ScenarioResult> seen;
  o.on_result = [&](const ScenarioResult& r, std::size_t, std::size_t) { seen.push_back(r); };
  EXPECT_TRUE(run_scenarios(f, o).empty());
  std::sort(seen.begin(), seen.end(),
            [](const auto& a, const auto& b) { return a.run_index < b.run_index; });
  EXPECT_EQ(scenario_summary_csv(seen), kept);
}

}  // namespace
}  // namespace flexid::studies
