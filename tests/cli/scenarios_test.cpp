// flexid scenarios run end to end: the summary CSV is the same for --jobs 1 and --jobs 2, and
// bad files fail before anything runs, naming the key.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include "cli_runner.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::slurp;
using flexid::test::TempDir;

const char* kFile = R"(
name: cli-small
task:
  yf_m: -0.1
  tf_s: 0.5
  duration_s: 0.7
controllers:
  torque:
    type: inversion
  joint:
    type: inversion-joint
scenarios:
  nominal: {}
  noisy:
    measurement_noise:
      fraction: 0.01
    repetitions: 2
limits:
  rms_error_m: 0.05
monte_carlo:
  seed: 3
)";

TEST(ScenariosCli, JobsTwoWritesTheSameSummaryAsJobsOne) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << kFile;
  const auto r1 =
      run_flexid("scenarios run " + dir.file("s.yaml") + " --jobs 1 --out " + dir.file("one"));
  ASSERT_EQ(r1.exit_code, 0) << r1.output;
  const auto r2 =
      run_flexid("scenarios run " + dir.file("s.yaml") + " --jobs 2 --out " + dir.file("two"));
  ASSERT_EQ(r2.exit_code, 0) << r2.output;
  const std::string a = slurp(dir.file("one/summary.csv")), b = slurp(dir.file("two/summary.csv"));
  EXPECT_EQ(a, b);
  // Header + 2 controllers x (1 + 2) runs.
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), 7);
  EXPECT_EQ(a.rfind("run,controller,scenario,repetition,seed,rms_error_m,", 0), 0u);
  EXPECT_NE(a.find("\n5,joint,noisy,1,"), std::string::npos) << a;
}

// The same file through the rig loop against the emulator process on loopback: every run's
// log is kept under OUT/logs and the summary has every run (udp runs go one at a time).
// The torque-input inversion only: through udp the command of sample k acts from sample k + 1
// (one period of transport delay, as on a real target), and the joint-input inversion's fast
// PD is sensitive to it. Measured: with 1 % joint-angle noise it shakes the beam past the
// simulator's 0.1 L validity bound (17 mm RMS and a latched device fault, against 1 mm in
// process); under a parallel ctest, superseded packets made the pushed runs trip the 45 mm
// tip-deflection limit. Its 10 s loopback runs are in the soak test (rig_soak.cpp).
const char* kUdpFile = R"(
name: cli-udp
task:
  yf_m: -0.1
  tf_s: 0.5
  duration_s: 0.7
controllers:
  torque:
    type: inversion
scenarios:
  nominal: {}
  push:
    disturbance:
      start_s: 0.2
      end_s: 0.4
      torque_Nm: 0.02
    repetitions: 2
limits:
  rms_error_m: 0.05
monte_carlo:
  seed: 3
)";

