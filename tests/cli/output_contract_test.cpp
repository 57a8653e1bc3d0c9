// The output half of docs/cli.md on every command: --quiet, --verbose and --format json exist
// everywhere and mean the same; the JSON document carries the numbers the files and the
// libraries give (checked against them, not against the text output); SIGINT stops identify,
// refine, scenarios (also on a udp rig) and the pipeline with exit 3 and keeps what was done.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/params.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::slurp;
using flexid::test::TempDir;
using nlohmann::json;

const std::string kData = std::string(FLEXID_SOURCE_DIR) + "/datasets/";

using flexid::test::leaf_commands;
using flexid::test::subcommands_of;

// stdout only (stderr discarded), parsed as one JSON document.
json json_of(const std::string& args, int* exit_code = nullptr) {
  const auto r = flexid::test::run_shell(std::string(FLEXID_BINARY) + " " + args, false);
  if (exit_code) *exit_code = r.exit_code;
  try {
    return json::parse(r.output);
  } catch (const std::exception& e) {
    ADD_FAILURE() << args << ": stdout is not one JSON document (" << e.what() << "):\n"
                  << r.output;
    return json::object();
  }
}

TEST(OutputContract, EveryCommandHasQuietVerboseAndFormatJson) {
  const auto leaves = leaf_commands();
  ASSERT_GE(leaves.size(), 15u);
  for (const auto& c : leaves) {
    const auto r = run_flexid(c + " --help");
    for (const char* option : {"-q,--quiet", "-v,--verbose", "--format"}) {
      EXPECT_NE(r.output.find(option), std::string::npos) << c << " lacks " << option;
    }
    EXPECT_NE(r.output.find("json"), std::string::npos) << c << ": --format without json";
  }
}

// Every command answers a usage error with the envelope too, with the process's exit code.
TEST(OutputContract, EveryCommandAnswersAUsageErrorWithAJsonEnvelopeUnderFormatJson) {
  for (const auto& c : leaf_commands()) {
    int code = -1;
    const json j = json_of(c + " --format json --no-such-option 1", &code);
    EXPECT_EQ(code, 2) << c;
    EXPECT_EQ(j.value("exit_code", -1), 2) << c << ": " << j.dump();
    EXPECT_EQ(j.value("command", std::string()), c) << j.dump();
    EXPECT_NE(j.value("error", std::string()).find("--no-such-option"), std::string::npos)
        << j.dump();
  }
}

// The fit in the JSON is the model written to --out (the one model file), number for number.
TEST(OutputContract, IdentifyJsonCarriesTheWrittenModelsPolynomialsAndFit) {
  TempDir dir;
  int code = -1;
  const json j = json_of("identify arx " + kData + "ist-prbs.csv --orders 4,4,1 --out " +
                             dir.file("arx.yaml") + " --format json",
                         &code);
  ASSERT_EQ(code, 0) << j.dump();
  EXPECT_EQ(j["command"], "identify");
  EXPECT_EQ(j["wrote"], json::array({dir.file("arx.yaml")}));
  const auto file = flexid::datasets::load_model_file(dir.file("arx.yaml"));
  const auto& m = file.polynomial;
  ASSERT_EQ(m.na(), 4);
  const json& r = j["result"];
  ASSERT_EQ(r["model"]["a"].size(), static_cast<std::size_t>(m.a.size()));
  for (Eigen::Index i = 0; i < m.a.size(); ++i) {
    EXPECT_NEAR(r["model"]["a"][i].get<double>(), m.a(i), 1e-12 * (1 + std::abs(m.a(i))));
  }
  for (Eigen::Index i = 0; i < m.b.size(); ++i) {
    EXPECT_NEAR(r["model"]["b"][i].get<double>(), m.b(i), 1e-12 * (1 + std::abs(m.b(i))));
  }
  EXPECT_EQ(r["model"]["na"], 4);
  EXPECT_EQ(r["model"]["nk"], 1);
  EXPECT_EQ(r["output"], "tip_m");
  EXPECT_EQ(r["termination"], "direct");
  EXPECT_NEAR(r["simulation_fit"]["percent"].get<double>(), file.fit_percent, 1e-6);
  const auto log = flexid::datasets::read_log(kData + "ist-prbs.csv");
  EXPECT_EQ(r["sample_period_s"].get<double>(), log.sample_period_s());
}

