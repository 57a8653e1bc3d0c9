// flexid scenarios run FILE [--jobs N] [--out DIR] [--backend SPEC]: robustness scenarios on
// the simulated rig, or through the rig loop on any backend (docs/scenarios.md). The whole file
// is validated before anything runs.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <thread>

#include "command.hpp"
#include "flexid/datasets/output_file.hpp"
#include "flexid/datasets/sha256.hpp"
#include "flexid/studies/campaign.hpp"
#include "flexid/studies/campaign_state.hpp"
#include "interrupt.hpp"
#include "link_options.hpp"
#include "mpi_world.hpp"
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
  std::string shard;
  std::string resume;
};

std::string run_list(const std::vector<std::size_t>& runs) {
  std::string s;
  for (std::size_t i = 0; i < runs.size() && i < 10; ++i) {
    s += (s.empty() ? "" : ", ") + std::to_string(runs[i]);
  }
  if (runs.size() > 10) s += ", ... (" + std::to_string(runs.size()) + " in all)";
  return s;
}

// Under MPI, every rank's finished rows (and the error that stopped its runs, if any) on rank 0
// as campaign parts; nothing on the other ranks. A rank sends its error line, its summary rows
// and its run numbers ("#N" lines).
std::vector<studies::CampaignPart> gather_rank_parts(
    const MpiWorld& world, const studies::CampaignState& state,
    const std::vector<studies::ScenarioResult>& finished, const std::string& error,
    std::vector<std::string>& rank_errors) {
  std::ostringstream mine;
  mine << error << "\n";
  const std::string rows = studies::scenario_summary_csv(finished);
  mine << rows.substr(rows.find('\n') + 1);
  for (const auto& r : finished) mine << "#" << r.run_index << "\n";
  const std::vector<std::string> all = world.gather(mine.str());
  std::vector<studies::CampaignPart> parts;
  const std::string header = studies::scenario_summary_csv({});
  for (std::size_t r = 0; r < all.size(); ++r) {
    std::istringstream in(all[r]);
    std::string line, text = header;
    std::getline(in, line);
    if (!line.empty()) rank_errors.push_back("rank " + std::to_string(r) + ": " + line);
    studies::CampaignState rs = state;
    rs.finished_runs.clear();
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      if (line[0] == '#') {
        rs.finished_runs.push_back(std::stoul(line.substr(1)));
      } else {
        text += line + "\n";
      }
    }
    parts.push_back(studies::campaign_part("rank " + std::to_string(r), rs, text));
  }
  return parts;
}

