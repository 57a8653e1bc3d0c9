// flexid scenarios run end to end: the summary CSV is the same for --jobs 1 and --jobs 2, and
// bad files fail before anything runs, naming the key.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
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
  EXPECT_EQ(a.rfind("controller,scenario,repetition,seed,rms_error_m,", 0), 0u);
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
      run_flexid("scenarios run " + dir.file("s.yaml") + " --resume " + dir.file("stopped"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("2 run(s) done, 4 to run"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[4/4]"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("[5/"), std::string::npos) << r.output;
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