// The physical model's figures against closed forms: EI = E b h^3 / 12 (bending in the thin
// direction), rho A = rho b h, and the modes of the FE model.
TEST(OutputContract, ModelJsonGivesTheBeamsClosedFormRigidityAndTheFiniteElementModes) {
  const json j = json_of("model --preset ist-rig --elements 2 --format json");
  const auto p = flexid::model::preset("ist-rig");
  const double ei = p.youngs_modulus_pa * p.beam_height_m * std::pow(p.beam_width_m, 3) / 12.0;
  const json& r = j["result"];
  EXPECT_NEAR(r["flexural_rigidity_Nm2"].get<double>(), ei, 1e-12 * ei);
  EXPECT_NEAR(r["mass_per_length_kg_m"].get<double>(),
              p.beam_density_kg_m3 * p.beam_width_m * p.beam_height_m, 1e-15);
  const flexid::model::FlexibleLinkModel link(p, 2);
  const Eigen::VectorXd w = link.natural_frequencies_rad_s();
  ASSERT_EQ(r["natural_frequencies_rad_s"].size(), static_cast<std::size_t>(w.size()));
  for (Eigen::Index i = 0; i < w.size(); ++i) {
    EXPECT_NEAR(r["natural_frequencies_rad_s"][i].get<double>(), w(i), 1e-9 * w(i));
  }
  EXPECT_TRUE(r["dc_gain"].is_null());  // the free hub integrates: infinite, null in JSON
}

TEST(OutputContract, SimulateAndDesignJsonNameTheFilesTheyWroteAndTheirFigures) {
  TempDir dir;
  json j = json_of("simulate --input step:amplitude=0.05 --duration 0.5 --out " +
                   dir.file("s.csv") + " --format json");
  EXPECT_EQ(j["wrote"], json::array({dir.file("s.csv"), dir.file("s.yaml")}));
  const auto log = flexid::datasets::read_log(dir.file("s.csv"));
  EXPECT_EQ(j["result"]["samples"].get<long>(), static_cast<long>(log.samples()));
  const double max_torque = log.column("torque_Nm").cwiseAbs().maxCoeff();
  EXPECT_NEAR(j["result"]["max_abs_torque_Nm"].get<double>(), max_torque, 1e-9);
  j = json_of("design inversion --preset ist --yf -0.35 --tf 2.7 --out " + dir.file("c.yaml") +
              " --format json");
  EXPECT_EQ(j["exit_code"], 0);
  EXPECT_EQ(j["result"]["plan"]["yf_m"], -0.35);
  EXPECT_EQ(j["result"]["plan"]["tf_s"], 2.7);
  EXPECT_GT(j["result"]["plan"]["table_samples"].get<int>(), 2700);
  EXPECT_EQ(j["wrote"], json::array({dir.file("c.yaml")}));
}

TEST(OutputContract, QuietLeavesStdoutEmptyAndStillReportsErrors) {
  TempDir dir;
  auto r = run_flexid("simulate --input step:amplitude=0.05 --duration 0.5 --out " +
                      dir.file("s.csv") + " -q");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.output, "");
  EXPECT_TRUE(std::filesystem::exists(dir.file("s.csv")));
  r = run_flexid("identify arx " + kData + "ist-prbs.csv --quiet");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.output, "");
  r = run_flexid("identify arx " + dir.file("missing.csv") + " --quiet");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("missing.csv"), std::string::npos) << r.output;
}

