// LogReader (logs with a header, plain numeric files) and load_log / read_log / read_plain_log.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <stdexcept>

#include "file_util.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "line_reader.hpp"

namespace flexid::datasets {
namespace {

using detail::CellStatus;
using detail::join;
using detail::trim;
CellStatus parse_cell(std::string_view cell, double& out) {
  return detail::parse_number_cell(trim(cell), out);
}

using detail::LineReader;

}  // namespace

struct LogReader::Impl {
  std::string path;
  std::unique_ptr<LineReader> lines;
  LogMetadata meta;
  std::vector<std::string> out_columns;
  std::vector<std::string> warnings;
  bool plain = false;
  // Per file column: destination column in the output (-1: skipped) and name for messages.
  std::vector<int> dest;
  std::vector<std::string> file_names;
  int time_out = -1;  // output column holding time, -1: generated
  bool generated_time = false;
  double ts = 0.0;
  double jitter = 0.01;
  bool allow_gaps = false;
  std::int64_t missing_samples = 0, longest_gap_periods = 0;
  bool ts_from_data = false;  // no sidecar and no option: taken from the first interval
  double prev_time = 0.0;
  std::int64_t rows = 0;
  bool finished = false;
  std::vector<double> cells;                 // file cells of the current line
  std::vector<std::vector<double>> pending;  // rows parsed ahead (sample period inference)

  std::string at(std::int64_t line) const { return path + ":" + std::to_string(line); }
  std::string at(std::int64_t line, std::size_t col) const {
    return at(line) + ":" + std::to_string(col + 1) + " (" + file_names[col] + ")";
  }

  // Splits and parses one line into cells. Returns false (with message) on any problem.
  bool parse_line(std::string_view line, std::int64_t ln, std::string& error) {
    cells.clear();
    const std::size_t n = file_names.size();
    std::size_t col = 0;
    const bool comma = !plain || line.find(',') != std::string_view::npos;
    std::size_t pos = 0;
    const auto add = [&](std::string_view cell) -> bool {
      if (col >= n) {
        error = at(ln) + ": expected " + std::to_string(n) + " cells (" + join(file_names) +
                "), got more";
        return false;
      }
      double v = 0.0;
      switch (parse_cell(cell, v)) {
        case CellStatus::kOk:
          break;
        case CellStatus::kEmpty:
          error = at(ln, col) + ": empty cell, expected a number";
          return false;
        case CellStatus::kNotNumber:
          error = at(ln, col) + ": '" + std::string(trim(cell)) + "' is not a number";
          return false;
        case CellStatus::kNotFinite:
          error = at(ln, col) + ": '" + std::string(trim(cell)) +
                  "' is not a finite number (NaN and Inf are not allowed in a log)";
          return false;
      }
      cells.push_back(v);
      ++col;
      return true;
    };
    if (comma) {
      for (;;) {
        const std::size_t c = line.find(',', pos);
        if (!add(line.substr(pos, c == std::string_view::npos ? std::string_view::npos : c - pos)))
          return false;
        if (c == std::string_view::npos) break;
        pos = c + 1;
      }
    } else {
      while (pos < line.size()) {
        while (pos < line.size() && (line[pos] == ' ' || line[pos] == '\t' || line[pos] == '\r'))
          ++pos;
        if (pos >= line.size()) break;
        std::size_t e = pos;
        while (e < line.size() && line[e] != ' ' && line[e] != '\t' && line[e] != '\r') ++e;
        if (!add(line.substr(pos, e - pos))) return false;
        pos = e;
      }
    }
    if (col != n) {
      error = at(ln) + ": expected " + std::to_string(n) + " cells (" + join(file_names) +
              "), got " + std::to_string(col);
      return false;
    }
    return true;
  }

  void finish() {
    finished = true;
    if (missing_samples > 0) {
      warnings.push_back(path + ": " + std::to_string(missing_samples) +
                         " samples missing (gaps in time_s, the longest " +
                         std::to_string(longest_gap_periods) +
                         " periods): the rows are not uniformly sampled");
    }
  }

