// flexid scenarios run FILE [--jobs N] [--out DIR] [--backend SPEC]: robustness scenarios on
// the simulated rig, or through the rig loop on any backend (docs/scenarios.md). The whole file
// is validated before anything runs.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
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
  bool progress = false;
};

namespace fs = std::filesystem;

// Rows the text table (and --format json's "runs") lists: every run of a small invocation,
// else the failed ones up to this many (summary.csv has them all).
constexpr std::size_t kTableRows = 100;

int count_runs(const std::vector<char>& flags) {
  return static_cast<int>(std::count(flags.begin(), flags.end(), 1));
}

// The attempt number of this invocation's journals (OUT/rows/attempt-K-rank-R.csv): one more
// than any journal already there (a killed earlier attempt's).
int next_attempt(const fs::path& rows_dir) {
  int k = 0;
  if (!fs::is_directory(rows_dir)) return 1;
  for (const auto& e : fs::directory_iterator(rows_dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("attempt-", 0) != 0) continue;
    try {
      k = std::max(k, std::stoi(n.substr(8)));
    } catch (const std::exception&) {
    }
  }
  return k + 1;
}

// Campaign-wide progress on rank 0, about once a second: runs done / to do, rate and ETA,
// counted from the journals of this attempt (every rank's, on the shared output directory), so
// no message between ranks is needed. On a terminal the line is redrawn; with --progress
// elsewhere a line per second.
class CampaignProgress {
 public:
  CampaignProgress(fs::path rows_dir, std::string prefix, std::size_t runs, bool redraw)
      : rows_dir_(std::move(rows_dir)),
        prefix_(std::move(prefix)),
        runs_(runs),
        redraw_(redraw),
        t0_(std::chrono::steady_clock::now()),
        thread_([this] { loop(); }) {}
  ~CampaignProgress() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    thread_.join();
    if (redraw_ && printed_) progress() << "\n";
  }

 private:
  std::size_t count_rows() {
    std::size_t rows = 0;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(rows_dir_, ec)) {
      const std::string n = e.path().filename().string();
      if (n.rfind(prefix_, 0) != 0) continue;
      Seen& seen = files_[n];
      std::ifstream in(e.path(), std::ios::binary);
      in.seekg(static_cast<std::streamoff>(seen.offset));
      char buf[65536];
      while (in.read(buf, sizeof buf) || in.gcount() > 0) {
        seen.offset += static_cast<std::size_t>(in.gcount());
        seen.lines += static_cast<std::size_t>(std::count(buf, buf + in.gcount(), '\n'));
      }
      rows += seen.lines > 0 ? seen.lines - 1 : 0;  // the header
    }
    return rows;
  }
  void loop() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!wake_.wait_for(lock, std::chrono::seconds(1), [this] { return stop_; })) {
      const std::size_t done = std::min(count_rows(), runs_);
      const double t =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
      std::ostringstream line;
      line << "scenarios: " << done << "/" << runs_ << " runs ("
           << std::lround(100.0 * static_cast<double>(done) / static_cast<double>(runs_)) << " %), "
           << std::setprecision(3) << static_cast<double>(done) / t << " runs/s";
      if (done > 0 && done < runs_) {
        const long eta =
            std::lround(t / static_cast<double>(done) * static_cast<double>(runs_ - done));
        line << ", ETA ";
        if (eta >= 3600) line << eta / 3600 << " h ";
        if (eta >= 60) line << (eta / 60) % 60 << " min ";
        line << eta % 60 << " s";
      }
      if (redraw_) {
        progress() << "\r" << std::left << std::setw(static_cast<int>(width_)) << line.str()
                   << std::flush;
        width_ = std::max(width_, line.str().size());
      } else {
        progress() << line.str() << "\n";
      }
      printed_ = true;
    }
  }

  struct Seen {
    std::size_t offset = 0, lines = 0;
  };
  fs::path rows_dir_;
  std::string prefix_;
  std::size_t runs_;
  bool redraw_;
  std::chrono::steady_clock::time_point t0_;
  std::map<std::string, Seen> files_;
  std::size_t width_ = 0;
  bool printed_ = false;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::thread thread_;  // last: started when the rest is ready
};