TEST(OutputContract, VerboseShowsTheOptionsInEffectWithTheirDefaultsAndTheExitTime) {
  const auto r = run_flexid("identify arx " + kData + "ist-prbs.csv --verbose");
  EXPECT_NE(r.output.find("flexid identify: options in effect:"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("max-iterations=1000"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("input=\"torque_Nm\""), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("flexid: exit 0 after"), std::string::npos) << r.output;
  EXPECT_EQ(run_flexid("identify arx " + kData + "ist-prbs.csv -q -v").exit_code, 2);
}

// Seen: identify defaulted to tip_m, which only a simulated log has. A log with the rig's own
// columns is identified to the encoder angle, as if --output joint_angle_rad had been given.
TEST(OutputContract, IdentifyDefaultsToTheJointAngleOnALogWithoutTheSimulatedTip) {
  TempDir dir;
  const auto log = flexid::datasets::read_log(kData + "ist-prbs.csv");
  {
    std::ofstream f(dir.file("rig.txt"));
    f.precision(17);
    const Eigen::VectorXd u = log.column("torque_Nm"), y = log.column("joint_angle_rad");
    for (Eigen::Index k = 0; k < u.size(); ++k) f << u(k) << " " << y(k) << "\n";
  }
  const std::string plain = "identify arx " + dir.file("rig.txt") +
                            " --columns torque_Nm,joint_angle_rad --ts " +
                            std::to_string(log.sample_period_s()) + " --format json";
  int code = -1;
  const json by_default = json_of(plain, &code);
  ASSERT_EQ(code, 0) << by_default.dump();
  EXPECT_EQ(by_default["result"]["output"], "joint_angle_rad");
  const json explicit_output = json_of(plain + " --output joint_angle_rad");
  EXPECT_EQ(by_default["result"]["model"], explicit_output["result"]["model"]);
  const auto r = run_flexid(plain.substr(0, plain.size() - 14));
  EXPECT_NE(r.output.find("has no tip_m: output joint_angle_rad"), std::string::npos) << r.output;
}

// Seen: `refine --bound EI=0.3:0.4` was refused against a start of 2.09e11 (EI was E in Pa).
TEST(OutputContract, RefineTakesEiAndRhoABoundsInTheUnitsItPrints) {
  TempDir dir;
  int code = -1;
  const json j =
      json_of("refine " + kData + "ist-step-identification.csv --free EI,rhoA " +
                  "--bound EI=0.3:0.4 --bound rhoA=0.1:0.2 --max-iterations 3 " + "--format json",
              &code);
  ASSERT_EQ(code, 0) << j.dump();
  const json& params = j["result"]["parameters"];
  ASSERT_EQ(params.size(), 2u);
  EXPECT_EQ(params[0]["name"], "EI");
  EXPECT_EQ(params[0]["unit"], "N m^2");
  EXPECT_NEAR(params[0]["start"].get<double>(),
              flexid::model::preset("ist-rig").flexural_rigidity_n_m2(), 1e-12);
  EXPECT_GE(params[0]["value"].get<double>(), 0.3);
  EXPECT_LE(params[0]["value"].get<double>(), 0.4);
  EXPECT_EQ(params[1]["unit"], "kg/m");
  const auto r = run_flexid("refine " + kData + "ist-step-identification.csv --free " +
                            "youngs_modulus_pa --max-iterations 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("refined as EI"), std::string::npos) << r.output;
}

// Runs flexid in the background and sends SIGINT once `ready` appears in its output (or after
// the timeout); returns the exit code (-1: killed by the signal) and the output.
struct Interrupted {
  int exit_code = -1;
  std::string output;
};
Interrupted interrupt_when(const std::vector<std::string>& args, const std::string& ready,
                           const TempDir& dir, double delay_s = 0.0, double timeout_s = 20.0) {
  const std::string out = dir.file("interrupted.txt");
  const pid_t pid = flexid::test::spawn_flexid(args, out);
  Interrupted r;
  if (pid <= 0) return r;
  const auto t0 = std::chrono::steady_clock::now();
  while (slurp(out).find(ready) == std::string::npos &&
         std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(timeout_s)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(delay_s));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.output = slurp(out);
  return r;
}

// Seen: Ctrl-C in refine kept nothing although Ceres had a best estimate.
TEST(Interruption, RefineWritesItsBestEstimateMarkedInterruptedAndExitsThree) {
  TempDir dir;
  const Interrupted r = interrupt_when(
      {"refine", kData + "ist-step-identification.csv", kData + "ist-prbs.csv", "--preset",
       "ist-rig", "--free", "EI,rhoA,hub_inertia,zeta1,zeta2,viscous_friction,coulomb_friction",
       "--threads", "1", "--max-iterations", "200", "--out", dir.file("refined.yaml")},
      "iteration   1", dir);
  ASSERT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("interrupted"), std::string::npos) << r.output;
  const auto f = flexid::datasets::load_model_file(dir.file("refined.yaml"));
  bool marked = false;
  for (const auto& w : f.warnings) marked = marked || w.find("interrupted") != std::string::npos;
  EXPECT_TRUE(marked) << "the file does not say it is not converged";
  EXPECT_EQ(f.estimate.values.size(), 7);
}

// Scenarios interrupted: the finished rows are written; a run on a udp rig in progress stops
// with its torque ramped to zero by the host (the emulator's watchdog never trips).
TEST(Interruption, ScenariosOnAUdpRigRampTheTorqueToZeroAndKeepTheFinishedRows) {
  TempDir dir;
  std::ofstream(dir.file("s.yaml")) << R"(
name: long-udp
task: {yf_m: -0.3, tf_s: 4, duration_s: 20}
controllers: {torque: {type: inversion}}
scenarios: {nominal: {}}
limits: {rms_error_m: 0.05}
)";
  const int port = 40000 + static_cast<int>((getpid() + 7) % 20000);
  const std::string key = flexid::test::make_rig_key(dir.file("rig.key"));
  const pid_t emu =
      flexid::test::spawn_flexid({"rig-emulator", "--listen", "127.0.0.1:" + std::to_string(port),
                                  "--watchdog-ms", "200", "--key", key},
                                 dir.file("emu.txt"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const Interrupted r = interrupt_when(
      {"scenarios", "run", dir.file("s.yaml"), "--backend",
       "udp://127.0.0.1:" + std::to_string(port), "--key", key, "--torque-limit", "100",
       "--rate-limit", "1e7", "--sensor-timeout", "200", "--no-realtime", "--out", dir.file("udp")},
      "through the rig loop", dir, 2.5);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(emu, SIGTERM);
  waitpid(emu, nullptr, 0);
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("interrupted after 0 of 1 run(s)"), std::string::npos) << r.output;
  const std::string csv = slurp(dir.file("udp/summary.csv"));
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1) << csv;  // the header: no run finished
  const auto log = flexid::datasets::read_log(dir.file("udp/logs/torque-nominal-0.csv"),
                                              {.allow_missing_samples = true});
  const Eigen::VectorXd tau = log.column("torque_Nm");  // applied (the command is torque_cmd)
  ASSERT_GT(tau.size(), 400);
  // Interrupted mid-motion (t ~ 2 s of a 4 s move): torque was applied, and the host took it
  // to zero before it let go.
  EXPECT_GT(tau.tail(400).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_EQ(tau(tau.size() - 1), 0.0) << "the last command of the ramp";
  const std::string emu_out = slurp(dir.file("emu.txt"));
  EXPECT_NE(emu_out.find(" 0 watchdog trips"), std::string::npos) << emu_out;
}

TEST(Interruption, PipelineStopsInAStageKeepsTheDoneStagesAndExitsThree) {
  TempDir dir;
  const Interrupted r =
      interrupt_when({"pipeline", "--out", dir.file("p"), "--quick", "--jobs", "1"}, "[3/", dir);
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("pipeline: interrupted in stage"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir.file("p/models/nominal.yaml")));
  EXPECT_TRUE(std::filesystem::exists(dir.file("p/commands.sh")));
}

}  // namespace

