#pragma once
// Reading the logs users actually have (docs/log-format.md, "Logs from other tools"): a flexid
// log (CSV + sidecar) exactly as read_log() reads it, and otherwise a file from another tool:
// a CSV with a header of its own column names, pandas' DataFrame.to_csv output (an unnamed
// index column first), a whitespace-separated file such as MATLAB's save -ascii (no header),
// with '#' comment lines anywhere and a preamble of skip_lines lines. Foreign column names are
// kept as they are unless column_map gives them a flexid role (torque_Nm, joint_angle_rad, ...).
#include <map>
#include <string>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_io.hpp"

namespace flexid::datasets {

struct LogImportOptions {
  /// File column name -> flexid column name (its role), e.g. {"u", "torque_Nm"}, {"t", "time_s"}.
  /// Every role must be a known column (is_known_column), every name a column of the file.
  /// Columns not in the map keep their own names. Not allowed for a flexid log.
  std::map<std::string, std::string> column_map;
  /// Headerless file: the name of each column in file order (a flexid name, an own name that is
  /// not a near-miss of a flexid name, or "" / "skip" to drop it). Empty: the file must have a
  /// header line. Not allowed for a flexid log or a file with a header.
  std::vector<std::string> plain_columns;
  /// Lines to ignore before the header or the data (another tool's preamble). Not allowed for a
  /// flexid log.
  int skip_lines = 0;
  /// Sample period [s]. Required when the file has no time_s column (time is then k * Ts); with
  /// one, every interval is checked against it. 0: from the sidecar (flexid log) or the time
  /// stamps (the mean interval).
  double sample_period_s = 0.0;
  /// Allowed |t_k - t_{k-1} - Ts| as a fraction of Ts.
  double jitter_tolerance = 0.01;
  /// Columns that must be present after mapping (time_s is generated when absent).
  std::vector<std::string> required_columns;
  /// As LogReadOptions::allow_missing_samples: intervals of a whole number of periods are
  /// accepted with one warning. Off: time-series identification assumes uniform sampling.
  bool allow_missing_samples = false;
};

/// Reads a flexid log (its sidecar exists: read_log() with the matching LogReadOptions) or
/// imports a file from another tool. Imported data has the file's columns in file order
/// (mapped names, the index column dropped), time_s first when it was generated; its
/// metadata has source "import", the sample period, columns, and extra.import_file,
/// extra.import_columns (the file's own names) and extra.import_map. Errors are
/// std::invalid_argument "file:line:column (name): ..." saying what was expected;
/// std::runtime_error when the file cannot be opened. Lines longer than 1 MiB are errors.
LoadedLog load_any_log(const std::string& path, const LogImportOptions& options = {});
/// The same, returning the Dataset (metadata flattened into Dataset::metadata); warnings are
/// appended to *warnings when given.
Dataset read_any_log(const std::string& path, const LogImportOptions& options = {},
                     std::vector<std::string>* warnings = nullptr);

}  // namespace flexid::datasets
