// flexid scenarios run FILE [--jobs N] [--out DIR] [--backend SPEC]: robustness scenarios on
// the simulated rig, or through the rig loop on any backend (docs/scenarios.md). The whole file
// is validated before anything runs.
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <thread>

#include "command.hpp"
#include "flexid/studies/campaign.hpp"
#include "interrupt.hpp"
#include "link_options.hpp"
#include "option_checks.hpp"
#include "output.hpp"
#include "output_file.hpp"
#include "safety_options.hpp"

namespace flexid::cli {
namespace {

struct Args {
  std::string file;
  int jobs = 0;
  std::string out = "scenario-results";
  bool force = false;
  bool check_only = false;
  std::string backend;
  rig::SafetyLimits limits;
  double settle_s = studies::ScenarioRunOptions{}.settle_s;
  bool no_realtime = false;
  LinkArgs link;
  std::string integrator;
};

void run(const Args& a) {
  const studies::ScenarioFile f = studies::load_scenario_file(a.file);
  std::size_t runs = 0;
  for (const auto& s : f.scenarios) runs += static_cast<std::size_t>(s.repetitions);
  runs *= f.controllers.size();
  results() << "scenarios: " << a.file << ": " << f.controllers.size() << " controller(s) x "
            << f.scenarios.size() << " scenario(s) = " << runs << " run(s)\n";
  summary()["file"] = a.file;
  summary()["runs_planned"] = runs;
  if (a.check_only) return;
  studies::ScenarioRunOptions o;
  o.jobs = a.jobs > 0 ? a.jobs : std::max(1u, std::thread::hardware_concurrency());
  if (!a.integrator.empty()) o.integrator = model::parse_integrator(a.integrator);
  if (!a.backend.empty()) {
    o.backend = a.backend;
    if (a.backend.rfind("udp://", 0) == 0) apply_link_options(a.link, o.link, "flexid scenarios");
    // Every run's log is kept, beside the summary (never replaced without --force).
    o.log_dir = (std::filesystem::path(a.out) / "logs").string();
    o.overwrite_logs = a.force;
    o.limits = a.limits;
    o.settle_s = a.settle_s;
    o.realtime = !a.no_realtime;
    results() << "scenarios: through the rig loop on " << a.backend << ", logs in " << o.log_dir
              << "\n";
  }
  const auto t0 = std::chrono::steady_clock::now();
  // Ctrl-C: no new run starts, a run on a backend stops with its torque ramped to zero, and the
  // finished rows are written and printed (exit 3).
  o.stop_request = &stop_flag();
  o.on_result = [&](const studies::ScenarioResult& r, std::size_t done, std::size_t total) {
    progress() << "scenarios: [" << done << "/" << total << "] " << r.controller << " x "
               << r.scenario << " #" << r.repetition << ": "
               << (r.pass ? "pass" : "FAIL " + r.failed) << "\n";
  };
  std::vector<studies::ScenarioResult> finished;
  {
    const StopOnSignal stop;
    finished = studies::run_scenarios(f, o);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::filesystem::create_directories(a.out);
  const std::string csv = (std::filesystem::path(a.out) / "summary.csv").string();
  write_output_file(csv, studies::scenario_summary_csv(finished), a.force);
  record_written(csv);
  int passed = 0;
  nlohmann::json rows = nlohmann::json::array();
  results() << std::left << std::setw(18) << "controller" << std::setw(22) << "scenario"
            << std::right << std::setw(5) << "rep" << std::setw(12) << "rms [m]" << std::setw(12)
            << "peak [m]" << std::setw(12) << "vib [m]" << std::setw(10) << "tau [Nm]"
            << std::setw(10) << "settle"
            << "  result\n";
  for (const auto& r : finished) {
    passed += r.pass;
    rows.push_back({{"controller", r.controller},
                    {"scenario", r.scenario},
                    {"repetition", r.repetition},
                    {"seed", r.seed},
                    {"rms_error_m", to_json(r.rms_error_m)},
                    {"peak_error_m", to_json(r.peak_error_m)},
                    {"residual_vibration_m", to_json(r.residual_vibration_m)},
                    {"peak_torque_Nm", to_json(r.peak_torque_n_m)},
                    {"settling_time_s", to_json(r.settling_time_s)},
                    {"pass", r.pass},
                    {"failed", r.failed},
                    {"status", r.status}});
    results() << std::left << std::setw(18) << r.controller << std::setw(22) << r.scenario
              << std::right << std::setw(5) << r.repetition << std::setprecision(3) << std::setw(12)
              << r.rms_error_m << std::setw(12) << r.peak_error_m << std::setw(12)
              << r.residual_vibration_m << std::setw(10) << r.peak_torque_n_m << std::setw(10)
              << r.settling_time_s << "  " << (r.pass ? "pass" : "FAIL " + r.failed) << "\n";
  }
  results() << "scenarios: " << passed << "/" << finished.size() << " passed in "
            << std::setprecision(3) << wall << " s with " << o.jobs << " job(s); wrote " << csv
            << "\n";
  summary()["summary_csv"] = csv;
  summary()["runs_finished"] = finished.size();
  summary()["passed"] = passed;
  summary()["wall_s"] = wall;
  summary()["jobs"] = o.jobs;
  summary()["runs"] = rows;
  if (stop_requested() || finished.size() < runs) {
    throw CommandExit(kExitInterrupted,
                      "scenarios: interrupted after " + std::to_string(finished.size()) + " of " +
                          std::to_string(runs) + " run(s); their rows are in " + csv);
  }
  if (passed < static_cast<int>(finished.size())) {
    throw CommandExit(kExitCheckFailed, "scenarios: " + std::to_string(finished.size() - passed) +
                                            " of " + std::to_string(finished.size()) +
                                            " run(s) failed their limits (" + csv + ")");
  }
}

const bool registered = register_command("scenarios", [](CLI::App& app) {
  auto args = std::make_shared<Args>();
  CLI::App* sc = app.add_subcommand("scenarios", "Robustness scenarios on the simulated rig");
  sc->require_subcommand(1);
  CLI::App* r = sc->add_subcommand("run", "Run every controller x scenario of a scenario file");
  r->add_option("file", args->file, "Scenario file (YAML, docs/scenarios.md)")
      ->required()
      ->check(CLI::ExistingFile);
  r->add_option("--jobs,-j", args->jobs, "Parallel runs (default: the machine's cores)");
  r->add_option("--out", args->out, "Output directory (summary.csv)")->capture_default_str();
  r->add_flag("--force", args->force, "Overwrite an existing summary.csv");
  r->add_flag("--check", args->check_only, "Validate the file and stop");
  r->add_option("--backend", args->backend,
                "Run through the rig loop on sim, sim:fast or udp://HOST:PORT (default: the "
                "in-process simulator); logs in OUT/logs");
  r->add_option("--settle", args->settle_s,
                "With --backend udp://: seconds to wait between runs for the arm to come to rest")
      ->capture_default_str();
  add_safety_limit_options(r, args->limits, "With --backend: ");
  r->add_flag("--no-realtime", args->no_realtime,
              "With --backend sim or udp://: do not request SCHED_FIFO / mlockall for the loop");
  add_link_options(r, args->link, "With --backend ");
  add_integrator_option(r, args->integrator);
  r->callback([args] { run(*args); });
});

}  // namespace
}  // namespace flexid::cli
