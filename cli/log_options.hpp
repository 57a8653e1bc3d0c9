#pragma once
// The options every command that reads a log takes, so each reads the logs users have: flexid
// logs, CSVs with their own column names, pandas and MATLAB output (docs/log-format.md, "Logs
// from other tools").
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_import.hpp"
#include "flexid/ident/frf.hpp"

namespace flexid::cli {

struct LogOptions {
  std::string columns;  ///< --columns: headerless file, roles in file order, comma separated.
  double ts = 0.0;      ///< --ts [s]: needed without a time_s column; 0: not given.
  std::vector<std::string> map;  ///< --map NAME=ROLE entries, each possibly comma separated.
  int skip_lines = 0;            ///< --skip-lines: preamble lines before the header or data.
};

/// Registers --columns, --ts, --map (repeatable) and --skip-lines on cmd.
void add_log_options(CLI::App* cmd, LogOptions& o);

/// The import options o gives, on top of base (jitter tolerance, required columns, missing
/// samples: what the command needs). Throws UsageError for bad option syntax (a --map entry
/// that is not NAME=ROLE, a name mapped twice, a negative --ts or --skip-lines).
datasets::LogImportOptions import_options(const LogOptions& o,
                                          datasets::LogImportOptions base = {});

/// Reads the log at path (datasets::load_any_log with import_options(o, base)) and prints its
/// warnings to stderr ("flexid: warning: ..."). Bad data and bad roles or names are
/// std::invalid_argument naming the file, line and column.
datasets::LoadedLog load_full_log(const std::string& path, const LogOptions& o,
                                  const datasets::LogImportOptions& base = {});
/// The same, returning the Dataset.
datasets::Dataset load_log(const std::string& path, const LogOptions& o,
                           const datasets::LogImportOptions& base = {});

/// --method of flexid frf and --frf of identify tfest: welch, lpm or lrm.
ident::FrfMethod frf_method(const std::string& name);

}  // namespace flexid::cli