TEST(ScenariosCli, RunsThroughTheRigLoopOnTheEmulatorAndKeepsEveryLog) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << kUdpFile;
  const int port = 40000 + static_cast<int>(getpid() % 20000);
  const std::string key = flexid::test::make_rig_key(dir.file("rig.key"));
  const pid_t emu =
      flexid::test::spawn_flexid({"rig-emulator", "--listen", "127.0.0.1:" + std::to_string(port),
                                  "--watchdog-ms", "200", "--key", key},
                                 dir.file("emu.txt"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  // Limits as in the in-process run (no host-side slew of the noisy commands), and a watchdog
  // that tolerates this shared machine's scheduling stalls.
  const auto r = run_flexid("scenarios run " + dir.file("s.yaml") +
                            " --backend udp://127.0.0.1:" + std::to_string(port) + " --key " + key +
                            " --torque-limit 100 --rate-limit 1e7" +
                            " --sensor-timeout 200 --settle 0.5 --out " + dir.file("udp"));
  kill(emu, SIGTERM);
  waitpid(emu, nullptr, 0);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string a = slurp(dir.file("udp/summary.csv"));
  EXPECT_EQ(std::count(a.begin(), a.end(), '\n'), 4) << a;
  EXPECT_EQ(a.find("fault"), std::string::npos) << a;
  int passed = 0;
  for (auto at = a.find(",pass,,ok"); at != std::string::npos; at = a.find(",pass,,ok", at + 1)) {
    ++passed;
  }
  EXPECT_EQ(passed, 3) << a;
  for (const char* log : {"torque-nominal-0.csv", "torque-push-1.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(dir.file(std::string("udp/logs/") + log))) << log;
  }
  EXPECT_NE(r.output.find("through the rig loop on udp://"), std::string::npos) << r.output;
}

TEST(ScenariosCli, UnknownControllerFailsBeforeAnythingRunsNamingTheKey) {
  TempDir dir;
  std::string text = kFile;
  text.replace(text.find("type: inversion\n"), 16, "type: inversio\n");
  std::ofstream(dir.file("bad.yaml")) << text;
  const auto r = run_flexid("scenarios run " + dir.file("bad.yaml") + " --out " + dir.file("out"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("controllers.torque.type"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.file("out")));
}

TEST(ScenariosCli, NegativeDurationAndMissingKeyFailNamingTheKey) {
  TempDir dir;
  std::string neg = kFile;
  neg.replace(neg.find("duration_s: 0.7"), 15, "duration_s: -2");
  std::ofstream(dir.file("neg.yaml")) << neg;
  auto r = run_flexid("scenarios run " + dir.file("neg.yaml") + " --out " + dir.file("out"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("task.duration_s"), std::string::npos) << r.output;
  std::string missing = kFile;
  missing.erase(missing.find("  yf_m: -0.1\n"), 13);
  std::ofstream(dir.file("missing.yaml")) << missing;
  r = run_flexid("scenarios run " + dir.file("missing.yaml") + " --out " + dir.file("out"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("task.yf_m"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.file("out")));
}

TEST(ScenariosCli, ABillionRepetitionsAreRefusedNamingTheKeyNotRunForever) {
  // `repetitions: 1000000000` was accepted (by --check too) as 2e9 runs.
  TempDir dir;
  for (const std::string what : {"scenarios.noisy.repetitions", "monte_carlo.repetitions"}) {
    std::string text = kFile;
    if (what == "monte_carlo.repetitions") {
      text.replace(text.find("  seed: 3\n"), 10, "  seed: 3\n  repetitions: 1000000000\n");
    } else {
      text.replace(text.find("    repetitions: 2\n"), 18, "    repetitions: 1000000000\n");
    }
    std::ofstream(dir.file("big.yaml")) << text;
    const auto r = run_flexid("scenarios run " + dir.file("big.yaml") + " --check");
    EXPECT_EQ(r.exit_code, 2) << what << "\n" << r.output;
    EXPECT_NE(r.output.find(what + ": must be in [1, 100000], got 1000000000"), std::string::npos)
        << r.output;
  }
}

}  // namespace

namespace {

// Shards run separately (as Slurm array tasks or GNU parallel would) and merged give the same
// summary as the whole campaign at once, byte for byte: each run's seed depends on its index.
TEST(ScenariosShards, ShardsMergedGiveTheWholeCampaignsSummaryByteForByte) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << kFile;
  ASSERT_EQ(
      run_flexid("scenarios run " + dir.file("s.yaml") + " --jobs 2 -q --out " + dir.file("whole"))
          .exit_code,
      0);
  std::string parts;
  for (int k = 1; k <= 3; ++k) {
    const std::string out = dir.file("shard" + std::to_string(k));
    const auto r = run_flexid("scenarios run " + dir.file("s.yaml") + " --jobs 1 --shard " +
                              std::to_string(k) + "/3 --out " + out);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("holds 2 of 6 run(s) of the campaign (shard " + std::to_string(k)),
              std::string::npos)
        << r.output;
    parts += " " + out;
  }
  const auto m = run_flexid("scenarios merge" + parts + " --out " + dir.file("merged"));
  ASSERT_EQ(m.exit_code, 0) << m.output;
  EXPECT_EQ(slurp(dir.file("merged/summary.csv")), slurp(dir.file("whole/summary.csv")));
  // More shards than runs: the empty shards merge too.
  parts.clear();
  for (int k = 1; k <= 8; ++k) {
    const std::string out = dir.file("s8-" + std::to_string(k));
    ASSERT_EQ(run_flexid("scenarios run " + dir.file("s.yaml") + " -q --shard " +
                         std::to_string(k) + "/8 --out " + out)
                  .exit_code,
              0);
    parts += " " + out;
  }
  ASSERT_EQ(run_flexid("scenarios merge" + parts + " --out " + dir.file("merged8")).exit_code, 0);
  EXPECT_EQ(slurp(dir.file("merged8/summary.csv")), slurp(dir.file("whole/summary.csv")));
}

TEST(ScenariosShards, MergeRefusesAnotherScenarioFilesShardAndMissingRunsNamingThem) {
  TempDir dir;
  std::string other = kFile;
  other.replace(other.find("seed: 3"), 7, "seed: 4");
  std::ofstream(dir.file("s.yaml")) << kFile;
  std::ofstream(dir.file("t.yaml")) << other;
  for (int k = 1; k <= 2; ++k) {
    ASSERT_EQ(run_flexid("scenarios run " + dir.file("s.yaml") + " -q --shard " +
                         std::to_string(k) + "/2 --out " + dir.file("s" + std::to_string(k)))
                  .exit_code,
              0);
  }
  ASSERT_EQ(
      run_flexid("scenarios run " + dir.file("t.yaml") + " -q --shard 2/2 --out " + dir.file("t2"))
          .exit_code,
      0);
  auto r = run_flexid("scenarios merge " + dir.file("s1") + " " + dir.file("t2") + " --out " +
                      dir.file("m"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("a shard of another scenario file"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(dir.file("t2")), std::string::npos) << r.output;
  r = run_flexid("scenarios merge " + dir.file("s1") + " --out " + dir.file("m"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("3 of 6 run(s) are in none of the directories: run 1, 3, 5"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.file("m/summary.csv")));
}

// A campaign that stopped early (Ctrl-C, a killed job) is continued with --resume: only the
// runs its campaign.yaml lacks run, and the summary becomes the whole campaign's.
TEST(ScenariosShards, ResumeRunsOnlyTheMissingRunsAndEndsWithTheWholeSummary) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << kFile;
  ASSERT_EQ(run_flexid("scenarios run " + dir.file("s.yaml") + " -q --out " + dir.file("whole"))
                .exit_code,
            0);
  // What an interrupted whole campaign leaves: runs 0 and 3 done (a shard's rows, relabelled).
  ASSERT_EQ(run_flexid("scenarios run " + dir.file("s.yaml") + " -q --shard 1/3 --out " +
                       dir.file("stopped"))
                .exit_code,
            0);
  std::string state = slurp(dir.file("stopped/campaign.yaml"));
  state.replace(state.find("shard: \"1/3\""), 12, "shard: \"\"");
  std::ofstream(dir.file("stopped/campaign.yaml")) << state;
  const auto r =
      run_flexid("scenarios run " + dir.file("s.yaml") + " -v --resume " + dir.file("stopped"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("2 run(s) done, 4 to run"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[4/4]"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("[5/"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("4/4 passed"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(dir.file("stopped/summary.csv")), slurp(dir.file("whole/summary.csv")));
  // Resuming with another scenario file is refused before anything runs.
  std::string other = kFile;
  other.replace(other.find("seed: 3"), 7, "seed: 5");
  std::ofstream(dir.file("t.yaml")) << other;
  const auto bad =
      run_flexid("scenarios run " + dir.file("t.yaml") + " --resume " + dir.file("stopped"));
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find("another scenario file"), std::string::npos) << bad.output;
}

}  // namespace

namespace {

// A campaign long enough to be stopped in the middle: 2 controllers x 601 runs of 3 s.
std::string long_campaign() {
  std::string text = kFile;
  text.replace(text.find("duration_s: 0.7"), 15, "duration_s: 3");
  text.replace(text.find("repetitions: 2"), 14, "repetitions: 300");
  return text;
}

std::size_t journal_rows(const std::string& dir) {
  std::size_t rows = 0;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/rows", ec)) {
    const std::string t = slurp(e.path().string());
    const auto lines = static_cast<std::size_t>(std::count(t.begin(), t.end(), '\n'));
    rows += lines > 0 ? lines - 1 : 0;
  }
  return rows;
}

// Waits until the campaign in dir has journaled at least `rows` rows (or 60 s pass).
bool wait_for_rows(const std::string& dir, std::size_t rows) {
  for (int i = 0; i < 6000; ++i) {
    if (journal_rows(dir) >= rows) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// Rows reach the journal as each run finishes: a campaign killed with SIGKILL (no handler, no
// merge) keeps every finished run, and --resume makes only the others, ending with the whole
// campaign's summary byte for byte.
TEST(ScenariosCampaign, AKilledCampaignKeepsItsFinishedRunsAndResumesToTheWholeSummary) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << long_campaign();
  ASSERT_EQ(
      run_flexid("scenarios run " + dir.file("s.yaml") + " -q --jobs 2 --out " + dir.file("whole"))
          .exit_code,
      0);
  const pid_t pid = flexid::test::spawn_flexid(
      {"scenarios", "run", dir.file("s.yaml"), "--jobs", "2", "--out", dir.file("killed")},
      dir.file("killed.txt"));
  ASSERT_TRUE(wait_for_rows(dir.file("killed"), 40));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the campaign ended before it could be killed";
  ASSERT_FALSE(std::filesystem::exists(dir.file("killed/summary.csv")));
  const std::size_t kept = journal_rows(dir.file("killed"));
  EXPECT_GE(kept, 40u);
  const auto r = run_flexid("scenarios run " + dir.file("s.yaml") + " --jobs 2 --resume " +
                            dir.file("killed"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("resuming " + dir.file("killed") + ": " + std::to_string(kept) +
                          " run(s) done, " + std::to_string(602 - kept) + " to run"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(slurp(dir.file("killed/summary.csv")), slurp(dir.file("whole/summary.csv")));
  EXPECT_EQ(slurp(dir.file("killed/campaign.yaml")), slurp(dir.file("whole/campaign.yaml")));
  EXPECT_FALSE(std::filesystem::exists(dir.file("killed/rows")));  // merged, then removed
}

// A run that cannot be made (here: its log would overwrite a file already there) is left out
// and named with its run number; every other row is kept, campaign.yaml lists the missing run,
// and --resume makes it once the cause is gone.
// The whole campaign on sim:fast in DIR/whole, and in DIR/out a user's file where run 3
// (joint x nominal #0) would write its log: that run cannot be made.
void whole_and_a_blocked_run(const TempDir& dir, const std::string& out) {
  std::ofstream(dir.file("s.yaml")) << kFile;
  ASSERT_EQ(run_flexid("scenarios run " + dir.file("s.yaml") + " -q --backend sim:fast --out " +
                       dir.file("whole"))
                .exit_code,
            0);
  std::filesystem::create_directories(dir.file(out + "/logs"));
  std::ofstream(dir.file(out + "/logs/joint-nominal-0.csv")) << "a user's file\n";
}

TEST(ScenariosCampaign, ARunThatCannotBeMadeIsNamedAndTheOthersAreKeptForResume) {
  TempDir dir;
  whole_and_a_blocked_run(dir, "c");
  auto r = run_flexid("scenarios run " + dir.file("s.yaml") + " --backend sim:fast --out " +
                      dir.file("c"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("1 run(s) could not be made; the 5 finished run(s) are in"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("joint x nominal #0 (run 3): refusing to overwrite existing file"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("holds 5 of 6 run(s) of the campaign; missing: run 3"), std::string::npos)
      << r.output;
  EXPECT_NE(slurp(dir.file("c/campaign.yaml")).find("missing_runs: \"3\""), std::string::npos);
  EXPECT_EQ(slurp(dir.file("c/logs/joint-nominal-0.csv")), "a user's file\n");
  std::filesystem::remove(dir.file("c/logs/joint-nominal-0.csv"));
  r = run_flexid("scenarios run " + dir.file("s.yaml") + " --backend sim:fast --resume " +
                 dir.file("c"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("5 run(s) done, 1 to run"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(dir.file("c/summary.csv")), slurp(dir.file("whole/summary.csv")));
}

// An --out that holds a campaign is never mixed into: continued with --resume, replaced with
// --force, else refused before anything runs.
TEST(ScenariosCampaign, AnOutputHoldingACampaignIsResumedOrReplacedNeverMixedInto) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << kFile;
  ASSERT_EQ(
      run_flexid("scenarios run " + dir.file("s.yaml") + " -q --out " + dir.file("o")).exit_code,
      0);
  const std::string before = slurp(dir.file("o/summary.csv"));
  auto r = run_flexid("scenarios run " + dir.file("s.yaml") + " --out " + dir.file("o"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find(dir.file("o") + " holds a campaign"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--resume " + dir.file("o") + "` continues it, --force replaces it"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(slurp(dir.file("o/summary.csv")), before);
  r = run_flexid("scenarios run " + dir.file("s.yaml") + " -q --force --out " + dir.file("o"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(dir.file("o/summary.csv")), before);
  // A resumed complete campaign runs nothing and keeps its rows.
  r = run_flexid("scenarios run " + dir.file("s.yaml") + " --resume " + dir.file("o"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("6 run(s) done, 0 to run"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(dir.file("o/summary.csv")), before);
}

// Progress: runs done / total, rate and ETA about once a second; off when stderr is not a
// terminal unless --progress.
TEST(ScenariosCampaign, ProgressGivesRunsDoneAndAnEtaAboutOnceASecond) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << long_campaign();
  const auto t0 = std::chrono::steady_clock::now();
  auto r = run_flexid("scenarios run " + dir.file("s.yaml") + " --jobs 1 --progress --out " +
                      dir.file("p"));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::regex line("scenarios: ([0-9]+)/602 runs \\([0-9]+ %\\), [0-9.e+]+ runs/s(, ETA )?");
  std::size_t lines = 0, last = 0;
  bool eta = false;
  for (std::sregex_iterator it(r.output.begin(), r.output.end(), line), end; it != end; ++it) {
    ++lines;
    const std::size_t done = std::stoul((*it)[1]);
    EXPECT_GE(done, last) << r.output;  // never goes back
    last = done;
    eta = eta || (*it)[2].matched;
  }
  EXPECT_GE(lines, 1u) << r.output;
  EXPECT_LE(static_cast<double>(lines), wall + 1.0) << r.output;
  EXPECT_TRUE(eta || lines == 0) << r.output;
  r = run_flexid("scenarios run " + dir.file("s.yaml") + " --jobs 2 --out " + dir.file("q"));
  EXPECT_EQ(r.output.find("/602 runs ("), std::string::npos) << "not a terminal: quiet";
}

}  // namespace

namespace {

#ifdef FLEXID_WITH_MPI
// `mpirun -n N flexid scenarios run FILE`: OpenMPI's launcher on localhost, oversubscribed
// beyond the 2 cores (and as root, as CI runs).
flexid::test::CommandResult mpirun(int ranks, const std::string& args) {
  std::string cmd = std::string(FLEXID_MPIEXEC) + " --oversubscribe -n " + std::to_string(ranks);
  if (geteuid() == 0) cmd += " --allow-run-as-root";
  return flexid::test::run_shell(cmd + " " + FLEXID_BINARY + " " + args);
}

// Ranks take every N-th run; rank 0 gathers the rows: the same summary as --jobs, byte for byte,
// at 1 rank, 4 ranks and more ranks than runs.
TEST(ScenariosMpi, RanksGiveTheSameSummaryAsJobsByteForByte) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << kFile;
  ASSERT_EQ(
      run_flexid("scenarios run " + dir.file("s.yaml") + " --jobs 2 -q --out " + dir.file("jobs"))
          .exit_code,
      0);
  for (const int n : {1, 4, 9}) {
    const std::string out = dir.file("mpi" + std::to_string(n));
    const auto r = mpirun(n, "scenarios run " + dir.file("s.yaml") + " --jobs 1 --out " + out);
    ASSERT_EQ(r.exit_code, 0) << n << " ranks:\n" << r.output;
    EXPECT_EQ(slurp(out + "/summary.csv"), slurp(dir.file("jobs/summary.csv"))) << n;
    if (n > 1) {
      EXPECT_NE(r.output.find("6/6 passed"), std::string::npos) << r.output;
      EXPECT_NE(r.output.find("on " + std::to_string(n) + " MPI ranks"), std::string::npos)
          << r.output;
    }
    // campaign.yaml as for the whole campaign: it merges and resumes like any other.
    EXPECT_EQ(slurp(out + "/campaign.yaml"), slurp(dir.file("jobs/campaign.yaml"))) << n;
  }
}

// Every rank journals its rows: a rank killed with SIGKILL ends the job (mpirun aborts the
// others), every finished run of every rank is kept, and --resume (here on 2 ranks) completes
// the campaign to the whole summary.
TEST(ScenariosMpi, ARankKilledWithSigkillThenResumeGivesTheWholeSummary) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << long_campaign();
  ASSERT_EQ(
      run_flexid("scenarios run " + dir.file("s.yaml") + " -q --jobs 2 --out " + dir.file("whole"))
          .exit_code,
      0);
  std::string cmd = std::string(FLEXID_MPIEXEC) + " --oversubscribe -n 3";
  if (geteuid() == 0) cmd += " --allow-run-as-root";
  cmd += std::string(" ") + FLEXID_BINARY + " scenarios run " + dir.file("s.yaml") +
         " --jobs 1 --out " + dir.file("k") + " > " + dir.file("mpirun.txt") + " 2>&1";
  const pid_t shell = fork();
  if (shell == 0) {
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  ASSERT_TRUE(wait_for_rows(dir.file("k"), 60));
  // One rank: a flexid process whose command line names this campaign's --out.
  pid_t rank = 0;
  for (const auto& e : std::filesystem::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = slurp(e.path().string() + "/cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.rfind(FLEXID_BINARY, 0) == 0 && cmdline.find(dir.file("k")) != std::string::npos) {
      rank = static_cast<pid_t>(std::stol(name));
      break;
    }
  }
  ASSERT_GT(rank, 0);
  kill(rank, SIGKILL);
  int status = 0;
  waitpid(shell, &status, 0);
  EXPECT_NE(WEXITSTATUS(status), 0) << slurp(dir.file("mpirun.txt"));
  const std::size_t kept = journal_rows(dir.file("k"));
  EXPECT_GE(kept, 60u);
  const auto r =
      mpirun(2, "scenarios run " + dir.file("s.yaml") + " --jobs 1 --resume " + dir.file("k"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find(std::to_string(kept) + " run(s) done"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(dir.file("k/summary.csv")), slurp(dir.file("whole/summary.csv")));
}

// A run that throws on one rank: the other ranks' and that rank's other rows are kept, rank 0
// names the rank and the run, and --resume makes the run.
TEST(ScenariosMpi, ARunThatThrowsOnOneRankKeepsEveryOtherRow) {
  TempDir dir;
  whole_and_a_blocked_run(dir, "m");
  // Two ranks: run 3 is rank 1's; rank 0 reports it and exits 2 after the merge.
  auto r = mpirun(2, "scenarios run " + dir.file("s.yaml") + " --jobs 1 --backend sim:fast " +
                         "--out " + dir.file("m"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("rank 1: joint x nominal #0 (run 3): refusing to overwrite"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("missing: run 3"), std::string::npos) << r.output;
  const std::string rows = slurp(dir.file("m/summary.csv"));
  EXPECT_EQ(std::count(rows.begin(), rows.end(), '\n'), 6) << rows;  // header + 5 runs
  std::filesystem::remove(dir.file("m/logs/joint-nominal-0.csv"));
  r = mpirun(3, "scenarios run " + dir.file("s.yaml") + " --jobs 1 --backend sim:fast --resume " +
                    dir.file("m"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(dir.file("m/summary.csv")), slurp(dir.file("whole/summary.csv")));
}

// One physical rig cannot serve several ranks at once.
TEST(ScenariosMpi, AUdpBackendUnderSeveralRanksIsRefused) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << kFile;
  const auto r = mpirun(2, "scenarios run " + dir.file("s.yaml") +
                               " --backend udp://127.0.0.1:5999 --insecure --out " + dir.file("u"));
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("one physical rig takes one run at a time"), std::string::npos)
      << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.file("u/summary.csv")));
}
#else
// Built without MPI: a launch under mpirun is refused with how to enable it.
TEST(ScenariosMpi, WithoutMpiALaunchByMpirunSaysHowToEnableIt) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << kFile;
  const auto r =
      flexid::test::run_shell("OMPI_COMM_WORLD_SIZE=2 " + std::string(FLEXID_BINARY) +
                              " scenarios run " + dir.file("s.yaml") + " --out " + dir.file("o"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("-DFLEXID_WITH_MPI=ON"), std::string::npos) << r.output;
}
#endif

}  // namespace
