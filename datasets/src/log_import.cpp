#include "flexid/datasets/log_import.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <set>
#include <stdexcept>

#include "file_util.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "line_reader.hpp"

namespace flexid::datasets {
namespace {

using detail::format_double;
using detail::join;
using detail::LineReader;
using detail::trim;

/// The names a map role or a near-miss column name is compared with for suggestions.
const std::vector<std::string>& role_names() { return canonical_column_names(); }

/// The flexid column name `name` is a near miss of ("" when none). Names far longer than every
/// flexid name cannot be one (the edit distance is at least the length difference), and are not
/// compared: a megabyte-long header cell must not cost a megabyte-by-name distance table.
std::string near_role(std::string_view name) {
  if (name.size() > 40) return {};
  return closest_key(name, role_names());
}

/// A cell without its padding and one pair of double quotes (R and spreadsheets quote text).
std::string_view unquote(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = trim(s.substr(1, s.size() - 2));
  return s;
}

/// Cell text for a message: quoted, and cut short so a garbage line cannot flood the terminal.
std::string shown(std::string_view s) {
  constexpr std::size_t kMax = 60;
  if (s.size() <= kMax) return "'" + std::string(s) + "'";
  return "'" + std::string(s.substr(0, kMax)) + "...' (" + std::to_string(s.size()) +
         " characters)";
}

using detail::CellStatus;
CellStatus parse_cell(std::string_view cell, double& out) {
  return detail::parse_number_cell(unquote(cell), out);
}

enum class Separator { kComma, kWhitespace };

void split(std::string_view line, Separator sep, std::vector<std::string_view>& cells) {
  cells.clear();
  if (sep == Separator::kComma) {
    std::size_t pos = 0;
    for (;;) {
      const std::size_t c = line.find(',', pos);
      cells.push_back(
          line.substr(pos, c == std::string_view::npos ? std::string_view::npos : c - pos));
      if (c == std::string_view::npos) return;
      pos = c + 1;
    }
  }
  std::size_t pos = 0;
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (pos < line.size()) {
    while (pos < line.size() && blank(line[pos])) ++pos;
    if (pos >= line.size()) break;
    std::size_t e = pos;
    while (e < line.size() && !blank(line[e])) ++e;
    cells.push_back(line.substr(pos, e - pos));
    pos = e;
  }
}

bool is_comment_or_blank(std::string_view line) {
  line = trim(line);
  return line.empty() || line.front() == '#';
}

bool is_skip_role(const std::string& role) { return role.empty() || role == "skip"; }

/// A name users give their time column, for the hint when neither time_s nor a period is given.
bool looks_like_time(std::string name) {
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return name == "t" || name.starts_with("time") || name.starts_with("zeit") ||
         name.starts_with("t_") || name.starts_with("t[") || name.starts_with("t (");
}

struct Column {
  std::string file_name;  // name in the file (or --columns); "index" for pandas' unnamed index
  std::string name;       // name in the Dataset
  bool keep = true;
  bool mapped = false;
  bool unnamed_index = false;
};

class Importer {
 public:
  Importer(const std::string& path, const LogImportOptions& o) : path_(path), o_(o), lines_(path) {}

  LoadedLog run() {
    check_options();
    read_first_line();
    name_columns();
    apply_map();
    check_names();
    read_rows();
    decide_index();
    return assemble();
  }

 private:
  std::string at(std::int64_t line) const { return path_ + ":" + std::to_string(line); }
  std::string at(std::int64_t line, std::size_t col) const {
    return at(line) + ":" + std::to_string(col + 1) + " (" + cols_[col].file_name + ")";
  }

  void check_options() const {
    if (o_.skip_lines < 0) {
      throw std::invalid_argument(path_ + ": skip_lines (--skip-lines) must be >= 0, got " +
                                  std::to_string(o_.skip_lines));
    }
    if (!(o_.sample_period_s >= 0.0) || !std::isfinite(o_.sample_period_s)) {
      throw std::invalid_argument(path_ + ": the sample period (--ts) must be > 0 s, got " +
                                  format_double(o_.sample_period_s));
    }
    if (!(o_.jitter_tolerance >= 0.0) || !std::isfinite(o_.jitter_tolerance)) {
      throw std::invalid_argument(path_ + ": jitter_tolerance must be a fraction >= 0, got " +
                                  format_double(o_.jitter_tolerance));
    }
  }

