// Files from other tools: the data rows, the sample period and the Dataset; load_any_log.
#include "flexid/datasets/log_import.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <stdexcept>

#include "file_util.hpp"
#include "log_import_internal.hpp"

namespace flexid::datasets {
namespace detail {

LoadedLog Importer::run() {
  check_options();
  read_first_line();
  name_columns();
  apply_map();
  check_names();
  read_rows();
  decide_index();
  return assemble();
}

void Importer::read_rows() {
  kept_.clear();
  for (std::size_t j = 0; j < cols_.size(); ++j) {
    if (cols_[j].keep) kept_.push_back(j);
  }
  // The first line is data in a headerless file.
  if (!header_) {
    const std::vector<std::string_view> first(first_cells_.begin(), first_cells_.end());
    add_row(first, first_line_, first_terminated_);
  }
  std::string_view line;
  bool terminated = false;
  while (!done_ && lines_.next(line, terminated)) {
    if (is_comment_or_blank(line)) continue;
    split(line, sep_, cells_);
    add_row(cells_, lines_.line_number(), terminated);
  }
  if (rows_ == 0) {
    throw std::invalid_argument(
        at(first_line_) + ": no complete data row (expected lines of " +
        std::to_string(cols_.size()) + " numbers after the header" +
        (warnings_.empty() ? std::string(")") : "; " + warnings_.back() + ")"));
  }
}

// Parses one line into values_; an unterminated last line that does not parse was cut short
// while being written: dropped with a warning, as the log reader does.
void Importer::add_row(const std::vector<std::string_view>& cells, std::int64_t ln,
                       bool terminated) {
  std::string error;
  const std::size_t n = cols_.size();
  if (cells.size() < n) {
    error = at(ln, cells.size()) + ": missing cell: the line has " + std::to_string(cells.size()) +
            " cells, expected " + std::to_string(n) + " (" + names_for_message() + ")";
  } else if (cells.size() > n) {
    error = at(ln) + ":" + std::to_string(n + 1) + ": the line has " +
            std::to_string(cells.size()) + " cells, expected " + std::to_string(n) + " (" +
            names_for_message() + ")";
  }
  const std::size_t old = values_.size();
  for (std::size_t k = 0; error.empty() && k < kept_.size(); ++k) {
    const std::size_t j = kept_[k];
    double v = 0.0;
    switch (parse_cell(cells[j], v)) {
      case CellStatus::kOk:
        values_.push_back(v);
        break;
      case CellStatus::kEmpty:
        error = at(ln, j) + ": empty cell, expected a number";
        break;
      case CellStatus::kNotNumber:
        error = at(ln, j) + ": " + shown(unquote(cells[j])) + " is not a number";
        break;
      case CellStatus::kNotFinite:
        error = at(ln, j) + ": " + shown(unquote(cells[j])) +
                " is not a finite number (NaN and Inf are not allowed in a log)";
        break;
    }
  }
  if (!terminated && !error.empty()) {
    values_.resize(old);
    done_ = true;
    warnings_.push_back(at(ln) + ": last line is incomplete (no line end; the file was cut short " +
                        "while being written?): dropped it, kept " + std::to_string(rows_) +
                        " complete rows (" + error + ")");
    return;
  }
  if (!error.empty()) {
    values_.resize(old);
    throw std::invalid_argument(error);
  }
  if (!terminated) {
    warnings_.push_back(at(ln) + ": the last line has no line end: kept it (if the file was cut " +
                        "short while being written, its last value may be cut short too)");
  }
  row_lines_.push_back(ln);
  ++rows_;
}

std::string Importer::names_for_message() const {
  std::vector<std::string> names;
  for (const auto& c : cols_) names.push_back(c.file_name);
  return join(names);
}

double Importer::value(std::size_t row, std::size_t kept_index) const {
  return values_[row * kept_.size() + kept_index];
}

// pandas' unnamed index is dropped when it holds 0, 1, 2, ... (or k0, k0 + 1, ... after
// slicing a frame; R's row names 1, 2, 3, ...): row numbers, never time. Anything else is
// data the user may want, kept as column "index".
void Importer::decide_index() {
  if (cols_.empty() || !cols_[0].unnamed_index || cols_[0].mapped) return;
  const double k0 = value(0, 0);
  bool range = std::floor(k0) == k0 && std::abs(k0) < 1e15;
  std::int64_t bad = -1;
  for (std::size_t i = 1; range && i < rows_; ++i) {
    if (value(i, 0) != k0 + static_cast<double>(i)) {
      range = false;
      bad = static_cast<std::int64_t>(i);
    }
  }
  if (range) {
    drop_index_ = true;
    return;
  }
  for (std::size_t j = 1; j < cols_.size(); ++j) {
    if (cols_[j].keep && cols_[j].name == "index") {
      const std::int64_t ln = row_lines_[bad < 0 ? 0 : bad];
      throw std::invalid_argument(at(ln, 0) + ": the unnamed first column is not a row index (0, " +
                                  "1, 2, ...) and its name 'index' is taken by column " +
                                  std::to_string(j + 1) + ": give the first column a name");
    }
  }
}

LoadedLog Importer::assemble() {
  std::vector<std::size_t> out;  // indices into kept_
  for (std::size_t k = 0; k < kept_.size(); ++k) {
    if (!(drop_index_ && kept_[k] == 0)) out.push_back(k);
  }
  if (out.empty()) {
    throw std::invalid_argument(path_ + ": no data columns (the file holds only a row index)");
  }
  const double ts = sample_period();
  std::vector<std::string> names;
  const bool generated = time_col_ < 0;
  if (generated) names.emplace_back(columns::kTime);
  for (std::size_t k : out) names.push_back(cols_[kept_[k]].name);
  const Eigen::Index nr = static_cast<Eigen::Index>(rows_);
  Eigen::MatrixXd data(nr, static_cast<Eigen::Index>(names.size()));
  for (Eigen::Index i = 0; i < nr; ++i) {
    Eigen::Index j = 0;
    if (generated) data(i, j++) = static_cast<double>(i) * ts;
    for (std::size_t k : out) data(i, j++) = value(static_cast<std::size_t>(i), k);
  }
  LoadedLog log{Dataset(names, std::move(data), ts), {}, std::move(warnings_)};
  LogMetadata& m = log.metadata;
  m.source = "import";
  m.flexid_version.clear();
  m.sample_period_s = ts;
  m.columns = names;
  m.extra["import_file"] = path_;
  std::string file_names;  // as in the file: pandas' index column has no name
  for (std::size_t j = 0; j < cols_.size(); ++j) {
    if (j) file_names += ',';
    if (!cols_[j].unnamed_index) file_names += cols_[j].file_name;
  }
  m.extra["import_columns"] = file_names;
  std::vector<std::string> map;
  for (const auto& [k, v] : o_.column_map) map.push_back(k + "=" + v);
  if (!map.empty()) m.extra["import_map"] = join(map, ",");
  log.data.metadata = m.flatten();
  return log;
}

// The given period, or the mean interval of the time stamps; every interval is checked
// against it (jitter, missing samples) as the log reader does.
double Importer::sample_period() {
  double ts = o_.sample_period_s;
  if (time_col_ < 0) return ts;
  const std::size_t tk = static_cast<std::size_t>(
      std::find(kept_.begin(), kept_.end(), static_cast<std::size_t>(time_col_)) - kept_.begin());
  const auto t = [&](std::size_t i) { return value(i, tk); };
  const std::size_t tcol = static_cast<std::size_t>(time_col_);
  for (std::size_t i = 1; i < rows_; ++i) {
    const double dt = t(i) - t(i - 1);
    if (dt == 0.0) {
      throw std::invalid_argument(at(row_lines_[i], tcol) + ": repeated time stamp " +
                                  format_double(t(i)) + " s (time stamps must increase)");
    }
    if (dt < 0.0) {
      throw std::invalid_argument(at(row_lines_[i], tcol) + ": time goes backwards from " +
                                  format_double(t(i - 1)) + " to " + format_double(t(i)) +
                                  " s (time stamps must increase)");
    }
  }
  const bool estimated = !(ts > 0.0);
  if (estimated) {
    if (rows_ < 2) {
      throw std::invalid_argument(at(row_lines_[0]) + ": one data row and no sample period " +
                                  "(give it as sample_period_s, --ts SECONDS)");
    }
    // Mean interval over the whole span: exact for rounded time stamps (0.000333, 0.000667,
    // 0.001 at 3 kHz), where the first interval is off by the rounding.
    double periods = static_cast<double>(rows_ - 1);
    if (o_.allow_missing_samples) {
      std::vector<double> dt(rows_ - 1);
      for (std::size_t i = 1; i < rows_; ++i) dt[i - 1] = t(i) - t(i - 1);
      // The lower median: a typical single interval while fewer than half are gaps.
      const auto mid = dt.begin() + static_cast<std::ptrdiff_t>((dt.size() - 1) / 2);
      std::nth_element(dt.begin(), mid, dt.end());
      const double median = *mid;
      periods = 0.0;
      for (std::size_t i = 1; i < rows_; ++i) {
        periods += std::max(1.0, std::round((t(i) - t(i - 1)) / median));
      }
    }
    ts = (t(rows_ - 1) - t(0)) / periods;
    if (!(ts > 0.0) || !std::isfinite(ts)) {
      throw std::invalid_argument(at(row_lines_[0], tcol) + ": time stamps from " +
                                  format_double(t(0)) + " to " + format_double(t(rows_ - 1)) +
                                  " s give no usable sample period");
    }
  }
  const double jitter = o_.jitter_tolerance;
  std::int64_t missing = 0, longest = 0;
  for (std::size_t i = 1; i < rows_; ++i) {
    const double dt = t(i) - t(i - 1);
    if (o_.allow_missing_samples) {
      const double p = std::round(dt / ts);
      if (p >= 2.0 && p < 1e12 && std::abs(dt - p * ts) <= jitter * ts) {
        missing += static_cast<std::int64_t>(p) - 1;
        longest = std::max(longest, static_cast<std::int64_t>(p));
        continue;
      }
    }
    if (!(std::abs(dt - ts) <= jitter * ts)) {
      throw std::invalid_argument(
          at(row_lines_[i], tcol) + ": sample interval " + format_double(dt) +
          " s differs from the sample period " + format_double(ts) + " s" +
          (estimated ? " (the mean interval)" : "") + " by more than " +
          format_double(jitter * 100.0) + " % (missing samples or timing jitter)");
    }
  }
  if (missing > 0) {
    warnings_.push_back(path_ + ": " + std::to_string(missing) + " samples missing (gaps in " +
                        "time_s, the longest " + std::to_string(longest) +
                        " periods): the rows are not uniformly sampled");
  }
  return ts;
}

}  // namespace detail

LoadedLog load_any_log(const std::string& path, const LogImportOptions& options) {
  const std::string side = sidecar_path(path);
  if (std::filesystem::exists(side)) {
    // A flexid log: its own strict reader, and nothing to map.
    if (!options.column_map.empty() || !options.plain_columns.empty() || options.skip_lines != 0) {
      throw std::invalid_argument(path + ": a flexid log (its sidecar '" + side + "' exists): " +
                                  "column_map (--map), plain_columns (--columns) and skip_lines " +
                                  "(--skip-lines) apply only to files from other tools");
    }
    LogReadOptions ro;
    ro.jitter_tolerance = options.jitter_tolerance;
    ro.required_columns = options.required_columns;
    ro.sample_period_s = options.sample_period_s;
    ro.allow_missing_samples = options.allow_missing_samples;
    return load_log(path, ro);
  }
  return detail::Importer(path, options).run();
}

Dataset read_any_log(const std::string& path, const LogImportOptions& options,
                     std::vector<std::string>* warnings) {
  LoadedLog l = load_any_log(path, options);
  if (warnings) warnings->insert(warnings->end(), l.warnings.begin(), l.warnings.end());
  return std::move(l.data);
}

}  // namespace flexid::datasets