// What one rank did, sent to rank 0 as text: "done failed errors" then one error per line.
struct RankOutcome {
  std::size_t done = 0, failed = 0, errors = 0;
  std::vector<std::string> messages;  // the first few
};
std::string encode(const RankOutcome& r) {
  std::string s = std::to_string(r.done) + " " + std::to_string(r.failed) + " " +
                  std::to_string(r.errors) + "\n";
  for (const auto& m : r.messages) s += m + "\n";
  return s;
}
RankOutcome decode(const std::string& text) {
  RankOutcome r;
  std::istringstream in(text);
  in >> r.done >> r.failed >> r.errors;
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    if (!line.empty()) r.messages.push_back(line);
  }
  return r;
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
  studies::CampaignState state;
  state.scenario_file = a.file;
  state.scenario_sha256 = datasets::file_sha256(a.file);
  state.runs_total = total;
  state.shard = a.shard;
  const bool resuming = !a.resume.empty();
  const std::string out_dir = resuming ? a.resume : a.out;
  const fs::path out(out_dir), rows_dir = out / "rows";
  const std::string csv = (out / "summary.csv").string();
  const std::string state_file = (out / "campaign.yaml").string();
  // Which runs this invocation makes (all ranks together): all, a shard, or what a resumed
  // campaign lacks; one flag per run.
  std::vector<char> todo(total, 0);
  std::size_t done_before = 0;
  if (resuming) {
    if (!a.shard.empty()) throw UsageError("--resume continues a campaign; it takes no --shard");
    std::vector<char> done;
    try {
      const studies::CampaignState previous = studies::read_campaign_state(a.resume);
      if (previous.scenario_sha256 != state.scenario_sha256) {
        throw UsageError("--resume " + a.resume + ": its runs are of another scenario file (" +
                         previous.scenario_file + ", sha256 " + previous.scenario_sha256 +
                         ") than " + a.file + " (sha256 " + state.scenario_sha256 + ")");
      }
      state.shard = previous.shard;
      // The rows of the summary and of journals a killed attempt left behind.
      done = studies::finished_runs(studies::campaign_row_files(a.resume), total);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--resume: ") + e.what());
    }
    for (std::size_t r = 0; r < total; ++r) {
      done_before += done[r];
      todo[r] = !done[r] && studies::in_shard(state.shard, r);
    }
  } else {
    try {
      (void)studies::shard_runs(a.shard.empty() ? "1/1" : a.shard, 0);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    for (std::size_t r = 0; r < total; ++r) todo[r] = studies::in_shard(a.shard, r);
  }
  const std::size_t runs = static_cast<std::size_t>(count_runs(todo));
  results() << "scenarios: " << a.file << ": " << f.controllers.size() << " controller(s) x "
            << f.scenarios.size() << " scenario(s) = " << total << " run(s)\n";
  summary()["file"] = a.file;
  summary()["runs_planned"] = runs;
  if (!a.shard.empty()) results() << "scenarios: shard " << a.shard << ": " << runs << " run(s)\n";
  if (resuming) {
    results() << "scenarios: resuming " << a.resume << ": " << done_before << " run(s) done, "
              << runs << " to run\n";
  }
  if (a.check_only) return;
  // The campaign directory, before any run: campaign.yaml (so that a killed campaign can be
  // resumed) and the journals' folder. A directory holding another campaign is continued with
  // --resume or replaced with --force, never mixed into.
  std::string setup_error;
  int attempt = 0;
  if (root) {
    try {
      const bool held = fs::exists(state_file) || fs::exists(csv) ||
                        (fs::is_directory(rows_dir) && !fs::is_empty(rows_dir));
      if (!resuming && held && !a.force) {
        throw UsageError(out_dir + " holds a campaign (campaign.yaml, summary.csv or rows/): " +
                         "`--resume " + out_dir + "` continues it, --force replaces it");
      }
      fs::create_directories(rows_dir);
      if (!resuming) {
        if (a.force) {
          // --force: the old campaign's rows go (its summary is replaced below).
          for (const auto& e : fs::directory_iterator(rows_dir)) fs::remove(e.path());
          fs::remove(csv);
        }
        studies::CampaignState fresh = state;
        const std::vector<std::size_t> scope =
            studies::shard_runs(a.shard.empty() ? "1/1" : a.shard, total);
        if (!scope.empty()) {
          fresh.missing_runs =
              studies::format_run_ranges({{scope.front(), scope.back()}}, scope.size());
        }
        write_output_file(state_file, studies::campaign_state_yaml(fresh), true);
      }
      attempt = next_attempt(rows_dir);
    } catch (const std::exception& e) {
      setup_error = e.what();
    }
  }
  if (!world.all(setup_error.empty())) {
    if (!setup_error.empty()) throw UsageError(setup_error);
    throw UsageError("scenarios (rank " + std::to_string(world.rank()) +
                     "): rank 0 could not set up " + out_dir);
  }
  attempt = world.broadcast(attempt);
  // Every rank writes its journal into OUT: under MPI it must be a folder all ranks share.
  if (!world.all(fs::exists(state_file))) {
    throw UsageError("scenarios (rank " + std::to_string(world.rank()) + "): --out " + out_dir +
                     " is not shared by every MPI rank (its campaign.yaml is not visible on " +
                     "every node); give a folder on a shared file system");
  }
  studies::ScenarioRunOptions o;
  o.keep_results = false;  // the rows stream to the journal
  std::size_t my_runs = runs;
  if (distributed || runs != total) {
    // Rank r of N takes every N-th run of this invocation's runs, from the r-th.
    std::size_t position = 0;
    for (std::size_t r = 0; r < total; ++r) {
      if (!todo[r]) continue;
      if (position++ % static_cast<std::size_t>(world.size()) ==
          static_cast<std::size_t>(world.rank())) {
        o.only_runs.push_back(r);
      }
    }
    my_runs = o.only_runs.size();
    if (my_runs == 0) o.only_runs.clear();
  }
  todo = {};
  o.jobs = a.jobs > 0 ? a.jobs : std::max(1u, std::thread::hardware_concurrency());
  if (!a.integrator.empty()) o.integrator = model::parse_integrator(a.integrator);
  if (!a.backend.empty()) {
    o.backend = a.backend;
    if (a.backend.rfind("udp://", 0) == 0) apply_link_options(a.link, o.link, "flexid scenarios");
    // Every run's log is kept, beside the summary (never replaced without --force).
    o.log_dir = (out / "logs").string();
    o.overwrite_logs = a.force;
    o.limits = a.limits;
    o.settle_s = a.settle_s;
    o.realtime = !a.no_realtime;
    results() << "scenarios: through the rig loop on " << a.backend << ", logs in " << o.log_dir
              << "\n";
  }
  // Ranks share the machine: no real-time priority for paced simulated runs.
  if (distributed) o.realtime = false;
  const std::string journal_prefix = "attempt-" + std::to_string(attempt) + "-rank-";
  datasets::AppendOnlyFile journal(
      (rows_dir / (journal_prefix + std::to_string(world.rank()) + ".csv")).string());
  journal.append(studies::campaign_summary_header());
  const auto t0 = std::chrono::steady_clock::now();
  RankOutcome mine;
  std::vector<studies::ScenarioResult> table;  // what the text table lists
  std::size_t failed_beyond_table = 0;
  // Ctrl-C: no new run starts, a run on a backend stops with its torque ramped to zero, and the
  // finished rows are merged and printed (exit 3).
  o.stop_request = &stop_flag();
  o.on_result = [&](const studies::ScenarioResult& r, std::size_t done, std::size_t of) {
    journal.append(studies::scenario_summary_row(r));
    ++mine.done;
    mine.failed += !r.pass;
    if (my_runs <= kTableRows || !r.pass) {
      if (table.size() < kTableRows) {
        table.push_back(r);
        table.back().log.resize(0, 0);
      } else {
        ++failed_beyond_table;
      }
    }
    detail() << "scenarios: [" << done << "/" << of << "] " << r.controller << " x " << r.scenario
             << " #" << r.repetition << ": " << (r.pass ? "pass" : "FAIL " + r.failed) << "\n";
  };
  // A run that cannot be made (its log file exists, its device fails) is left out; the others
  // go on, and --resume makes it again.
  o.on_error = [&](std::size_t, const std::string& error) {
    if (++mine.errors <= 10) mine.messages.push_back(error);
  };
  if (my_runs > 0) {
    const StopOnSignal stop;
    const bool tty = ::isatty(STDERR_FILENO) != 0;
    std::optional<CampaignProgress> bar;
    if (root && !quiet() && (a.progress || tty)) {
      bar.emplace(rows_dir, journal_prefix, runs, tty && !a.progress);
    }
    try {
      (void)studies::run_scenarios(f, o);
    } catch (const std::invalid_argument& e) {
      // Nothing ran (a controller that cannot be designed): said below, after the merge.
      ++mine.errors;
      mine.messages.insert(mine.messages.begin(), e.what());
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Rank 0 learns what every rank did; the rows themselves are in the journals.
  std::vector<std::string> rank_errors;
  RankOutcome all = mine;
  if (distributed) {
    const std::vector<std::string> texts = world.gather(encode(mine));
    // The other ranks are done: rank 0 reports their errors and sets the exit code (a rank
    // exiting non-zero now would make mpirun kill rank 0 in the middle of the merge).
    if (!root) return;
    all = {};
    for (std::size_t r = 0; r < texts.size(); ++r) {
      const RankOutcome o_r = decode(texts[r]);
      all.done += o_r.done;
      all.failed += o_r.failed;
      all.errors += o_r.errors;
      for (const auto& m : o_r.messages)
        rank_errors.push_back("rank " + std::to_string(r) + ": " + m);
    }
  } else {
    rank_errors = mine.messages;
  }
  // Every row file of the directory (the earlier summary, this attempt's journals, journals a
  // killed attempt left) into summary.csv in run order; then the journals go.
  const std::vector<std::string> row_files = studies::campaign_row_files(out_dir);
  studies::CampaignMerge m;
  try {
    datasets::release_input_file(csv);
    studies::CampaignMergeOptions mo;
    mo.runs_total = total;
    mo.shard = state.shard;
    m = studies::merge_campaign_rows(row_files, csv, mo, true);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("scenarios: ") + e.what());
  }
  state.runs_finished = m.rows;
  state.runs_failed = m.failed;
  state.missing_runs = studies::format_run_ranges(m.missing_ranges, m.missing, 100);
  datasets::release_input_file(state_file);  // read as input, rewritten on purpose
  write_output_file(state_file, studies::campaign_state_yaml(state), true);
  for (const auto& file : row_files) {
    if (file != csv) fs::remove(file);
  }
  std::error_code ignored;
  if (fs::is_empty(rows_dir, ignored)) fs::remove(rows_dir, ignored);
  record_written(state_file);
  record_written(csv);
  nlohmann::json rows = nlohmann::json::array();
  std::sort(table.begin(), table.end(),
            [](const auto& x, const auto& y) { return x.run_index < y.run_index; });
  if (!distributed && !table.empty()) {
    if (my_runs > kTableRows) {
      results() << "scenarios: the failed runs (every run is in " << csv << "):\n";
    }
    results() << std::left << std::setw(18) << "controller" << std::setw(22) << "scenario"
              << std::right << std::setw(5) << "rep" << std::setw(12) << "rms [m]" << std::setw(12)
              << "peak [m]" << std::setw(12) << "vib [m]" << std::setw(10) << "tau [Nm]"
              << std::setw(10) << "settle"
              << "  result\n";
  }
  for (const auto& r : table) {
    rows.push_back({{"run", r.run_index},
                    {"controller", r.controller},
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
  if (failed_beyond_table > 0) {
    results() << "scenarios: ... and " << failed_beyond_table << " more failed run(s) in " << csv
              << "\n";
  }
  const std::size_t passed = all.done - all.failed;
  results() << "scenarios: " << passed << "/" << all.done << " passed in " << std::setprecision(3)
            << wall << " s ";
  if (distributed) {
    results() << "on " << world.size() << " MPI ranks x " << o.jobs << " job(s)";
    summary()["ranks"] = world.size();
  } else {
    results() << "with " << o.jobs << " job(s)";
  }
  results() << "; wrote " << csv << "\n";
  // Under MPI rank 0 has only its own rows at hand: the campaign's are in summary.csv.
  if (!distributed) summary()["runs"] = rows;
  summary()["summary_csv"] = csv;
  summary()["runs_finished"] = all.done;
  summary()["passed"] = passed;
  summary()["wall_s"] = wall;
  summary()["jobs"] = o.jobs;
  summary()["campaign_runs_finished"] = m.rows;
  summary()["campaign_runs_missing"] = m.missing;
  if (resuming || !a.shard.empty() || m.missing > 0) {
    results() << "scenarios: " << out_dir << " holds " << m.rows << " of " << total
              << " run(s) of the campaign"
              << (state.shard.empty() ? "" : " (shard " + state.shard + ")");
    if (m.missing > 0) results() << "; missing: run " << state.missing_runs;
    results() << "\n";
  }
  const std::string resume_hint =
      " (`flexid scenarios run " + a.file + " --resume " + out_dir + "` runs the rest)";
  if (all.errors > 0) {
    std::string list;
    for (const auto& e : rank_errors) list += "\n  " + e;
    if (all.errors > rank_errors.size()) {
      list += "\n  ... (" + std::to_string(all.errors) + " in all)";
    }
    throw UsageError("scenarios: " + std::to_string(all.errors) +
                     " run(s) could not be made; the " + std::to_string(all.done) +
                     " finished run(s) are in " + csv + resume_hint + ":" + list);
  }
  if (stop_requested() || all.done < runs) {
    throw CommandExit(kExitInterrupted, "scenarios: interrupted after " + std::to_string(all.done) +
                                            " of " + std::to_string(runs) +
                                            " run(s); their rows are in " + csv + resume_hint);
  }
  if (m.failed > 0) {
    throw CommandExit(kExitCheckFailed, "scenarios: " + std::to_string(m.failed) + " of " +
                                            std::to_string(m.rows) +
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
  std::vector<std::string> files;
  studies::CampaignState first;
  for (std::size_t i = 0; i < a.dirs.size(); ++i) {
    studies::CampaignState st;
    try {
      st = studies::read_campaign_state(a.dirs[i]);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("scenarios merge: ") + e.what());
    }
    if (i == 0) first = st;
    if (st.scenario_sha256 != first.scenario_sha256) {
      throw UsageError("scenarios merge: " + a.dirs[i] +
                       ": a shard of another scenario file (sha256 " + st.scenario_sha256 + ", " +
                       st.scenario_file + ") than " + a.dirs[0] + " (sha256 " +
                       first.scenario_sha256 + ", " + first.scenario_file + ")");
    }
    if (st.runs_total != first.runs_total) {
      throw UsageError("scenarios merge: " + a.dirs[i] + ": " + std::to_string(st.runs_total) +
                       " runs in all, " + a.dirs[0] + ": " + std::to_string(first.runs_total));
    }
    const auto more = studies::campaign_row_files(a.dirs[i]);
    files.insert(files.end(), more.begin(), more.end());
  }
  std::filesystem::create_directories(a.out);
  const std::string csv = (std::filesystem::path(a.out) / "summary.csv").string();
  const std::string state_file = (std::filesystem::path(a.out) / "campaign.yaml").string();
  studies::CampaignMerge m;
  try {
    studies::CampaignMergeOptions mo;
    mo.runs_total = first.runs_total;
    mo.missing_is_error = true;
    m = studies::merge_campaign_rows(files, csv, mo, a.force);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("scenarios merge: ") + e.what() + " (`flexid scenarios run " +
                     first.scenario_file + " --resume DIR` on the directory that lacks them)");
  }
  studies::CampaignState merged = first;
  merged.shard.clear();
  merged.runs_finished = m.rows;
  merged.runs_failed = m.failed;
  merged.missing_runs.clear();
  write_output_file(state_file, studies::campaign_state_yaml(merged), a.force);
  record_written(state_file);
  record_written(csv);
  const std::size_t n = m.rows;
  summary() = {{"summary_csv", csv},
               {"parts", a.dirs},
               {"runs", n},
               {"passed", n - m.failed},
               {"scenario_sha256", first.scenario_sha256}};
  results() << "scenarios merge: " << a.dirs.size() << " part(s), " << n << " run(s), "
            << n - m.failed << " passed; wrote " << csv << "\n";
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
  r->add_flag("--progress", args->progress,
              "Print runs done / total and an ETA once a second, also when stderr is not a "
              "terminal (on a terminal it is on by default)");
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