namespace {

// The completion script, loaded in bash, completes commands, subcommands, options and the
// choices of an option's value from the parser's own definitions.
std::string bash_complete(const std::string& script, const std::string& words, int cword) {
  const auto r = flexid::test::run_shell("bash -c 'source " + script + "; COMP_WORDS=(" + words +
                                         "); COMP_CWORD=" + std::to_string(cword) +
                                         "; _flexid; printf \"%s\\n\" \"${COMPREPLY[@]}\"'");
  return r.output;
}

TEST(Completion, TheBashScriptLoadsAndCompletesCommandsOptionsAndChoices) {
  TempDir dir;
  const auto gen = run_flexid("completion bash > " + dir.file("flexid.bash"));
  ASSERT_EQ(gen.exit_code, 0) << gen.output;
  const std::string script = dir.file("flexid.bash");
  EXPECT_EQ(bash_complete(script, "flexid ide", 1), "identify\n");
  EXPECT_EQ(bash_complete(script, "flexid design pf-", 2), "pf-imc\npf-normal\n");
  const std::string identify = bash_complete(script, "flexid identify \"\"", 2);
  for (const char* w : {"--orders\n", "--max-iterations\n", "--quiet\n", "armax\n", "oe\n"}) {
    EXPECT_NE(identify.find(w), std::string::npos) << w << " not in:\n" << identify;
  }
  EXPECT_EQ(bash_complete(script, "flexid rig run --format \"\"", 4), "text\njson\n");
  EXPECT_EQ(bash_complete(script, "flexid scenarios run --job", 3), "--jobs\n");
}

// Every leaf command and each of its options is in the zsh script and the man page; zsh parses
// the script and groff formats the page without an error.
TEST(Completion, TheZshScriptAndTheManPageHaveEveryCommandAndOption) {
  TempDir dir;
  ASSERT_EQ(run_flexid("completion zsh > " + dir.file("_flexid")).exit_code, 0);
  ASSERT_EQ(run_flexid("man > " + dir.file("flexid.1")).exit_code, 0);
  const std::string zsh = slurp(dir.file("_flexid")), man = slurp(dir.file("flexid.1"));
  EXPECT_EQ(flexid::test::run_shell("zsh -n " + dir.file("_flexid")).exit_code, 0);
  const auto groff = flexid::test::run_shell("groff -man -Tutf8 -z " + dir.file("flexid.1"));
  EXPECT_EQ(groff.exit_code, 0) << groff.output;
  EXPECT_EQ(groff.output.find("error"), std::string::npos) << groff.output;
  const std::regex option("^  (-[a-z], )?(--[a-z][a-z0-9-]*)");
  for (const auto& c : leaf_commands()) {
    std::string escaped;
    for (char ch : c) escaped += ch == '-' ? std::string("\\-") : std::string(1, ch);
    EXPECT_NE(man.find(".SS \"flexid " + escaped + "\""), std::string::npos) << c;
    EXPECT_NE(zsh.find("(\"" + c + "\")"), std::string::npos) << c;
    std::istringstream help(run_flexid(c + " --help").output);
    for (std::string line; std::getline(help, line);) {
      std::smatch m;
      if (!std::regex_search(line, m, option)) continue;
      const std::string name = m[2];
      std::string roff_name;
      for (char ch : name) roff_name += ch == '-' ? std::string("\\-") : std::string(1, ch);
      EXPECT_NE(man.find("\\fB" + roff_name + "\\fR"), std::string::npos) << c << " " << name;
      EXPECT_NE(zsh.find("'" + name + "["), std::string::npos) << c << " " << name;
    }
  }
}

}  // namespace