  // Skips the preamble, comments and blank lines; splits the first content line and decides
  // between a header and a first row of numbers.
  void read_first_line() {
    std::string_view line;
    bool terminated = false;
    for (int k = 0; k < o_.skip_lines; ++k) {
      if (!lines_.next(line, terminated)) {
        throw std::invalid_argument(
            path_ + ": skip_lines (--skip-lines) " + std::to_string(o_.skip_lines) +
            " skips the whole file (it has " + std::to_string(lines_.line_number()) + " lines)");
      }
    }
    for (;;) {
      if (!lines_.next(line, terminated)) {
        throw std::invalid_argument(
            at(lines_.line_number() + 1) + ": " +
            (lines_.line_number() == o_.skip_lines ? "empty file"
                                                   : "only comments and blank lines") +
            " (expected a header line of column names or lines of numbers)");
      }
      if (lines_.line_number() == 1 && line.starts_with("\xEF\xBB\xBF")) line.remove_prefix(3);
      if (!is_comment_or_blank(line)) break;
    }
    first_line_ = lines_.line_number();
    first_terminated_ = terminated;
    sep_ = line.find(',') != std::string_view::npos ? Separator::kComma : Separator::kWhitespace;
    if (sep_ == Separator::kWhitespace && line.find(';') != std::string_view::npos) {
      throw std::invalid_argument(at(first_line_) + ": semicolon-separated files are not read " +
                                  "(expected cells separated by commas or by spaces/tabs)");
    }
    split(line, sep_, cells_);
    first_cells_.assign(cells_.begin(), cells_.end());

    // pandas' to_csv writes an unnamed index column: the header starts with ','. A data row
    // never has an empty cell, so this is a header even when the other names are numbers
    // (pd.DataFrame(array).to_csv() names the columns 0, 1, 2, ...).
    const bool pandas_index =
        sep_ == Separator::kComma && cells_.size() > 1 && unquote(cells_[0]).empty();
    std::size_t numbers = 0, names = 0, first_number = 0, first_name = 0;
    for (std::size_t j = 0; j < cells_.size(); ++j) {
      double v = 0.0;
      const CellStatus st = parse_cell(cells_[j], v);
      if (st == CellStatus::kOk || st == CellStatus::kNotFinite) {
        if (numbers++ == 0) first_number = j;
      } else if (st == CellStatus::kNotNumber) {
        if (names++ == 0) first_name = j;
      }
    }
    if (pandas_index || numbers == 0) {
      header_ = true;
    } else if (names == 0) {
      header_ = false;
    } else {
      throw std::invalid_argument(
          at(first_line_) + ":" + std::to_string(first_name + 1) +
          ": expected a header line of column names or a line of numbers, got both: cell " +
          std::to_string(first_number + 1) + " " + shown(unquote(cells_[first_number])) +
          " is a number, cell " + std::to_string(first_name + 1) + " " +
          shown(unquote(cells_[first_name])) + " is not (a header of numbers: skip it with " +
          "skip_lines / --skip-lines and name the columns with plain_columns / --columns)");
    }
    if (header_ && !first_terminated_) {
      throw std::invalid_argument(at(first_line_) +
                                  ": the file holds only a header line (no data rows)");
    }
    pandas_index_ = pandas_index;
  }

  void name_columns() {
    if (header_) {
      if (!o_.plain_columns.empty()) {
        std::vector<std::string> names;
        for (const auto& c : first_cells_) names.emplace_back(unquote(c));
        throw std::invalid_argument(
            at(first_line_) + ": the file has a header line (" + join(names) +
            "): plain_columns (--columns) are for headerless files; give columns flexid roles " +
            "with column_map (--map NAME=ROLE), or skip the header with skip_lines (--skip-lines)");
      }
      for (std::size_t j = 0; j < first_cells_.size(); ++j) {
        Column c;
        const std::string_view raw = unquote(first_cells_[j]);
        if (j == 0 && pandas_index_) {
          c.file_name = "index";
          c.unnamed_index = true;
        } else if (raw.empty()) {
          throw std::invalid_argument(at(first_line_) + ":" + std::to_string(j + 1) +
                                      ": empty column name (expected a name for every column)");
        } else if (raw.find('"') != std::string_view::npos) {
          throw std::invalid_argument(at(first_line_) + ":" + std::to_string(j + 1) +
                                      ": expected a plain column name, got " + shown(raw) +
                                      " (quoted names with separators inside are not read)");
        } else {
          c.file_name = std::string(raw);
        }
        c.name = c.file_name;
        cols_.push_back(std::move(c));
      }
      return;
    }
    if (o_.plain_columns.empty()) {
      throw std::invalid_argument(
          at(first_line_) + ": no header line (the line holds " +
          std::to_string(first_cells_.size()) +
          " numbers): name the columns in file order with plain_columns (--columns "
          "ROLE,ROLE,...: " +
          "flexid names such as time_s,torque_Nm,joint_angle_rad, your own names, or skip)");
    }
    if (o_.plain_columns.size() != first_cells_.size()) {
      throw std::invalid_argument(at(first_line_) + ": plain_columns (--columns) names " +
                                  std::to_string(o_.plain_columns.size()) + " columns (" +
                                  join(o_.plain_columns) + ") but the line has " +
                                  std::to_string(first_cells_.size()) + " cells");
    }
    bool any = false;
    for (std::size_t j = 0; j < o_.plain_columns.size(); ++j) {
      const std::string& role = o_.plain_columns[j];
      Column c;
      c.file_name = is_skip_role(role) ? std::string("skip") : role;
      c.name = c.file_name;
      c.keep = !is_skip_role(role);
      if (c.keep && !is_known_column(role)) {
        const std::string near = near_role(role);
        if (!near.empty()) {
          throw std::invalid_argument(path_ + ": plain_columns (--columns) entry " +
                                      std::to_string(j + 1) + " " + shown(role) +
                                      " is not a flexid column name (did you mean '" + near +
                                      "'?); expected a flexid name, your own name, or skip");
        }
      }
      any = any || c.keep;
      cols_.push_back(std::move(c));
    }
    if (!any) throw std::invalid_argument(path_ + ": plain_columns (--columns) skips every column");
  }

