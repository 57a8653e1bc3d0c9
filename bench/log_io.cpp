// Throughput of the experiment log: LogWriter (append rows) and LogReader (chunked read), in
// bytes per second of CSV, for a typical 8-column simulated log.
#include "flexid/datasets/log_io.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

namespace {

using flexid::datasets::LogMetadata;

LogMetadata metadata() {
  LogMetadata m;
  m.sample_period_s = 1e-3;
  m.columns = {"time_s",       "torque_cmd_Nm", "torque_Nm",    "joint_angle_rad",
               "gauge1_per_m", "gauge2_per_m",  "gauge3_per_m", "tip_m"};
  return m;
}

std::string temp_log(const char* name) {
  return (std::filesystem::temp_directory_path() / name).string();
}

void remove_log(const std::string& path) {
  std::filesystem::remove(path);
  std::filesystem::remove(flexid::datasets::sidecar_path(path));
}

void write_rows(const std::string& path, long rows) {
  flexid::datasets::LogWriterOptions o;
  o.overwrite = true;
  o.fsync_on_close = false;  // measure formatting and write(), not the disk
  flexid::datasets::LogWriter w(path, metadata(), o);
  std::vector<double> row(8);
  for (long k = 0; k < rows; ++k) {
    row[0] = k * 1e-3;
    for (int j = 1; j < 8; ++j) row[j] = std::sin(1e-3 * k * j) / 7.0;  // full-precision values
    w.append(row);
  }
  w.close();
}

void BM_LogWrite(benchmark::State& state) {
  const std::string path = temp_log("flexid-bench-write.csv");
  const long rows = state.range(0);
  for (auto _ : state) write_rows(path, rows);
  const auto bytes = std::filesystem::file_size(path);
  state.SetBytesProcessed(static_cast<int64_t>(bytes) * state.iterations());
  state.counters["rows_per_s"] =
      benchmark::Counter(static_cast<double>(rows), benchmark::Counter::kIsIterationInvariantRate);
  remove_log(path);
}
BENCHMARK(BM_LogWrite)->Arg(100000)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_LogRead(benchmark::State& state) {
  const std::string path = temp_log("flexid-bench-read.csv");
  const long rows = state.range(0);
  write_rows(path, rows);
  const auto bytes = std::filesystem::file_size(path);
  Eigen::MatrixXd chunk;
  for (auto _ : state) {
    auto r = flexid::datasets::LogReader::open(path);
    double sum = 0;
    while (Eigen::Index n = r.read(chunk, 4096)) sum += chunk(n - 1, 1);
    benchmark::DoNotOptimize(sum);
  }
  state.SetBytesProcessed(static_cast<int64_t>(bytes) * state.iterations());
  state.counters["rows_per_s"] =
      benchmark::Counter(static_cast<double>(rows), benchmark::Counter::kIsIterationInvariantRate);
  remove_log(path);
}
BENCHMARK(BM_LogRead)->Arg(100000)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
