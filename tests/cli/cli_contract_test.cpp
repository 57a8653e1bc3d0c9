// The command-line contract of docs/cli.md, checked on every subcommand the binary has: help
// exits 0, an unknown command or option and a missing argument exit 2 naming what was wrong,
// and each kind of outcome has its own exit code.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <regex>
#include <sstream>
#include <thread>

#include "cli_runner.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::TempDir;

using flexid::test::leaf_commands;
using flexid::test::subcommands_of;

// Runs `flexid args` with its output to a file, sends SIGINT after 1.5 s and waits for it.
struct Interrupted {
  int exit_code = -1;  ///< -1: did not exit normally
  std::string output;
};
Interrupted interrupt_after_1500_ms(const std::vector<std::string>& args, const TempDir& dir) {
  const pid_t pid = flexid::test::spawn_flexid(args, dir.file("out.txt"));
  Interrupted r;
  if (pid <= 0) return r;
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.output = flexid::test::slurp(dir.file("out.txt"));
  return r;
}

TEST(CliContract, EveryCommandHasHelpThatExitsZero) {
  const auto leaves = leaf_commands();
  ASSERT_GE(leaves.size(), 15u);  // design, greybox, identify, ..., rig run, report model, ...
  for (const auto& c : leaves) {
    const auto r = run_flexid(c + " --help");
    EXPECT_EQ(r.exit_code, 0) << c << "\n" << r.output;
    EXPECT_NE(r.output.find("Usage:"), std::string::npos) << c;
  }
}

TEST(CliContract, AnUnknownOptionOnAnyCommandExitsTwoNamingIt) {
  for (const auto& c : leaf_commands()) {
    const auto r = run_flexid(c + " --no-such-option 1");
    EXPECT_EQ(r.exit_code, 2) << c << "\n" << r.output;
    EXPECT_NE(r.output.find("--no-such-option"), std::string::npos) << c << "\n" << r.output;
  }
}

// Seen: "A subcommand is required", exit 106.
TEST(CliContract, AnUnknownCommandIsNamedAndExitsTwo) {
  const auto r = run_flexid("identfy --method arx");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown command 'identfy'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("identify"), std::string::npos) << r.output;  // the list of commands
  EXPECT_EQ(run_flexid("").exit_code, 2);
}

// Seen: usage errors exited 105/106/109 while other bad input exited 2.
TEST(CliContract, AMissingRequiredOptionOrBadValueExitsTwo) {
  auto r = run_flexid("identify");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  r = run_flexid("simulate --duration fast --out x.csv");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--duration"), std::string::npos) << r.output;
  EXPECT_EQ(run_flexid("--version").exit_code, 0);
}

