// flexid pipeline: the main job. From the identification logs to validated models, to controllers
// regenerated from the identified model, to runs on the rig, with the two HTML reports and the
// scenario summary. Each stage is one flexid command run as a child process, so every stage can
// be re-run by hand: the exact commands are written to OUT/commands.sh and each stage's output
// to OUT/stages/NN-name.txt.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "command.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "interrupt.hpp"
#include "link_options.hpp"
#include "option_checks.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {
namespace {

namespace fs = std::filesystem;

struct PipelineArgs {
  std::string data;
  std::string backend = "sim:fast";
  std::string out = "flexid-out";
  std::string scenarios;
  int jobs = 2;
  bool force = false;
  bool quick = false;
  LinkArgs link;
  std::string integrator;  ///< passed to the rig runs (sim backends) and the scenarios
};

struct Stage {
  std::string name;   ///< file-name friendly
  std::string title;  ///< for people
  std::vector<std::string> args;
  /// One line for the summary, from the stage's outputs (empty: none).
  std::function<std::string()> summarize;
  /// Exit 1 ("ran, a check failed": scenario runs over their limits) is a result, not a failed
  /// stage: the summary says how many.
  bool checks_may_fail = false;
};

std::string self_executable() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec)
    throw std::runtime_error("pipeline: cannot locate the flexid executable: " + ec.message());
  return p.string();
}

// The shipped logs and scenario files: beside an installed executable (PREFIX/bin/flexid ->
// PREFIX/share/flexid/NAME, from `cmake --install`), else the source tree this binary was built
// from (a build tree). Never a path the user did not install or build.
fs::path shipped_folder(const std::string& name) {
  const fs::path installed =
      fs::path(self_executable()).parent_path().parent_path() / FLEXID_INSTALL_DATADIR / name;
  std::error_code ec;
  if (fs::is_directory(installed, ec)) return installed;
  return fs::path(FLEXID_SOURCE_DIR) / name;
}

