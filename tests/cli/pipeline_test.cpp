#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/params.hpp"

namespace flexid {
namespace {

namespace fs = std::filesystem;
using test::run_flexid;

// The main job end to end on the shipped data (short rig runs), checked against independent
// facts: the refined parameters are those that generated the logs (preset ist-rig), the
// identified model fits its held-out data, the closed loop on the simulated rig reaches the
// planned tip position, and every output the README promises exists.
TEST(Pipeline, RunsEndToEndOnShippedDataAndProducesEveryOutput) {
  test::TempDir dir;
  const std::string out = dir.file("out");
  const auto r = run_flexid("pipeline --quick --jobs 2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;

  for (const char* f :
       {"model-report.html", "run-report.html", "commands.sh", "scenarios/summary.csv",
        "models/refined-params.yaml", "models/armax-joint.yaml",
        "controllers/inversion-torque.yaml", "controllers/inversion-joint.yaml",
        "controllers/pf-imc.yaml", "runs/inversion-torque.csv", "runs/inversion-joint.csv",
        "runs/pf-imc.csv"}) {
    EXPECT_TRUE(fs::exists(fs::path(out) / f)) << f << "\n" << r.output;
  }

  const model::PhysicalParams truth = model::preset("ist-rig");
  const model::PhysicalParams refined = datasets::load_params(out + "/models/refined-params.yaml");
  EXPECT_NEAR(refined.flexural_rigidity_n_m2(), truth.flexural_rigidity_n_m2(),
              0.01 * truth.flexural_rigidity_n_m2());
  EXPECT_NEAR(refined.hub_inertia_kg_m2, truth.hub_inertia_kg_m2, 0.02 * truth.hub_inertia_kg_m2);

  // The model report evaluates the joint-reference model with its own input.
  std::ifstream report(out + "/model-report.html");
  const std::string html((std::istreambuf_iterator<char>(report)),
                         std::istreambuf_iterator<char>());
  EXPECT_NE(html.find("input joint_ref_rad"), std::string::npos);

  // The seed's ch. 5 workflow: the joint-loop model is identified, a joint-input inversion is
  // designed from it and run; the torque-input controllers also come from the grey-box model.
  const datasets::ModelFile armax = datasets::load_model_file(out + "/models/armax-joint.yaml");
  EXPECT_GT(armax.fit_percent, 95.0);
  ASSERT_TRUE(armax.joint_loop);
  EXPECT_EQ(armax.joint_loop->kp_n_m_per_rad, 45.0);
  for (const char* c : {"armax-inversion-joint", "greybox-inversion-torque", "greybox-pf-imc",
                        "greybox-pf-normal"}) {
    EXPECT_TRUE(fs::exists(fs::path(out) / "controllers" / (std::string(c) + ".yaml"))) << c;
    EXPECT_TRUE(fs::exists(fs::path(out) / "runs" / (std::string(c) + ".csv"))) << c;
  }
  EXPECT_NE(r.output.find("design-armax-inversion-joint: from the identified joint-loop model"),
            std::string::npos)
      << r.output;
  const datasets::Dataset joint_run =
      datasets::read_log(out + "/runs/armax-inversion-joint.csv", {.jitter_tolerance = 0.5});
  const Eigen::VectorXd joint_tip = joint_run.column(datasets::columns::kTip);
  EXPECT_NEAR(joint_tip(joint_tip.size() - 1), -0.35, 0.02);

  // The torque-input inversion run ends near the planned yf = -0.35 m.
  const datasets::Dataset run =
      datasets::read_log(out + "/runs/inversion-torque.csv", {.jitter_tolerance = 0.5});
  const Eigen::VectorXd tip = run.column(datasets::columns::kTip);
  EXPECT_NEAR(tip(tip.size() - 1), -0.35, 0.02);

  // Re-running into the same folder needs --force: nothing is overwritten silently.
  const auto again = run_flexid("pipeline --quick --out " + out);
  EXPECT_NE(again.exit_code, 0);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
}

TEST(Pipeline, MissingDataFolderIsAClearError) {
  test::TempDir dir;
  const auto r = run_flexid("pipeline --data " + dir.file("nowhere") + " --out " + dir.file("o"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("nowhere"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--data"), std::string::npos) << r.output;
}

TEST(Pipeline, CommandsShQuotesHostilePathsSoTheShellRunsNothingInThem) {
  // --data folders whose names hold a backtick command and a newline (which the old quoting let
  // through: `./evil.sh` ran), and $( ), a quote and spaces: the commands.sh written when a stage
  // fails must hand them to flexid verbatim, never run them.
  test::TempDir dir;
  std::ofstream(dir.file("evil.sh")) << "#!/bin/sh\ntouch PWNED1\n";
  fs::permissions(dir.file("evil.sh"), fs::perms::owner_all);
  for (const std::string hostile : {"d`./evil.sh`\nx", "d$(touch PWNED2)'q y"}) {
    const fs::path data = fs::path(dir.file("")) / hostile;
    fs::create_directories(data);
    for (const char* f : {"ist-step-validation.csv", "ist-prbs.csv", "ist-joint-prbs-kp45.csv"}) {
      fs::copy_file(fs::path(FLEXID_SOURCE_DIR) / "datasets" / f, data / f);
    }
    std::ofstream(data / "ist-step-identification.csv") << "";  // the greybox stage fails on it
    const std::string out = dir.file("o") + std::to_string(hostile.size());
    const pid_t pid = test::spawn_flexid({"pipeline", "--data", data.string(), "--out", out},
                                         dir.file("pipeline.txt"));
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    EXPECT_NE(WEXITSTATUS(status), 0);
    std::ifstream in(out + "/commands.sh");
    ASSERT_TRUE(in) << test::slurp(dir.file("pipeline.txt"));
    std::string script((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_NE(script.find("greybox"), std::string::npos) << script;
    // Run the script with flexid replaced by printf: the shell parses every line as sh would.
    std::string printing;
    std::istringstream lines(script);
    for (std::string line; std::getline(lines, line);) printing += line + "\n";
    std::size_t at = 0;
    while ((at = printing.find("flexid ", at)) != std::string::npos) {
      if (at == 0 || printing[at - 1] == '\n') {
        printing.replace(at, 7, "printf '<%s>' ");
      }
      at += 7;
    }
    const std::string sh = dir.file("print.sh");
    std::ofstream(sh) << printing;
    const std::string cmd = "cd " + dir.file("") + " && sh print.sh > printed.txt 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << printing;
    EXPECT_FALSE(fs::exists(dir.file("PWNED1")));
    EXPECT_FALSE(fs::exists(dir.file("PWNED2")));
    EXPECT_NE(test::slurp(dir.file("printed.txt"))
                  .find("<" + (data / "ist-step-identification.csv").string() + ">"),
              std::string::npos)
        << test::slurp(dir.file("printed.txt"));
  }
}

}  // namespace
}  // namespace flexid
