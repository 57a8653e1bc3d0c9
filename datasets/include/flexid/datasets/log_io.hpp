#pragma once
// The flexid experiment log (docs/log-format.md): <log>.csv holds one header line of column
// names that carry their units (time_s, torque_Nm, ...) and one line per sample, comma
// separated, nothing else, so pandas.read_csv and MATLAB readtable read it as is; <log>.yaml
// (the sidecar: run.csv -> run.yaml) holds the metadata. Simulated and real logs use the same
// format.
//
// LogWriter appends rows and flushes them regularly (a kill -9 loses at most the last
// flush_interval_s of data) and never replaces an existing file unless told to. LogReader
// streams a log in chunks with memory independent of the file size, and checks everything:
// header, cells, time stamps, sample period; warnings (e.g. a truncated last line) are returned
// as data. read_log() is the convenience that returns a Dataset.
#include <Eigen/Dense>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/params.hpp"
#include "flexid/version.hpp"

namespace flexid::datasets {

/// Column names: the canonical ones of dataset.hpp, gaugeN_per_m for any N >= 1, and
/// extensions "ctrl_<name>_<unit>" (controller signals) and "sim_<name>_<unit>" (simulation
/// truth other than tip_m) with a unit suffix from column_units().
bool is_known_column(std::string_view name);
/// The canonical column names of dataset.hpp (time_s, torque_cmd_Nm, ..., tip_ref_m), in order.
const std::vector<std::string>& canonical_column_names();
/// The unit of a known column, e.g. "N m" for torque_Nm, "1/m" for gauge1_per_m; throws
/// std::invalid_argument for an unknown name.
std::string column_unit(std::string_view name);
/// Unit suffixes accepted in extension columns, with their unit: {"_Nm", "N m"}, ...
const std::vector<std::pair<std::string, std::string>>& column_units();

/// Sensor set-up and calibration recorded with a log. A gauge reads
/// gain * curvature + offset (+ noise); the log's gauge columns hold curvature in 1/m after
/// calibration, these values say how the raw bridge was mapped.
struct SensorInfo {
  double encoder_counts_per_rev = 0.0;  ///< 0: unknown / not quantized.
  std::vector<double> gauge_positions_m;
  std::vector<double> gauge_gain;
  std::vector<double> gauge_offset_per_m;
  std::vector<double> gauge_noise_std_per_m;
};

struct ControllerInfo {
  std::string type = "none";  ///< "none" (open-loop torque), "joint-pd", ...
  std::string description;
  std::map<std::string, double> gains;  ///< e.g. {"kp", 600}, {"kv", 8}.
};

/// controller.gains of a joint-PD loop: kp, kv and velocity_filter_hz (model/joint_loop.hpp),
/// what every writer of a joint-PD log records (experiments, `flexid rig excite`).
std::map<std::string, double> joint_loop_gains(const model::JointPdGains& g);
/// The joint loop a log was recorded under, read back typed from its metadata
/// (controller.gains.kp, .kv, .velocity_filter_hz; 0 Hz when the filter is not recorded), or
/// nothing when kp or kv is missing. Throws std::invalid_argument naming the key when a recorded
/// value is not a number or not a valid gain.
std::optional<model::JointPdGains> recorded_joint_loop(
    const std::map<std::string, std::string>& metadata);

struct LogMetadata {
  double sample_period_s = 0.0;
  std::string source = "simulation";  ///< "simulation", "rig" or "import".
  std::string flexid_version = FLEXID_VERSION;
  std::string start_time_utc;        ///< ISO 8601; LogWriter fills it when empty.
  std::vector<std::string> columns;  ///< Same as the CSV header; LogWriter fills it.
  std::string preset;                ///< Preset the parameters came from, "" if from a file.
  bool has_params = false;
  model::PhysicalParams params;
  int elements = 0;   ///< Hermite elements of the simulation (0: not simulated).
  std::string input;  ///< Excitation spec (excitation.hpp syntax).
  std::string seed;   ///< Noise seed, as text ("" when none).
  SensorInfo sensors;
  ControllerInfo controller;
  std::map<std::string, std::string> extra;  ///< Free-form key/value pairs.

