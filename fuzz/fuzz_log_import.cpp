// libFuzzer target: arbitrary bytes as a file from another tool and as a flexid log (with a
// sidecar) through read_any_log with a few option sets. Bad input must end in a std::exception;
// a crash, a hang, unbounded memory or a Dataset that breaks its invariants is a finding.
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "flexid/datasets/log_import.hpp"

namespace fd = flexid::datasets;

namespace {

struct Paths {
  std::string foreign;  // no sidecar: the importer
  std::string flexid;   // with a sidecar: the strict log reader
};

const Paths& paths() {
  static const Paths p = [] {
    std::string dir = (std::filesystem::temp_directory_path() / "flexid-fuzz-XXXXXX").string();
    if (!::mkdtemp(dir.data())) std::abort();
    Paths out{dir + "/in.csv", dir + "/run.csv"};
    fd::LogMetadata m;
    m.sample_period_s = 1e-3;
    m.columns = {"time_s", "torque_Nm"};
    m.start_time_utc = "2024-01-01T00:00:00.000Z";
    fd::write_log_metadata(fd::sidecar_path(out.flexid), m, true);
    static const std::string remove = dir;
    std::atexit([] { std::filesystem::remove_all(remove); });
    return out;
  }();
  return p;
}

void write(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) std::abort();
}

void read(const std::string& path, const fd::LogImportOptions& o) {
  std::vector<std::string> warnings;
  try {
    const fd::Dataset d = fd::read_any_log(path, o, &warnings);
    const double ts = d.sample_period_s();
    if (!(ts > 0.0) || !std::isfinite(ts) || d.samples() < 1 || !d.has("time_s")) __builtin_trap();
    if (!d.data().allFinite()) __builtin_trap();
    // Time strictly increases: the readers refuse a file whose time does not.
    const Eigen::VectorXd t = d.column("time_s");
    for (Eigen::Index k = 1; k < t.size(); ++k) {
      if (!(t(k) > t(k - 1))) __builtin_trap();
    }
  } catch (const std::exception&) {
    // Rejected input: what the reader is for.
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Paths& p = paths();
  write(p.foreign, data, size);
  write(p.flexid, data, size);

  read(p.foreign, {});
  fd::LogImportOptions ts;
  ts.sample_period_s = 1e-3;
  read(p.foreign, ts);
  fd::LogImportOptions plain;
  plain.plain_columns = {"time_s", "torque_Nm", "skip"};
  read(p.foreign, plain);
  fd::LogImportOptions own;
  own.plain_columns = {"u", "y"};
  own.sample_period_s = 0.01;
  read(p.foreign, own);
  fd::LogImportOptions mapped;
  mapped.column_map = {{"t", "time_s"}, {"u", "torque_Nm"}};
  mapped.skip_lines = 1;
  mapped.allow_missing_samples = true;
  mapped.required_columns = {"torque_Nm"};
  read(p.foreign, mapped);
  fd::LogImportOptions index;
  index.column_map = {{"index", "time_s"}};
  index.jitter_tolerance = 0.5;
  read(p.foreign, index);

  read(p.flexid, {});
  fd::LogImportOptions gaps;
  gaps.allow_missing_samples = true;
  read(p.flexid, gaps);
  return 0;
}