// A campaign whose runs exceed their limits ran: exit 1, with the summary written.
TEST(CliContract, ScenariosWithRunsOverTheirLimitsExitOneAndKeepTheSummary) {
  TempDir dir;
  const auto r = run_flexid("scenarios run " + std::string(FLEXID_SOURCE_DIR) +
                            "/scenarios/seed-validation.yaml --out " + dir.file("sc"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("run(s) failed their limits"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir.file("sc/summary.csv")));
}

// Seen: scenarios output was block-buffered when piped, so `| tee` showed nothing until the end
// and Ctrl-C lost the table. With stdout to a file (not a terminal), the lines printed before
// an interruption must be in the file: a paced campaign (5 s runs) interrupted after a second.
TEST(CliContract, StdoutReachesAFileLineByLineSoAnInterruptionLosesNoPrintedLine) {
  TempDir dir;
  const Interrupted r = interrupt_after_1500_ms(
      {"scenarios", "run", std::string(FLEXID_SOURCE_DIR) + "/scenarios/seed-validation.yaml",
       "--backend", "sim", "--no-realtime", "--out", dir.file("sc")},
      dir);
  const std::string& out = r.output;
  EXPECT_NE(out.find("2 controller(s) x 6 scenario(s) = 20 run(s)"), std::string::npos) << out;
  EXPECT_NE(out.find("through the rig loop on sim"), std::string::npos) << out;
}

// Seen: `model --params` said "see `flexid model --help`" in `flexid model --help`.
TEST(CliContract, NoHelpTextSendsTheReaderToItself) {
  for (const auto& c : leaf_commands()) {
    const auto r = run_flexid(c + " --help");
    EXPECT_EQ(r.output.find("`flexid " + c + " --help`"), std::string::npos) << c << "\n"
                                                                             << r.output;
  }
}

// Seen: summaries went to stdout for identify/greybox/validate/report but to stderr for simulate
// and design. Results go to stdout: with stderr discarded the summary is still there.
TEST(CliContract, SimulateAndDesignPrintTheirSummariesOnStdout) {
  TempDir dir;
  auto r = run_flexid("simulate --input step:amplitude=0.05 --duration 0.5 --out " +
                      dir.file("s.csv") + " 2>/dev/null | cat");
  EXPECT_NE(r.output.find("wrote " + dir.file("s.csv")), std::string::npos) << r.output;
  r = run_flexid("design inversion --preset ist --yf -0.35 --tf 2.7 --out " + dir.file("c.yaml") +
                 " 2>/dev/null | cat");
  EXPECT_NE(r.output.find("plan: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("wrote " + dir.file("c.yaml")), std::string::npos) << r.output;
}

// Seen: the default preset was ist for two commands and ist-rig for the rest.
TEST(CliContract, EveryCommandWithAPresetDefaultsToTheSameOne) {
  int with_preset = 0;
  const std::regex preset_default("--preset TEXT=([a-z-]+)");
  for (const auto& c : leaf_commands()) {
    const auto r = run_flexid(c + " --help");
    std::smatch m;
    if (!std::regex_search(r.output, m, preset_default)) continue;
    ++with_preset;
    EXPECT_EQ(m[1], "ist-rig") << c;
  }
  EXPECT_GE(with_preset, 4);  // model, simulate, refine, rig run/excite, rig-emulator
}

// Ctrl-C on a paced rig run: torque ramped to zero, the log kept, exit 3 (it was 0).
TEST(CliContract, AnInterruptedRigRunExitsThreeAndKeepsItsLog) {
  TempDir dir;
  const Interrupted r = interrupt_after_1500_ms(
      {"rig", "excite", "--backend", "sim", "--no-realtime", "--duration", "30", "--input",
       "sine:amplitude=0.01,frequency=1", "--out", dir.file("run.csv")},
      dir);
  const std::string& out = r.output;
  EXPECT_EQ(r.exit_code, 3) << out;
  EXPECT_NE(out.find("interrupted"), std::string::npos) << out;
  EXPECT_TRUE(std::filesystem::exists(dir.file("run.csv")));
}

// A safety trip on the (simulated) rig is a fault: exit 4, the log up to the trip kept.
TEST(CliContract, ARigRunStoppedByASafetyTripExitsFourAndKeepsTheLog) {
  TempDir dir;
  const auto r = run_flexid(
      "rig excite --backend sim:fast --no-realtime --duration 2 --input step:amplitude=1.5 "
      "--tip-limit 0.001 --skip-excitation-check --out " +
      dir.file("trip.csv"));
  EXPECT_EQ(r.exit_code, 4) << r.output;
  EXPECT_NE(r.output.find("tip deflection limit"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir.file("trip.csv")));
}

// The same experiment without the override: refused before anything is sent (usage error, no
// log), naming the predicted deflection and the limit.
TEST(CliContract, AnExcitationPredictedToTripTheRigIsRefusedBeforeTheArmMoves) {
  TempDir dir;
  const auto r = run_flexid(
      "rig excite --backend sim:fast --no-realtime --duration 2 --input step:amplitude=1.5 "
      "--tip-limit 0.001 --out " +
      dir.file("trip.csv"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("the tip deflection is predicted to reach"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("beyond the limit 0.001 m"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("Nothing was sent to the rig"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir.file("trip.csv")));
  const auto clamp = run_flexid(
      "rig excite --backend sim:fast --no-realtime --duration 1 --input step:amplitude=2.5 "
      "--out " +
      dir.file("clamp.csv"));
  EXPECT_EQ(clamp.exit_code, 2) << clamp.output;
  EXPECT_NE(clamp.output.find("peak torque 2.5 N m exceeds the torque limit 2 N m"),
            std::string::npos)
      << clamp.output;
}

}  // namespace