  /// Flattened "key" -> "text" form used for Dataset::metadata ("params.beam_length_m", ...).
  std::map<std::string, std::string> flatten() const;
};

/// The rig parameters a command uses with a log: a parameter file when given, else a preset when
/// given, else those the log's sidecar recorded. Throws std::invalid_argument naming `where`
/// when none of the three is there.
model::PhysicalParams rig_params_for_log(const LogMetadata& metadata,
                                         const std::string& params_file, const std::string& preset,
                                         const std::string& where);

/// The sidecar of a log: run.csv -> run.yaml (a path not ending in .csv gets .yaml appended).
std::string sidecar_path(const std::string& log_path);
/// Reads a sidecar; throws std::invalid_argument naming the file and key on a bad document.
LogMetadata read_log_metadata(const std::string& sidecar_file);
void write_log_metadata(const std::string& sidecar_file, const LogMetadata& m, bool overwrite);

struct LogWriterOptions {
  bool overwrite = false;  ///< Replace existing log and sidecar files.
  /// Wall-clock interval between flushes to the operating system: the most a kill -9 loses.
  double flush_interval_s = 0.05;
  std::size_t max_buffer_bytes = 1 << 20;  ///< Flush earlier when this much is buffered.
  bool fsync_on_close = true;
};

/// Appends rows to a new log. Not thread-safe: one writer thread owns it. Whole rows only reach
/// the file, so a reader of a killed writer's log sees complete lines (plus at most one
/// partial line when the kill hit a write, which the reader drops with a warning).
class LogWriter {
 public:
  /// Creates path and its sidecar; throws std::runtime_error naming the file when either
  /// exists (and !overwrite) or cannot be created, std::invalid_argument for unknown or
  /// duplicate column names, a missing time_s first column or a non-positive sample period.
  LogWriter(const std::string& path, LogMetadata metadata, const LogWriterOptions& options = {});
  ~LogWriter();
  LogWriter(LogWriter&&) noexcept;
  LogWriter& operator=(LogWriter&&) noexcept;

  /// One sample, in the order of metadata.columns. Throws std::invalid_argument on a wrong
  /// size, a non-finite value or a time stamp not after the previous one.
  void append(std::span<const double> row);
  void append(const Eigen::Ref<const Eigen::VectorXd>& row);
  /// Writes buffered rows to the file now.
  void flush();
  /// Flushes, fsyncs (option) and closes; further appends throw. Idempotent.
  void close();

  std::int64_t rows_written() const;
  const std::string& path() const;
  const LogMetadata& metadata() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Writes a whole Dataset as a log (columns in the Dataset's order; time_s must be first or is
/// generated as k * Ts when absent). metadata.sample_period_s/columns are taken from the data.
void write_log(const std::string& path, const Dataset& data, LogMetadata metadata,
               const LogWriterOptions& options = {});

struct LogReadOptions {
  /// Allowed |t_k - t_{k-1} - Ts| as a fraction of Ts.
  double jitter_tolerance = 0.01;
  /// Columns that must be present (time_s always is).
  std::vector<std::string> required_columns;
  /// Sample period when the sidecar is missing (then a warning) or to check against it; 0: from
  /// the sidecar, or else from the first two time stamps.
  double sample_period_s = 0.0;
  /// false: a missing sidecar is an error.
  bool allow_missing_sidecar = true;
  /// Accept intervals that are a whole number of sample periods (within jitter_tolerance):
  /// samples missing from a rig log where the loop skipped a superseded or lost sensor packet.
  /// The reader then warns once with the count and the longest gap. Off by default: time-series
  /// identification assumes uniform sampling, so it must not see gaps silently.
  bool allow_missing_samples = false;
};

/// Plain numeric files from other rigs: no header, whitespace or comma separated.
struct PlainFormat {
  /// Role of each column in file order: a known column name, or "" / "skip" to ignore it.
  /// Without a time_s column, time is k * sample_period_s (k from 0).
  std::vector<std::string> columns;
  double sample_period_s = 0.0;  ///< Required (> 0).
  int skip_lines = 0;            ///< Leading lines to ignore (e.g. another tool's header).
  double jitter_tolerance = 0.01;
};

/// Streams a log or a plain numeric file. Every error is std::invalid_argument whose message
/// starts "file:line:column:" (column counted from 1, with its name) and says what was expected;
/// std::runtime_error when the file cannot be opened.
class LogReader {
 public:
  static LogReader open(const std::string& path, const LogReadOptions& options = {});
  static LogReader open_plain(const std::string& path, const PlainFormat& format);
  ~LogReader();
  LogReader(LogReader&&) noexcept;
  LogReader& operator=(LogReader&&) noexcept;

  /// Column names of the rows read() returns (for plain files: the roles kept, time_s first).
  const std::vector<std::string>& columns() const;
  double sample_period_s() const;
  const LogMetadata& metadata() const;

  /// Reads up to max_rows rows into chunk (resized to rows x columns()); returns the number of
  /// rows read, 0 at the end of the file.
  Eigen::Index read(Eigen::MatrixXd& chunk, Eigen::Index max_rows = 4096);
  bool done() const;
  std::int64_t rows_read() const;
  /// Problems that did not stop reading ("file:line: ..."), e.g. a dropped truncated last line.
  const std::vector<std::string>& warnings() const;

 private:
  struct Impl;
  explicit LogReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct LoadedLog {
  Dataset data;
  LogMetadata metadata;
  std::vector<std::string> warnings;
};
/// Reads a whole log (throws when it holds no complete data row).
LoadedLog load_log(const std::string& path, const LogReadOptions& options = {});
/// The same, returning the Dataset (metadata flattened into Dataset::metadata); warnings are
/// appended to *warnings when given.
Dataset read_log(const std::string& path, const LogReadOptions& options = {},
                 std::vector<std::string>* warnings = nullptr);
/// Reads a whole plain numeric file.
Dataset read_plain_log(const std::string& path, const PlainFormat& format,
                       std::vector<std::string>* warnings = nullptr);

}  // namespace flexid::datasets