// POSIX shell quoting for commands.sh: words of only safe characters as they are, everything
// else in single quotes ('\'' for a quote), which the shell takes literally: backticks, $( ),
// newlines, globs and all. (A list of dangerous characters missed backticks and newlines.)
std::string quote(const std::string& s) {
  const auto safe = [](unsigned char c) {
    return std::isalnum(c) || std::strchr("_@%+=:,./-", c) != nullptr;
  };
  if (!s.empty() && std::all_of(s.begin(), s.end(), [&](char c) { return c != 0 && safe(c); })) {
    return s;
  }
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// Runs `flexid args...` with stdout and stderr into log_path; returns the exit code.
int run_child(const std::string& exe, const std::vector<std::string>& args,
              const std::string& log_path) {
  std::vector<std::string> argv_s = {exe};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("pipeline: fork failed");
  if (pid == 0) {
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    execv(exe.c_str(), argv.data());
    _exit(127);
  }
  // Polled, not blocking: on SIGINT/SIGTERM the stage is told once (a Ctrl-C at a terminal has
  // reached it already; a `kill` of the pipeline has not) and waited for, so that it keeps what
  // it has done and ends with its own exit code.
  int status = 0;
  bool forwarded = false;
  while (true) {
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) break;
    if (r < 0 && errno != EINTR) throw std::runtime_error("pipeline: waitpid failed");
    if (stop_requested() && !forwarded) {
      kill(pid, SIGINT);
      forwarded = true;
    }
    usleep(20000);
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string tail_of(const std::string& path, int lines) {
  std::ifstream f(path);
  std::vector<std::string> all;
  for (std::string l; std::getline(f, l);) all.push_back(l);
  std::string out;
  for (std::size_t i = all.size() > static_cast<std::size_t>(lines) ? all.size() - lines : 0;
       i < all.size(); ++i) {
    out += "    " + all[i] + "\n";
  }
  return out;
}

std::string fmt(double v, int digits = 3) {
  std::ostringstream os;
  os << std::setprecision(digits) << v;
  return os.str();
}

std::string model_fit(const std::string& path) {
  const datasets::ModelFile m = datasets::load_model_file(path);
  std::string s = datasets::to_string(m.kind) + ", " + m.structure;
  if (std::isfinite(m.fit_percent)) {
    s += "; fit " + fmt(m.fit_percent, 4) + " %";
    if (!m.fit_kind.empty())
      s += " (" + m.fit_kind + (m.fit_data.empty() ? "" : ", " + m.fit_data) + ")";
  }
  return s;
}

// Which model a controller was designed from, for the summary.
std::string designed_from(const std::string& model_path, const std::string& what) {
  const datasets::ModelFile m = datasets::load_model_file(model_path);
  return "from " + what + " " + fs::path(model_path).filename().string() + " (" +
         datasets::to_string(m.kind) + ", " + m.structure + ")";
}

/// Tracking error and residual vibration of a closed-loop run, from its log.
std::string run_metrics(const std::string& log, double tf_s) {
  // A lost packet leaves a one-period gap in a rig log's time stamps.
  const datasets::Dataset d = datasets::read_log(log, {.jitter_tolerance = 1.5});
  std::ostringstream os;
  if (!d.has(datasets::columns::kTip)) return "no tip channel";
  const Eigen::VectorXd tip = d.column(datasets::columns::kTip), t = d.time();
  if (d.has(datasets::columns::kTipReference)) {
    const Eigen::VectorXd e = d.column(datasets::columns::kTipReference) - tip;
    os << "tracking RMS " << fmt(std::sqrt(e.squaredNorm() / e.size())) << " m, peak "
       << fmt(e.cwiseAbs().maxCoeff()) << " m; ";
  }
  double lo = INFINITY, hi = -INFINITY;
  for (Eigen::Index i = 0; i < t.size(); ++i) {
    if (t(i) >= tf_s) {
      lo = std::min(lo, tip(i));
      hi = std::max(hi, tip(i));
    }
  }
  if (std::isfinite(lo)) os << "residual vibration after tf " << fmt((hi - lo) / 2) << " m; ";
  if (d.has(datasets::columns::kTorque)) {
    os << "peak torque " << fmt(d.column(datasets::columns::kTorque).cwiseAbs().maxCoeff())
       << " N m";
  }
  return os.str();
}

std::string refined_summary(const std::string& path) {
  const model::PhysicalParams p = datasets::load_model_file(path).params;
  return "EI " + fmt(p.flexural_rigidity_n_m2(), 4) + " N m^2, rho A " +
         fmt(p.mass_per_length_kg_m(), 4) + " kg/m, I_H " + fmt(p.hub_inertia_kg_m2, 4) + " kg m^2";
}

std::string scenario_summary(const std::string& csv) {
  std::ifstream f(csv);
  std::string header, line;
  std::getline(f, header);
  int runs = 0, passed = 0;
  while (std::getline(f, line)) {
    if (line.empty()) continue;
    ++runs;
    if (line.find(",pass") != std::string::npos || line.find(",true") != std::string::npos)
      ++passed;
  }
  return std::to_string(runs) + " runs, " + std::to_string(passed) + " within the file's limits";
}

void run(const PipelineArgs& a) {
  const auto t_start = std::chrono::steady_clock::now();
  const fs::path data = a.data.empty() ? shipped_folder("datasets") : fs::path(a.data);
  const fs::path scenario_file = a.scenarios.empty()
                                     ? shipped_folder("scenarios") / "seed-validation.yaml"
                                     : fs::path(a.scenarios);
  const char* required[] = {"ist-step-identification.csv", "ist-step-validation.csv",
                            "ist-prbs.csv", "ist-joint-prbs-kp45.csv"};
  for (const char* f : required) {
    if (!fs::exists(data / f)) {
      throw UsageError("pipeline: " + (data / f).string() +
                       " not found (--data must name a folder with the shipped datasets)");
    }
  }
  if (!fs::exists(scenario_file)) {
    throw UsageError("pipeline: scenario file " + scenario_file.string() +
                     " not found (--scenarios)");
  }
  const fs::path out(a.out);
  if (fs::exists(out) && !fs::is_empty(out) && !a.force) {
    throw UsageError(
        "pipeline: " + out.string() +
        " exists and is not empty; pass --force to replace its results or choose --out");
  }
  for (const char* sub : {"models", "controllers", "runs", "stages", "scenarios"}) {
    fs::create_directories(out / sub);
  }
  const std::string exe = self_executable();
  const auto o = [&](const std::string& rel) { return (out / rel).string(); };
  const auto d = [&](const std::string& f) { return (data / f).string(); };
  std::vector<std::string> force;
  if (a.force) force.push_back("--force");
  const double duration_s = a.quick ? 3.5 : 5.0, tf_s = 2.7, yf_m = -0.35;

  std::vector<Stage> stages;
  const auto add = [&](std::string name, std::string title, std::vector<std::string> args,
                       std::function<std::string()> summarize = {}) {
    args.insert(args.end(), force.begin(), force.end());
    stages.push_back({std::move(name), std::move(title), std::move(args), std::move(summarize)});
  };

  add("physical-model", "nominal physical model (preset ist-rig: seed Table 2.1 + rig friction)",
      {"model", "--preset", "ist-rig", "--format", "yaml", "--out", o("models/nominal.yaml")});
  add("greybox",
      "grey-box M, C, K on the torque step: seed sec. 4.3 RLS, then output-error refinement",
      {"greybox", d("ist-step-identification.csv"), "--out", o("models/greybox.yaml")},
      [&] { return model_fit(o("models/greybox.yaml")); });
  add("refine", "Ceres refinement of EI, rho A, I_H, damping, friction on the step and PRBS logs",
      {"refine", d("ist-step-identification.csv"), d("ist-prbs.csv"), "--preset", "ist-rig",
       "--free", "EI,rhoA,hub_inertia,zeta1,viscous_friction,coulomb_friction", "--quiet", "--out",
       o("models/refined-params.yaml")},
      [&] { return refined_summary(o("models/refined-params.yaml")); });
  add("refined-model", "linear model of the refined parameters (torque -> tip)",
      {"model", "--params", o("models/refined-params.yaml"), "--format", "yaml", "--out",
       o("models/refined.yaml")});
  add("armax-joint",
      "ARMAX(6,6,4,1) + Tustin, joint reference -> tip, joint-loop PRBS (seed ch. 5)",
      {"identify", "armax", d("ist-joint-prbs-kp45.csv"), "--orders", "6,6,4,1", "--input",
       "joint_ref_rad", "--output", "tip_m", "--estimate", "0:3.5", "--validate", "3.5:5.2",
       "--out", o("models/armax-joint.yaml")},
      [&] { return model_fit(o("models/armax-joint.yaml")); });
  // Each model is scored with its own input and output on its held-out data.
  add("model-report", "model report of the joint-loop model (fits, residuals, pole-zero map, Bode)",
      {"report", "model", o("models/armax-joint.yaml"), "--log", d("ist-joint-prbs-kp45.csv"),
       "--out", o("model-report.html")});
  add("model-report-torque",
      "model report of the torque-input models (grey-box, refined) on the validation step",
      {"report", "model", o("models/greybox.yaml"), o("models/refined.yaml"), "--log",
       d("ist-step-validation.csv"), "--out", o("model-report-torque.html")});
  // Controllers regenerated from every model: the refined physical parameters, the identified
  // grey-box model (torque input) and the joint-loop ARMAX/Tustin model (seed ch. 5: the plan is
  // the joint reference, run under the PD gains the model was identified with).
  struct Design {
    std::string name, title, kind, model, model_label;
    std::vector<std::string> extra;
  };
  const std::string refined = o("models/refined-params.yaml"), greybox = o("models/greybox.yaml"),
                    armax = o("models/armax-joint.yaml");
  const std::vector<std::string> pf_imc_args = {"--path", "smooth-step", "--wd", "7"};
  const std::vector<Design> designs = {
      {"inversion-torque",
       "stable inversion + joint PD (seed ch. 3) from the refined model",
       "inversion",
       refined,
       "the refined physical model",
       {}},
      {"inversion-joint",
       "stable inversion with joint-angle input (seed sec. 3.3.2), refined model",
       "inversion",
       refined,
       "the refined physical model",
       {"--joint-input"}},
      {"pf-imc", "path following with internal model control (seed sec. 4.1), refined model",
       "pf-imc", refined, "the refined physical model", pf_imc_args},
      {"pf-normal",
       "normal-form path following (seed sec. 4.2, App. A), refined model",
       "pf-normal",
       refined,
       "the refined physical model",
       {}},
      {"greybox-inversion-torque",
       "stable inversion + joint PD from the identified grey-box model",
       "inversion",
       greybox,
       "the identified grey-box model",
       {}},
      {"greybox-pf-imc", "path following (internal model) from the identified grey-box model",
       "pf-imc", greybox, "the identified grey-box model", pf_imc_args},
      {"greybox-pf-normal",
       "normal-form path following from the identified grey-box model",
       "pf-normal",
       greybox,
       "the identified grey-box model",
       {}},
      {"armax-inversion-joint",
       "joint-angle stable inversion from the identified joint-loop ARMAX + Tustin model (seed ch. "
       "5)",
       "inversion",
       armax,
       "the identified joint-loop model",
       {"--joint-input"}},
  };
  for (const Design& dsg : designs) {
    std::vector<std::string> args = {"design", dsg.kind,  "--model", dsg.model,
                                     "--yf",   fmt(yf_m), "--tf",    fmt(tf_s)};
    args.insert(args.end(), dsg.extra.begin(), dsg.extra.end());
    args.insert(args.end(), {"--out", o("controllers/" + dsg.name + ".yaml")});
    add("design-" + dsg.name, dsg.title, args,
        [&, dsg] { return designed_from(dsg.model, dsg.model_label); });
  }
  const bool udp = a.backend.rfind("udp://", 0) == 0;
  if (udp && a.link.key_file.empty() && !a.link.insecure) {
    throw UsageError("pipeline: --backend " + a.backend +
                     " needs --key FILE (the rig key, `flexid "
                     "rig keygen`) or --insecure");
  }
  for (const Design& dsg : designs) {
    const std::string c = dsg.name;
    std::vector<std::string> run_args = {"rig",
                                         "run",
                                         "--backend",
                                         a.backend,
                                         "--controller",
                                         o("controllers/" + c + ".yaml"),
                                         "--duration",
                                         fmt(duration_s),
                                         "--no-realtime",
                                         "--out",
                                         o("runs/" + c + ".csv")};
    if (udp) {
      const auto link = link_arguments(a.link);
      run_args.insert(run_args.end(), link.begin(), link.end());
    } else if (!a.integrator.empty()) {
      run_args.insert(run_args.end(), {"--integrator", a.integrator});
    }
    add("run-" + c, c + " on the rig (" + a.backend + ")", run_args,
        [&, c] { return run_metrics(o("runs/" + c + ".csv"), tf_s); });
  }
  std::vector<std::string> scenario_args = {
      "scenarios", "run",         scenario_file.string(), "--jobs", std::to_string(a.jobs),
      "--out",     o("scenarios")};
  if (!a.integrator.empty())
    scenario_args.insert(scenario_args.end(), {"--integrator", a.integrator});
  add("scenarios", "robustness scenarios (" + scenario_file.filename().string() + ")",
      scenario_args, [&] { return scenario_summary(o("scenarios/summary.csv")); });
  stages.back().checks_may_fail = true;
  std::vector<std::string> report_args = {"report", "run"};
  for (const Design& dsg : designs) report_args.push_back(o("runs/" + dsg.name + ".csv"));
  report_args.insert(report_args.end(),
                     {"--summary", o("scenarios/summary.csv"), "--out", o("run-report.html")});
  add("run-report",
      "run report: every controller, from the refined and the identified models, side by side",
      report_args);

  std::ostringstream commands;
  commands << "#!/bin/sh\n# The commands flexid pipeline ran, in order.\nset -e\n";
  std::vector<std::string> summary;
  const int n = static_cast<int>(stages.size());
  progress() << "flexid pipeline: " << n << " stages; data " << data.string() << ", backend "
             << a.backend << ", results in " << out.string() << "\n";
  nlohmann::json stage_rows = nlohmann::json::array();
  const StopOnSignal stop;
  for (int k = 0; k < n; ++k) {
    const Stage& s = stages[k];
    std::ostringstream num;
    num << std::setw(2) << std::setfill('0') << k + 1;
    const std::string log = o("stages/" + num.str() + "-" + s.name + ".txt");
    std::string line = "flexid";
    for (const auto& arg : s.args) line += " " + quote(arg);
    commands << line << (s.checks_may_fail ? " || test $? -eq 1" : "") << "\n";
    progress() << "[" << k + 1 << "/" << n << "] " << s.title << " ... " << std::flush;
    const auto t0 = std::chrono::steady_clock::now();
    const int code = run_child(exe, s.args, log);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    nlohmann::json row = {{"stage", s.name}, {"exit_code", code}, {"seconds", dt}, {"log", log}};
    if (stop_requested() || code == kExitInterrupted || code == 128 + SIGINT) {
      progress() << "interrupted (exit " << code << ", " << fmt(dt, 2) << " s)\n";
      stage_rows.push_back(row);
      cli::summary()["stages"] = stage_rows;
      write_output_file(o("commands.sh"), commands.str(), true);
      record_written(o("commands.sh"));
      throw CommandExit(kExitInterrupted,
                        "pipeline: interrupted in stage " + std::to_string(k + 1) + " (" + s.name +
                            "); stages 1-" + std::to_string(k) + " are done in " + out.string() +
                            " (each stage's output in " + o("stages") + ")");
    }
    if (code != 0 && !(code == kExitCheckFailed && s.checks_may_fail)) {
      progress() << "FAILED (exit " << code << ", " << fmt(dt, 2) << " s)\n";
      std::cerr << tail_of(log, 15) << "  full output: " << log << "\n  command: " << line << "\n";
      stage_rows.push_back(row);
      cli::summary()["stages"] = stage_rows;
      write_output_file(o("commands.sh"), commands.str(), true);
      // A stage that found a fault keeps its code (4); anything else is a failed stage.
      throw CommandExit(code == kExitDeviceFault ? kExitDeviceFault : kExitBadInput,
                        "pipeline stopped at stage " + std::to_string(k + 1) + " (" + s.name + ")");
    }
    std::string result = s.summarize ? s.summarize() : "";
    progress() << "done (" << fmt(dt, 2) << " s)" << (result.empty() ? "" : ": " + result) << "\n";
    if (!result.empty()) summary.push_back(s.name + ": " + result);
    row["result"] = result;
    stage_rows.push_back(row);
  }
  write_output_file(o("commands.sh"), commands.str(), true);
  const double total =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  record_written(o("commands.sh"));
  cli::summary() = {
      {"stages", stage_rows},
      {"seconds", total},
      {"out", out.string()},
      {"reports", {o("model-report.html"), o("model-report-torque.html"), o("run-report.html")}},
      {"scenario_summary", o("scenarios/summary.csv")},
      {"models", o("models")},
      {"controllers", o("controllers")},
      {"rig_logs", o("runs")},
      {"commands", o("commands.sh")}};
  results() << "\nflexid pipeline: " << n << " stages in " << fmt(total, 3) << " s\n";
  for (const auto& l : summary) results() << "  " << l << "\n";
  results() << "reports:     " << o("model-report.html") << "\n             "
            << o("model-report-torque.html") << "\n             " << o("run-report.html") << "\n"
            << "scenarios:   " << o("scenarios/summary.csv") << "\n"
            << "models:      " << o("models") << "\n"
            << "controllers: " << o("controllers") << "\n"
            << "rig logs:    " << o("runs") << "\n"
            << "commands:    " << o("commands.sh") << " (each stage's output in " << o("stages")
            << ")\n";
}

const bool registered = register_command("pipeline", [](CLI::App& app) {
  auto args = std::make_shared<PipelineArgs>();
  auto* cmd = app.add_subcommand(
      "pipeline",
      "The main job: logs -> identified and validated models -> regenerated controllers -> runs "
      "on the rig -> reports and scenario summary");
  cmd->add_option("--data", args->data,
                  "Folder with the identification logs (default: the shipped datasets, "
                  "PREFIX/share/flexid/datasets when installed)");
  cmd->add_option("--backend", args->backend, "Rig backend: sim, sim:fast, udp://HOST:PORT")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "Results folder")->capture_default_str();
  cmd->add_option("--scenarios", args->scenarios,
                  "Scenario file (default: the shipped seed-validation.yaml, "
                  "PREFIX/share/flexid/scenarios when installed)");
  cmd->add_option("--jobs", args->jobs, "Parallel scenario runs")->capture_default_str();
  cmd->add_flag("--force", args->force, "Replace the results in an existing --out folder");
  cmd->add_flag("--quick", args->quick, "Shorter rig runs (for tests)");
  add_link_options(cmd, args->link, "With --backend ");
  add_integrator_option(cmd, args->integrator);
  cmd->callback([args] { run(*args); });
});

}  // namespace
}  // namespace flexid::cli