void run(const Args& a) {
  // Under mpirun each rank runs its share of the runs and rank 0 writes the summary.
  const MpiWorld world;
  if (launched_by_mpi() && !built_with_mpi()) {
    throw UsageError(
        "scenarios: started by an MPI launcher, but this flexid was built without MPI: "
        "configure with -DFLEXID_WITH_MPI=ON (packages libopenmpi-dev openmpi-bin) and rebuild, "
        "or share the campaign out with --shard K/N and `scenarios merge`");
  }
  const bool distributed = world.size() > 1, root = world.rank() == 0;
  if (distributed && a.backend.rfind("udp://", 0) == 0) {
    throw UsageError("--backend " + a.backend + " under " + std::to_string(world.size()) +
                     " MPI ranks: one physical rig takes one run at a time; run it without "
                     "mpirun");
  }
  if (!root) {
    // Rank 0 speaks for the campaign; the others only report their own errors.
    output_settings().verbosity = Verbosity::kQuiet;
    output_settings().silent = true;
  }
  const studies::ScenarioFile f = studies::load_scenario_file(a.file);
  const std::size_t total = studies::scenario_run_count(f);
  // Which runs this invocation makes: all, a shard, or what a resumed campaign lacks.
  studies::CampaignState state;
  state.scenario_file = a.file;
  state.scenario_sha256 = datasets::file_sha256(a.file);
  state.runs_total = total;
  state.shard = a.shard;
  std::optional<studies::CampaignPart> previous;
  std::vector<std::size_t> selected;
  std::string out_dir = a.out;
  if (!a.resume.empty()) {
    if (!a.shard.empty()) throw UsageError("--resume continues a campaign; it takes no --shard");
    try {
      previous = studies::read_campaign_part(a.resume);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--resume: ") + e.what());
    }
    if (previous->state.scenario_sha256 != state.scenario_sha256) {
      throw UsageError("--resume " + a.resume + ": its runs are of another scenario file (" +
                       previous->state.scenario_file + ", sha256 " +
                       previous->state.scenario_sha256 + ") than " + a.file + " (sha256 " +
                       state.scenario_sha256 + ")");
    }
    state.shard = previous->state.shard;
    std::vector<char> done(total, 0);
    for (const std::size_t r : previous->state.finished_runs) done[r] = 1;
    const std::vector<std::size_t> in_scope =
        state.shard.empty() ? std::vector<std::size_t>{} : studies::shard_runs(state.shard, total);
    for (std::size_t r = 0; r < total; ++r) {
      const bool mine =
          state.shard.empty() || std::binary_search(in_scope.begin(), in_scope.end(), r);
      if (mine && !done[r]) selected.push_back(r);
    }
    out_dir = a.resume;
  } else if (!a.shard.empty()) {
    try {
      selected = studies::shard_runs(a.shard, total);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  const std::size_t runs = a.shard.empty() && a.resume.empty() ? total : selected.size();
  results() << "scenarios: " << a.file << ": " << f.controllers.size() << " controller(s) x "
            << f.scenarios.size() << " scenario(s) = " << total << " run(s)\n";
  summary()["file"] = a.file;
  summary()["runs_planned"] = runs;
  if (!a.shard.empty()) results() << "scenarios: shard " << a.shard << ": " << runs << " run(s)\n";
  if (previous) {
    results() << "scenarios: resuming " << a.resume << ": " << previous->rows.size()
              << " run(s) done, " << runs << " to run\n";
  }
  if (a.check_only) return;
  studies::ScenarioRunOptions o;
  std::size_t my_runs = runs;
  if (distributed) {
    // Rank r of N takes every N-th run of this invocation's runs, from the r-th.
    std::vector<std::size_t> all = selected;
    if (a.shard.empty() && a.resume.empty()) {
      all.resize(total);
      for (std::size_t i = 0; i < total; ++i) all[i] = i;
    }
    selected.clear();
    for (std::size_t i = static_cast<std::size_t>(world.rank()); i < all.size();
         i += static_cast<std::size_t>(world.size())) {
      selected.push_back(all[i]);
    }
    my_runs = selected.size();
  }
  o.only_runs = selected;
  o.jobs = a.jobs > 0 ? a.jobs : std::max(1u, std::thread::hardware_concurrency());
  if (!a.integrator.empty()) o.integrator = model::parse_integrator(a.integrator);
  if (!a.backend.empty()) {
    o.backend = a.backend;
    if (a.backend.rfind("udp://", 0) == 0) apply_link_options(a.link, o.link, "flexid scenarios");
    // Every run's log is kept, beside the summary (never replaced without --force).
    o.log_dir = (std::filesystem::path(out_dir) / "logs").string();
    o.overwrite_logs = a.force;
    o.limits = a.limits;
    o.settle_s = a.settle_s;
    o.realtime = !a.no_realtime;
    results() << "scenarios: through the rig loop on " << a.backend << ", logs in " << o.log_dir
              << "\n";
  }
  // Ranks share the machine: no real-time priority for paced simulated runs.
  if (distributed) o.realtime = false;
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
  std::string error;  // a run that could not be made (the rows of the others are kept)
  if (my_runs > 0) {
    const StopOnSignal stop;
    try {
      finished = studies::run_scenarios(f, o);
    } catch (const std::invalid_argument& e) {
      if (!distributed) throw;
      error = e.what();
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& r : finished) state.finished_runs.push_back(r.run_index);
  // This process's rows, every rank's under MPI, and a resumed campaign's earlier rows: merged
  // into one summary in run order (studies/campaign_state.hpp).
  std::vector<studies::CampaignPart> parts;
  if (previous) parts.push_back(*previous);
  std::vector<std::string> rank_errors;
  if (distributed) {
    std::vector<studies::CampaignPart> ranks =
        gather_rank_parts(world, state, finished, error, rank_errors);
    if (!root) {
      if (!error.empty()) {
        throw UsageError("scenarios (rank " + std::to_string(world.rank()) + "): " + error);
      }
      return;
    }
    parts.insert(parts.end(), ranks.begin(), ranks.end());
  } else {
    parts.push_back(
        studies::campaign_part(out_dir, state, studies::scenario_summary_csv(finished)));
  }
  std::filesystem::create_directories(out_dir);
  const std::string csv = (std::filesystem::path(out_dir) / "summary.csv").string();
  const std::string state_file = (std::filesystem::path(out_dir) / "campaign.yaml").string();
  const studies::MergedCampaign merged = studies::merge_campaign_parts(parts);
  const std::string csv_text = merged.summary_csv;
  state.finished_runs = merged.state.finished_runs;
  const std::size_t campaign_done = state.finished_runs.size();
  const int campaign_failed = merged.failed;
  if (previous) {
    // Read as input, rewritten on purpose: the new files keep every row the old ones had.
    datasets::release_input_file(state_file);
    datasets::release_input_file(csv);
  }
  // The state first: a summary without its campaign.yaml could not be merged or resumed.
  write_output_file(state_file, studies::campaign_state_yaml(state), a.force || previous);
  write_output_file(csv, csv_text, a.force || previous);
  record_written(state_file);
  record_written(csv);
  const std::size_t done_now = campaign_done - (previous ? previous->rows.size() : 0);
  int passed = 0;
  nlohmann::json rows = nlohmann::json::array();
  if (!distributed) {
    results() << std::left << std::setw(18) << "controller" << std::setw(22) << "scenario"
              << std::right << std::setw(5) << "rep" << std::setw(12) << "rms [m]" << std::setw(12)
              << "peak [m]" << std::setw(12) << "vib [m]" << std::setw(10) << "tau [Nm]"
              << std::setw(10) << "settle"
              << "  result\n";
  }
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
    if (distributed) continue;
    results() << std::left << std::setw(18) << r.controller << std::setw(22) << r.scenario
              << std::right << std::setw(5) << r.repetition << std::setprecision(3) << std::setw(12)
              << r.rms_error_m << std::setw(12) << r.peak_error_m << std::setw(12)
              << r.residual_vibration_m << std::setw(10) << r.peak_torque_n_m << std::setw(10)
              << r.settling_time_s << "  " << (r.pass ? "pass" : "FAIL " + r.failed) << "\n";
  }
  if (distributed) {
    // Rank 0 has the others' rows as CSV only: the totals, and the rows are in the summary.
    passed = static_cast<int>(campaign_done) - campaign_failed;
    results() << "scenarios: " << passed << "/" << campaign_done << " passed in "
              << std::setprecision(3) << wall << " s on " << world.size() << " MPI ranks x "
              << o.jobs << " job(s); wrote " << csv << "\n";
    summary()["ranks"] = world.size();
  } else {
    results() << "scenarios: " << passed << "/" << finished.size() << " passed in "
              << std::setprecision(3) << wall << " s with " << o.jobs << " job(s); wrote " << csv
              << "\n";
    summary()["runs"] = rows;
  }
  summary()["summary_csv"] = csv;
  summary()["runs_finished"] = done_now;
  summary()["passed"] = passed;
  summary()["wall_s"] = wall;
  summary()["jobs"] = o.jobs;
  summary()["campaign_runs_finished"] = campaign_done;
  if (previous || !a.shard.empty()) {
    results() << "scenarios: " << out_dir << " holds " << campaign_done << " of " << total
              << " run(s) of the campaign"
              << (state.shard.empty() ? "" : " (shard " + state.shard + ")") << "\n";
  }
  const std::string resume_hint =
      " (`flexid scenarios run " + a.file + " --resume " + out_dir + "` runs the rest)";
  if (!rank_errors.empty()) {
    std::string all;
    for (const auto& e : rank_errors) all += "\n  " + e;
    throw UsageError("scenarios: runs failed on " + std::to_string(rank_errors.size()) +
                     " rank(s); the " + std::to_string(done_now) + " finished run(s) are in " +
                     csv + resume_hint + ":" + all);
  }
  if (stop_requested() || done_now < runs) {
    throw CommandExit(kExitInterrupted, "scenarios: interrupted after " + std::to_string(done_now) +
                                            " of " + std::to_string(runs) +
                                            " run(s); their rows are in " + csv + resume_hint);
  }
  if (campaign_failed > 0) {
    throw CommandExit(kExitCheckFailed, "scenarios: " + std::to_string(campaign_failed) + " of " +
                                            std::to_string(campaign_done) +
                                            " run(s) failed their limits (" + csv + ")");
  }
}

struct MergeArgs {
  std::vector<std::string> dirs;
  std::string out;
  bool force = false;
};

// Shards (or any campaign directories of one scenario file) into one summary, identical to the
// summary of the whole campaign run at once.
void merge(const MergeArgs& a) {
  std::vector<studies::CampaignPart> parts;
  studies::MergedCampaign m;
  try {
    for (const auto& d : a.dirs) parts.push_back(studies::read_campaign_part(d));
    m = studies::merge_campaign_parts(parts);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("scenarios merge: ") + e.what());
  }
  if (!m.missing.empty()) {
    throw UsageError("scenarios merge: " + std::to_string(m.missing.size()) + " of " +
                     std::to_string(m.state.runs_total) + " run(s) are in none of the " +
                     "directories: run " + run_list(m.missing) + " (`flexid scenarios run " +
                     m.state.scenario_file + " --resume DIR` on the shard that lacks them)");
  }
  std::filesystem::create_directories(a.out);
  const std::string csv = (std::filesystem::path(a.out) / "summary.csv").string();
  const std::string state_file = (std::filesystem::path(a.out) / "campaign.yaml").string();
  write_output_file(state_file, studies::campaign_state_yaml(m.state), a.force);
  write_output_file(csv, m.summary_csv, a.force);
  record_written(state_file);
  record_written(csv);
  const std::size_t n = m.state.finished_runs.size();
  summary() = {{"summary_csv", csv},
               {"parts", a.dirs},
               {"runs", n},
               {"passed", n - static_cast<std::size_t>(m.failed)},
               {"scenario_sha256", m.state.scenario_sha256}};
  results() << "scenarios merge: " << parts.size() << " part(s), " << n << " run(s), "
            << n - static_cast<std::size_t>(m.failed) << " passed; wrote " << csv << "\n";
  if (m.failed > 0) {
    throw CommandExit(kExitCheckFailed, "scenarios merge: " + std::to_string(m.failed) + " of " +
                                            std::to_string(n) + " run(s) failed their limits (" +
                                            csv + ")");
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
  auto* shard = r->add_option("--shard", args->shard,
                              "Run only shard K of N (K/N: the runs i with i mod N = K - 1); merge "
                              "the shards' --out directories with `scenarios merge`");
  r->add_option("--resume", args->resume,
                "Continue the campaign in this --out directory: run only the runs its "
                "campaign.yaml does not list, then write the whole summary there")
      ->excludes(shard);
  r->callback([args] { run(*args); });
  auto margs = std::make_shared<MergeArgs>();
  CLI::App* m = sc->add_subcommand(
      "merge", "Merge the --out directories of a campaign's shards into one summary.csv");
  m->add_option("dirs", margs->dirs, "Campaign directories (each with campaign.yaml)")->required();
  m->add_option("--out", margs->out, "Directory for the merged summary.csv")->required();
  m->add_flag("--force", margs->force, "Overwrite an existing merged summary");
  m->callback([margs] { merge(*margs); });
});

}  // namespace
}  // namespace flexid::cli