  void apply_map() {
    // Names must be unique before the map too, or a map entry would pick one of two columns.
    std::map<std::string_view, std::size_t> first;
    std::vector<std::string> present;
    for (std::size_t j = 0; j < cols_.size(); ++j) {
      const Column& c = cols_[j];
      if (!c.keep) continue;
      present.push_back(c.file_name);
      if (c.unnamed_index) continue;
      const auto [it, fresh] = first.emplace(c.file_name, j);
      if (!fresh) {
        throw std::invalid_argument(at(first_line_, j) + ": duplicate column '" + c.file_name +
                                    "': column " + std::to_string(it->second + 1) + " (" +
                                    c.file_name + ") has the same name");
      }
    }
    for (const auto& [name, role] : o_.column_map) {
      const std::string entry = "column map '" + name + "=" + role + "'";
      if (!is_known_column(role)) {
        const std::string near = near_role(role);
        throw std::invalid_argument(
            path_ + ": " + entry + ": " + shown(role) + " is not a flexid column name" +
            (near.empty() ? std::string() : " (did you mean '" + near + "'?)") +
            "; expected one of " + join(role_names()) +
            ", gaugeN_per_m, ctrl_<name>_<unit> or sim_<name>_<unit>");
      }
      // A named column wins over pandas' unnamed index, which answers to "index" otherwise.
      Column* target = nullptr;
      for (auto& c : cols_) {
        if (c.keep && !c.unnamed_index && c.file_name == name) target = &c;
      }
      if (!target && !cols_.empty() && cols_[0].unnamed_index && name == "index")
        target = &cols_[0];
      if (!target) {
        const std::string near = closest_key(name, present);
        throw std::invalid_argument(
            at(first_line_) + ": " + entry + ": the file has no column " + shown(name) +
            (near.empty() ? std::string() : " (did you mean '" + near + "'?)") +
            "; its columns are " + join(present));
      }
      target->name = role;
      target->mapped = true;
    }
  }

  void check_names() {
    constexpr int kMaxNearMissWarnings = 5;
    int near_misses = 0;
    std::map<std::string, std::size_t> seen;  // Dataset name -> file column
    for (std::size_t j = 0; j < cols_.size(); ++j) {
      const Column& c = cols_[j];
      if (!c.keep || (c.unnamed_index && !c.mapped)) continue;  // decided after the data
      const auto [it, fresh] = seen.emplace(c.name, j);
      if (!fresh) {
        const Column& other = cols_[it->second];
        const bool via_map = c.mapped || other.mapped;
        throw std::invalid_argument(at(first_line_, j) + ": duplicate column '" + c.name +
                                    "': column " + std::to_string(it->second + 1) + " (" +
                                    other.file_name + ") is '" + c.name + "' too" +
                                    (via_map ? " after the column map" : ""));
      }
      if (header_ && !c.mapped && !is_known_column(c.name)) {
        const std::string near = near_role(c.name);
        if (!near.empty() && ++near_misses <= kMaxNearMissWarnings) {
          warnings_.push_back(
              at(first_line_, j) + ": '" + c.name +
              "' is not a flexid column name (did you mean '" + near +
              "'?): kept under its own name; give it the role with column_map (--map " + c.name +
              "=" + near + ")");
        }
      }
    }
    if (near_misses > kMaxNearMissWarnings) {
      warnings_.push_back(at(first_line_) + ": " +
                          std::to_string(near_misses - kMaxNearMissWarnings) +
                          " more column names are near misses of flexid names");
    }
    bool flexid_names = header_ && o_.column_map.empty();
    for (std::size_t j = 0; j < cols_.size(); ++j) {
      if (cols_[j].keep && cols_[j].name == columns::kTime) time_col_ = static_cast<int>(j);
      flexid_names = flexid_names && !cols_[j].unnamed_index && is_known_column(cols_[j].name);
    }
    if (flexid_names && time_col_ >= 0) {
      // A flexid log that lost its sidecar, as LogReader says for it.
      warnings_.push_back(path_ + ": no sidecar '" + sidecar_path(path_) +
                          "'; metadata unknown, read as a file from another tool");
    }
    if (time_col_ < 0 && !(o_.sample_period_s > 0.0)) {
      std::string hint;
      for (const auto& c : cols_) {
        if (c.keep && !c.unnamed_index && looks_like_time(c.file_name)) {
          hint = " (if '" + c.file_name + "' is the time in seconds: --map " + c.file_name +
                 "=time_s)";
          break;
        }
      }
      throw std::invalid_argument(
          at(first_line_) + ": no time column and no sample period: give the sample period " +
          "(sample_period_s, --ts SECONDS; time is then k * Ts) or map the " +
          "file's time column to time_s (column_map, --map NAME=time_s)" + hint);
    }
    std::vector<std::string> out;
    for (const auto& c : cols_) {
      if (c.keep) out.push_back(c.name);
    }
    for (const auto& r : o_.required_columns) {
      if (r == columns::kTime || seen.count(r)) continue;
      throw std::invalid_argument(
          at(first_line_) + ": missing column '" + r + "' (columns: " + join(out) +
          "; give a column that role with column_map, --map NAME=" + r + ")");
    }
  }

