// Scenario campaigns at scale: runs per second of a 1000-run campaign on sim:fast through
// `flexid scenarios run` in one process (--jobs) and on MPI ranks (mpirun -n N, oversubscribed
// beyond the machine's cores), and the cost of what rank 0 does alone at the end (the merge of
// the ranks' journals into summary.csv), from which docs/benchmarks.md derives the serial
// fraction and a projection to 64 ranks. Wall time (UseRealTime): the campaign is processes.
#include <benchmark/benchmark.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "flexid/studies/campaign_state.hpp"

namespace {

namespace fs = std::filesystem;

constexpr int kRuns = 1000;

// 2 controllers x 500 runs of a 0.5 s move (0.6 s of 1 kHz simulated rig each on sim:fast).
const fs::path& campaign_dir() {
  static const fs::path dir = [] {
    const fs::path d =
        fs::temp_directory_path() / ("flexid-bench-campaign-" + std::to_string(getpid()));
    fs::create_directories(d);
    std::ofstream(d / "c.yaml") << R"(
name: bench-1000
task: {yf_m: -0.1, tf_s: 0.5, duration_s: 0.6}
controllers:
  torque: {type: inversion}
  joint: {type: inversion-joint}
scenarios:
  noisy:
    measurement_noise: {fraction: 0.01}
    repetitions: 500
limits: {rms_error_m: 0.05}
monte_carlo: {seed: 7}
)";
    return d;
  }();
  return dir;
}

// Exit 0, or 1 (runs over the file's limits): the campaign ran.
void run_or_skip(benchmark::State& state, const std::string& command) {
  const int status = std::system(command.c_str());
  if (!WIFEXITED(status) || WEXITSTATUS(status) > 1) {
    state.SkipWithError(("failed: " + command).c_str());
  }
}

// backend 1: through the rig loop on sim:fast (every run's log written and fsync'ed, as on a
// rig); 0: the in-process simulator (the default, CPU only).
std::string flexid_run(const std::string& out, int jobs, bool sim_fast) {
  return std::string(FLEXID_BINARY) + " scenarios run " + (campaign_dir() / "c.yaml").string() +
         " -q --force" + (sim_fast ? " --backend sim:fast" : "") + " --jobs " +
         std::to_string(jobs) + " --out " + (campaign_dir() / out).string() + " > /dev/null";
}

void set_counters(benchmark::State& state, int cores) {
  const double runs = static_cast<double>(kRuns) * static_cast<double>(state.iterations());
  state.counters["runs_per_s"] = benchmark::Counter(runs, benchmark::Counter::kIsRate);
  state.counters["runs_per_s_per_core"] =
      benchmark::Counter(runs / cores, benchmark::Counter::kIsRate);
}

int machine_cores() { return static_cast<int>(std::max(1u, std::thread::hardware_concurrency())); }

// One process, --jobs J threads: the baseline.
void BM_CampaignJobs(benchmark::State& state) {
  const int jobs = static_cast<int>(state.range(0));
  for (auto _ : state) run_or_skip(state, flexid_run("jobs", jobs, state.range(1) != 0));
  set_counters(state, std::min(jobs, machine_cores()));
}
BENCHMARK(BM_CampaignJobs)
    ->ArgsProduct({{1, 2}, {1, 0}})
    ->ArgNames({"jobs", "sim_fast"})
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

#ifdef FLEXID_MPIEXEC
// mpirun -n N flexid scenarios run --jobs 1: N ranks, one thread each (launch included).
void BM_CampaignRanks(benchmark::State& state) {
  const int ranks = static_cast<int>(state.range(0));
  const std::string mpirun = std::string(FLEXID_MPIEXEC) + " --oversubscribe -n " +
                             std::to_string(ranks) +
                             (geteuid() == 0 ? " --allow-run-as-root " : " ");
  for (auto _ : state) run_or_skip(state, mpirun + flexid_run("ranks", 1, state.range(1) != 0));
  set_counters(state, std::min(ranks, machine_cores()));
  state.counters["oversubscribed"] = ranks > machine_cores() ? 1 : 0;
}
BENCHMARK(BM_CampaignRanks)
    ->ArgsProduct({{1, 2, 4}, {1, 0}})
    ->ArgNames({"ranks", "sim_fast"})
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);
#endif

// Rank 0's serial part: N ranks' journals (rows interleaved across ranks, each in order) merged
// into the summary.
void BM_CampaignMerge(benchmark::State& state) {
  const auto rows = static_cast<std::size_t>(state.range(0));
  const int ranks = 4;
  const fs::path d = campaign_dir() / ("merge-" + std::to_string(rows));
  fs::create_directories(d / "rows");
  for (int r = 0; r < ranks; ++r) {
    std::ofstream j(d / "rows" / ("attempt-1-rank-" + std::to_string(r) + ".csv"));
    j << flexid::studies::campaign_summary_header();
    for (std::size_t i = static_cast<std::size_t>(r); i < rows; i += ranks) {
      j << i << ",torque,noisy," << i << ",1234567890123456789,0.000871318656,0.00168416875,"
        << "0.000450615786,0.0980224802,0.376,pass,,ok\n";
    }
  }
  const auto files = flexid::studies::campaign_row_files(d.string());
  flexid::studies::CampaignMergeOptions o;
  o.runs_total = rows;
  for (auto _ : state) {
    const auto m =
        flexid::studies::merge_campaign_rows(files, (d / "summary.csv").string(), o, true);
    benchmark::DoNotOptimize(m.rows);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(rows) * state.iterations());
}
BENCHMARK(BM_CampaignMerge)->Arg(1000)->Arg(1000000)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::error_code ignored;
  fs::remove_all(campaign_dir(), ignored);
  return 0;
}