  // Next complete row into `row` (output layout); false at the end.
  bool next_row(std::vector<double>& row) {
    if (finished) return false;
    std::string_view line;
    bool terminated = false;
    for (;;) {
      if (!lines->next(line, terminated)) {
        finish();
        return false;
      }
      const std::int64_t ln = lines->line_number();
      if (trim(line).empty()) {
        if (terminated && !lines->at_end()) {
          warnings.push_back(at(ln) + ": blank line skipped");
        }
        continue;
      }
      std::string error;
      const bool ok = parse_line(line, ln, error);
      if (!terminated) {
        // LogWriter ends every row with a newline: a last line without one was cut short
        // (the writer was killed or the disk filled up), even when it happens to parse.
        warnings.push_back(at(ln) + ": last line is incomplete (no line end; the log was cut " +
                           "short while being written): dropped it, kept " +
                           std::to_string(rows + static_cast<std::int64_t>(pending.size())) +
                           " complete rows");
        finish();
        return false;
      }
      if (!ok) throw std::invalid_argument(error);
      row.assign(out_columns.size(), 0.0);
      for (std::size_t j = 0; j < cells.size(); ++j) {
        if (dest[j] >= 0) row[dest[j]] = cells[j];
      }
      const std::int64_t index = rows + static_cast<std::int64_t>(pending.size());
      if (generated_time) {
        row[time_out] = static_cast<double>(index) * ts;
      } else if (index > 0) {
        check_time(row[time_out], ln);
      }
      prev_time = row[time_out];
      return true;
    }
  }