  void read_rows() {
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
  void add_row(const std::vector<std::string_view>& cells, std::int64_t ln, bool terminated) {
    std::string error;
    const std::size_t n = cols_.size();
    if (cells.size() < n) {
      error = at(ln, cells.size()) + ": missing cell: the line has " +
              std::to_string(cells.size()) + " cells, expected " + std::to_string(n) + " (" +
              names_for_message() + ")";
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
      warnings_.push_back(at(ln) +
                          ": last line is incomplete (no line end; the file was cut short " +
                          "while being written?): dropped it, kept " + std::to_string(rows_) +
                          " complete rows (" + error + ")");
      return;
    }
    if (!error.empty()) {
      values_.resize(old);
      throw std::invalid_argument(error);
    }
    if (!terminated) {
      warnings_.push_back(at(ln) +
                          ": the last line has no line end: kept it (if the file was cut " +
                          "short while being written, its last value may be cut short too)");
    }
    row_lines_.push_back(ln);
    ++rows_;
  }

  std::string names_for_message() const {
    std::vector<std::string> names;
    for (const auto& c : cols_) names.push_back(c.file_name);
    return join(names);
  }

  double value(std::size_t row, std::size_t kept_index) const {
    return values_[row * kept_.size() + kept_index];
  }

  // pandas' unnamed index is dropped when it holds 0, 1, 2, ... (or k0, k0 + 1, ... after
  // slicing a frame; R's row names 1, 2, 3, ...): row numbers, never time. Anything else is
  // data the user may want, kept as column "index".
  void decide_index() {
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
        throw std::invalid_argument(at(ln, 0) +
                                    ": the unnamed first column is not a row index (0, " +
                                    "1, 2, ...) and its name 'index' is taken by column " +
                                    std::to_string(j + 1) + ": give the first column a name");
      }
    }
  }

  LoadedLog assemble() {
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
      file_names += (j ? "," : "") + (cols_[j].unnamed_index ? std::string() : cols_[j].file_name);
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
  double sample_period() {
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

  const std::string& path_;
  const LogImportOptions& o_;
  LineReader lines_;
  std::vector<std::string> warnings_;
  Separator sep_ = Separator::kComma;
  std::vector<std::string_view> cells_;
  std::vector<std::string> first_cells_;  // owned: the line buffer moves on
  std::int64_t first_line_ = 0;
  bool first_terminated_ = true;
  bool header_ = true;
  bool pandas_index_ = false;
  std::vector<Column> cols_;
  std::vector<std::size_t> kept_;  // file columns read
  int time_col_ = -1;              // file column holding time_s, -1: generated
  std::vector<double> values_;     // rows x kept_, row-major
  std::vector<std::int64_t> row_lines_;
  std::size_t rows_ = 0;
  bool done_ = false;
  bool drop_index_ = false;
};

}  // namespace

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
  return Importer(path, options).run();
}

Dataset read_any_log(const std::string& path, const LogImportOptions& options,
                     std::vector<std::string>* warnings) {
  LoadedLog l = load_any_log(path, options);
  if (warnings) warnings->insert(warnings->end(), l.warnings.begin(), l.warnings.end());
  return std::move(l.data);
}

}  // namespace flexid::datasets