  void check_time(double t, std::int64_t ln) {
    const std::size_t tcol =
        static_cast<std::size_t>(std::find(dest.begin(), dest.end(), time_out) - dest.begin());
    const double dt = t - prev_time;
    if (dt == 0.0) {
      throw std::invalid_argument(at(ln, tcol) + ": repeated time stamp " +
                                  detail::format_double(t) + " s (expected " +
                                  detail::format_double(prev_time + ts) + " s)");
    }
    if (dt < 0.0) {
      throw std::invalid_argument(at(ln, tcol) + ": time goes backwards from " +
                                  detail::format_double(prev_time) + " to " +
                                  detail::format_double(t) + " s (time stamps must increase)");
    }
    if (allow_gaps && ts > 0.0) {
      const double periods = std::round(dt / ts);
      if (periods >= 2.0 && std::abs(dt - periods * ts) <= jitter * ts) {
        missing_samples += static_cast<std::int64_t>(periods) - 1;
        longest_gap_periods = std::max(longest_gap_periods, static_cast<std::int64_t>(periods));
        return;
      }
    }
    if (ts > 0.0 && std::abs(dt - ts) > jitter * ts) {
      throw std::invalid_argument(at(ln, tcol) + ": sample interval " + detail::format_double(dt) +
                                  " s differs from the sample period " + detail::format_double(ts) +
                                  " s by more than " + detail::format_double(jitter * 100.0) +
                                  " % (missing samples or timing jitter)");
    }
  }
};

LogReader::LogReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LogReader::~LogReader() = default;
LogReader::LogReader(LogReader&&) noexcept = default;
LogReader& LogReader::operator=(LogReader&&) noexcept = default;

LogReader LogReader::open(const std::string& path, const LogReadOptions& options) {
  auto s = std::make_unique<Impl>();
  s->path = path;
  s->jitter = options.jitter_tolerance;
  s->allow_gaps = options.allow_missing_samples;
  s->lines = std::make_unique<LineReader>(path);
  const std::string side = sidecar_path(path);
  bool have_sidecar = std::filesystem::exists(side);
  if (have_sidecar) {
    s->meta = read_log_metadata(side);
    s->ts = s->meta.sample_period_s;
    if (options.sample_period_s > 0.0 &&
        std::abs(options.sample_period_s - s->ts) > options.jitter_tolerance * s->ts) {
      throw std::invalid_argument(side + ": sample_period_s is " + detail::format_double(s->ts) +
                                  " s but " + detail::format_double(options.sample_period_s) +
                                  " s was expected");
    }
  } else if (!options.allow_missing_sidecar) {
    throw std::invalid_argument(path + ": missing sidecar '" + side +
                                "' (expected the log's metadata there)");
  } else {
    s->meta.source = "import";
    s->meta.flexid_version.clear();
    s->ts = options.sample_period_s;
    s->warnings.push_back(path + ": no sidecar '" + side + "'; metadata unknown" +
                          (s->ts > 0 ? std::string() : ", sample period taken from the data"));
  }

  std::string_view line;
  bool terminated = false;
  if (!s->lines->next(line, terminated)) {
    throw std::invalid_argument(path + ":1: empty file (expected a header line of column names " +
                                "such as time_s,torque_Nm,joint_angle_rad)");
  }
  if (line.starts_with("\xEF\xBB\xBF")) line.remove_prefix(3);  // UTF-8 byte order mark
  std::vector<std::string> names;
  {
    std::size_t pos = 0;
    for (;;) {
      const std::size_t c = line.find(',', pos);
      names.emplace_back(trim(line.substr(pos, c == std::string_view::npos ? line.npos : c - pos)));
      if (c == std::string_view::npos) break;
      pos = c + 1;
    }
  }
  if (!terminated) {
    throw std::invalid_argument(path + ":1: the file holds only a header line (no data rows)");
  }
  double probe = 0.0;
  if (parse_cell(names[0], probe) == CellStatus::kOk) {
    throw std::invalid_argument(path + ":1:1: expected a header line of column names, got the " +
                                "number '" + names[0] + "' (read headerless files with " +
                                "LogReader::open_plain / --columns)");
  }
  std::set<std::string> seen;
  for (std::size_t j = 0; j < names.size(); ++j) {
    const std::string where = path + ":1:" + std::to_string(j + 1);
    if (names[j].empty()) throw std::invalid_argument(where + ": empty column name");
    if (!is_known_column(names[j])) {
      std::vector<std::string> cands = canonical_column_names();
      const std::string near = closest_key(names[j], cands);
      throw std::invalid_argument(
          where + ": unknown column '" + names[j] + "'" +
          (near.empty() ? std::string() : " (did you mean '" + near + "'?)") +
          "; expected one of " + join(canonical_column_names()) +
          ", gaugeN_per_m, ctrl_<name>_<unit> or sim_<name>_<unit>");
    }
    if (!seen.insert(names[j]).second) {
      throw std::invalid_argument(where + ": duplicate column '" + names[j] + "'");
    }
    if (have_sidecar && std::find(s->meta.columns.begin(), s->meta.columns.end(), names[j]) ==
                            s->meta.columns.end()) {
      throw std::invalid_argument(where + ": unknown column '" + names[j] +
                                  "': not listed in the sidecar's columns (" +
                                  join(s->meta.columns) + ")");
    }
  }
  std::vector<std::string> required = options.required_columns;
  required.emplace_back(columns::kTime);
  if (have_sidecar) required.insert(required.end(), s->meta.columns.begin(), s->meta.columns.end());
  for (const auto& r : required) {
    if (!seen.count(r)) {
      throw std::invalid_argument(path + ":1: missing column '" + r + "' (header has " +
                                  join(names) + ")");
    }
  }
  s->file_names = names;
  s->out_columns = names;
  for (std::size_t j = 0; j < names.size(); ++j) {
    s->dest.push_back(static_cast<int>(j));
    if (names[j] == columns::kTime) s->time_out = static_cast<int>(j);
  }
  s->meta.columns = names;
  if (s->ts <= 0.0) {
    // Sample period from the first interval (checked for consistency against all others).
    std::vector<double> r0, r1;
    const bool got0 = s->next_row(r0);
    if (got0) s->pending.push_back(r0);
    if (got0 && s->next_row(r1)) {
      s->ts = r1[s->time_out] - r0[s->time_out];
      if (!(s->ts > 0.0)) {
        throw std::invalid_argument(path + ":3: time stamps must increase (first interval " +
                                    detail::format_double(s->ts) + " s)");
      }
      s->pending.push_back(r1);
    } else if (got0) {
      throw std::invalid_argument(path + ": one data row and no sample period (give it in the " +
                                  "sidecar or the read options)");
    }
    s->meta.sample_period_s = s->ts;
  }
  return LogReader(std::move(s));
}

LogReader LogReader::open_plain(const std::string& path, const PlainFormat& format) {
  if (!(format.sample_period_s > 0.0)) {
    throw std::invalid_argument(path +
                                ": plain numeric files need the sample period (> 0 s), got " +
                                detail::format_double(format.sample_period_s));
  }
  if (format.columns.empty()) {
    throw std::invalid_argument(path + ": plain numeric files need the role of each column");
  }
  auto s = std::make_unique<Impl>();
  s->path = path;
  s->plain = true;
  s->jitter = format.jitter_tolerance;
  s->ts = format.sample_period_s;
  s->lines = std::make_unique<LineReader>(path);
  std::set<std::string> seen;
  bool has_time = false;
  for (std::size_t j = 0; j < format.columns.size(); ++j) {
    const std::string& c = format.columns[j];
    if (c.empty() || c == "skip") continue;
    if (!is_known_column(c)) {
      throw std::invalid_argument("column role " + std::to_string(j + 1) + " '" + c +
                                  "' is not a known column name (expected one of " +
                                  join(canonical_column_names()) +
                                  ", gaugeN_per_m, ctrl_<name>_<unit>, "
                                  "sim_<name>_<unit>, or skip)");
    }
    if (!seen.insert(c).second) throw std::invalid_argument("column role '" + c + "' given twice");
    if (c == columns::kTime) has_time = true;
  }
  if (seen.empty()) throw std::invalid_argument(path + ": every column is skipped");
  s->out_columns.emplace_back(columns::kTime);
  s->time_out = 0;
  for (const auto& c : format.columns) {
    s->file_names.push_back(c.empty() ? std::string("skip") : c);
    if (c.empty() || c == "skip") {
      s->dest.push_back(-1);
    } else if (c == columns::kTime) {
      s->dest.push_back(0);
    } else {
      s->dest.push_back(static_cast<int>(s->out_columns.size()));
      s->out_columns.push_back(c);
    }
  }
  s->generated_time = !has_time;
  s->meta.source = "import";
  s->meta.flexid_version.clear();
  s->meta.sample_period_s = s->ts;
  s->meta.columns = s->out_columns;
  std::string_view line;
  bool terminated = false;
  for (int k = 0; k < format.skip_lines; ++k) {
    if (!s->lines->next(line, terminated)) break;
  }
  if (s->lines->at_end()) {
    throw std::invalid_argument(path + ":" + std::to_string(format.skip_lines + 1) +
                                ": empty file (no data rows)");
  }
  return LogReader(std::move(s));
}

const std::vector<std::string>& LogReader::columns() const { return impl_->out_columns; }
double LogReader::sample_period_s() const { return impl_->ts; }
const LogMetadata& LogReader::metadata() const { return impl_->meta; }
bool LogReader::done() const { return impl_->finished && impl_->pending.empty(); }
std::int64_t LogReader::rows_read() const { return impl_->rows; }
const std::vector<std::string>& LogReader::warnings() const { return impl_->warnings; }

Eigen::Index LogReader::read(Eigen::MatrixXd& chunk, Eigen::Index max_rows) {
  Impl& s = *impl_;
  const Eigen::Index nc = static_cast<Eigen::Index>(s.out_columns.size());
  if (chunk.rows() != max_rows || chunk.cols() != nc) chunk.resize(max_rows, nc);
  Eigen::Index k = 0;
  std::vector<double> row;
  while (k < max_rows) {
    if (!s.pending.empty()) {
      row = std::move(s.pending.front());
      s.pending.erase(s.pending.begin());
    } else if (!s.next_row(row)) {
      break;
    }
    for (Eigen::Index j = 0; j < nc; ++j) chunk(k, j) = row[j];
    ++k;
    ++s.rows;
  }
  if (k < max_rows) chunk.conservativeResize(k, nc);
  return k;
}

namespace {
Dataset drain(LogReader& r, const std::string& path) {
  std::vector<double> all;  // row-major
  Eigen::MatrixXd chunk;
  const Eigen::Index nc = static_cast<Eigen::Index>(r.columns().size());
  while (Eigen::Index n = r.read(chunk, 8192)) {
    const std::size_t old = all.size();
    all.resize(old + static_cast<std::size_t>(n * nc));
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index j = 0; j < nc; ++j) all[old + i * nc + j] = chunk(i, j);
  }
  if (all.empty()) {
    throw std::invalid_argument(
        path + ": no complete data row (the file holds a header only" +
        std::string(r.warnings().empty() ? ")" : "; " + r.warnings().back() + ")"));
  }
  const Eigen::Index rows = static_cast<Eigen::Index>(all.size()) / nc;
  Eigen::MatrixXd data =
      Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          all.data(), rows, nc);
  return Dataset(r.columns(), std::move(data), r.sample_period_s());
}
}  // namespace

LoadedLog load_log(const std::string& path, const LogReadOptions& options) {
  LogReader r = LogReader::open(path, options);
  LoadedLog out{drain(r, path), r.metadata(), r.warnings()};
  out.data.metadata = out.metadata.flatten();
  return out;
}

Dataset read_log(const std::string& path, const LogReadOptions& options,
                 std::vector<std::string>* warnings) {
  LoadedLog l = load_log(path, options);
  if (warnings) warnings->insert(warnings->end(), l.warnings.begin(), l.warnings.end());
  return std::move(l.data);
}

Dataset read_plain_log(const std::string& path, const PlainFormat& format,
                       std::vector<std::string>* warnings) {
  LogReader r = LogReader::open_plain(path, format);
  Dataset d = drain(r, path);
  d.metadata = r.metadata().flatten();
  if (warnings) warnings->insert(warnings->end(), r.warnings().begin(), r.warnings().end());
  return d;
}

}  // namespace flexid::datasets
