#include "flexid/datasets/log_io.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <stdexcept>

#include "file_util.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/version.hpp"
#include "line_reader.hpp"

namespace flexid::datasets {

std::map<std::string, double> joint_loop_gains(const model::JointPdGains& g) {
  return {{"kp", g.kp_n_m_per_rad},
          {"kv", g.kv_n_m_s_per_rad},
          {"velocity_filter_hz", g.velocity_filter_hz}};
}

std::optional<model::JointPdGains> recorded_joint_loop(
    const std::map<std::string, std::string>& metadata) {
  // Only the filter may be missing (then 0 Hz: the plain difference); kp and kv must be there.
  const auto value = [&](const char* key) {
    const auto it = metadata.find(std::string("controller.gains.") + key);
    if (it == metadata.end()) return 0.0;
    double v = 0.0;
    const char* b = it->second.data();
    const char* e = b + it->second.size();
    const auto r = std::from_chars(b, e, v);
    if (r.ec != std::errc() || r.ptr != e || !std::isfinite(v)) {
      throw std::invalid_argument("controller.gains." + std::string(key) +
                                  ": expected a number, got '" + it->second + "'");
    }
    return v;
  };
  if (!metadata.count("controller.gains.kp") || !metadata.count("controller.gains.kv")) {
    return std::nullopt;
  }
  model::JointPdGains g;
  g.kp_n_m_per_rad = value("kp");
  g.kv_n_m_s_per_rad = value("kv");
  g.velocity_filter_hz = value("velocity_filter_hz");
  (void)model::JointPdLoop(g, 1.0);  // throws naming the gain that is not valid
  return g;
}
namespace {

constexpr int kFormatVersion = 1;

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

/// Unit suffix of an extension column ("ctrl_u_Nm" -> "_Nm"), longest match first.
const std::pair<std::string, std::string>* unit_suffix(std::string_view name) {
  const std::pair<std::string, std::string>* best = nullptr;
  for (const auto& u : column_units()) {
    if (ends_with(name, u.first) && (!best || u.first.size() > best->first.size())) best = &u;
  }
  return best;
}

bool is_gauge_column(std::string_view name) {
  if (!name.starts_with("gauge") || !ends_with(name, "_per_m")) return false;
  const std::string_view digits = name.substr(5, name.size() - 5 - 6);
  return !digits.empty() && digits[0] != '0' &&
         std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::string sys_error(const std::string& what, const std::string& path) {
  return what + " '" + path + "': " + std::strerror(errno);
}

using detail::CellStatus;
using detail::join;
using detail::trim;
CellStatus parse_cell(std::string_view cell, double& out) {
  return detail::parse_number_cell(trim(cell), out);
}

void check_columns_for_writing(const std::vector<std::string>& cols) {
  if (cols.empty() || cols[0] != columns::kTime) {
    throw std::invalid_argument("LogWriter: the first column must be '" +
                                std::string(columns::kTime) + "', got '" +
                                (cols.empty() ? std::string("(none)") : cols[0]) + "'");
  }
  std::set<std::string> seen;
  for (const auto& c : cols) {
    if (!is_known_column(c)) {
      throw std::invalid_argument(
          "LogWriter: unknown column '" + c +
          "' (expected a canonical name, gaugeN_per_m, or "
          "ctrl_<name>_<unit> / sim_<name>_<unit>; see docs/log-format.md)");
    }
    if (!seen.insert(c).second)
      throw std::invalid_argument("LogWriter: duplicate column '" + c + "'");
  }
}

using detail::LineReader;

}  // namespace

// --- Column names ----------------------------------------------------------------------------

const std::vector<std::pair<std::string, std::string>>& column_units() {
  static const std::vector<std::pair<std::string, std::string>> units = {
      {"_s", "s"},
      {"_Nm", "N m"},
      {"_rad", "rad"},
      {"_rad_s", "rad/s"},
      {"_rad_s2", "rad/s^2"},
      {"_m", "m"},
      {"_m_s", "m/s"},
      {"_m_s2", "m/s^2"},
      {"_per_m", "1/m"},
      {"_V", "V"},
      {"_A", "A"},
      {"_counts", "counts"},
      {"_Nm_s_per_rad", "N m s/rad"},
      {"_1", "1"},
  };
  return units;
}

const std::vector<std::string>& canonical_column_names() {
  static const std::vector<std::string> names = {
      std::string(columns::kTime),       std::string(columns::kTorqueCommand),
      std::string(columns::kTorque),     std::string(columns::kJointReference),
      std::string(columns::kJointAngle), std::string(columns::kGauge1),
      std::string(columns::kGauge2),     std::string(columns::kGauge3),
      std::string(columns::kTip),        std::string(columns::kTipReference),
  };
  return names;
}

bool is_known_column(std::string_view name) {
  const auto& c = canonical_column_names();
  if (std::find(c.begin(), c.end(), name) != c.end()) return true;
  if (is_gauge_column(name)) return true;
  for (std::string_view prefix : {"ctrl_", "sim_"}) {
    if (name.starts_with(prefix)) {
      const auto* u = unit_suffix(name);
      if (!u) return false;
      const std::string_view middle =
          name.substr(prefix.size(), name.size() - prefix.size() - u->first.size());
      return !middle.empty() && std::all_of(middle.begin(), middle.end(), [](char ch) {
        return (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '_';
      });
    }
  }
  return false;
}

std::string column_unit(std::string_view name) {
  if (!is_known_column(name)) {
    throw std::invalid_argument("unknown column '" + std::string(name) + "'");
  }
  if (is_gauge_column(name)) return "1/m";
  return unit_suffix(name)->second;
}

// --- Metadata --------------------------------------------------------------------------------

std::map<std::string, std::string> LogMetadata::flatten() const {
  std::map<std::string, std::string> m;
  m["format"] = "flexid-log";
  m["sample_period_s"] = detail::format_double(sample_period_s);
  m["source"] = source;
  m["flexid_version"] = flexid_version;
  m["start_time_utc"] = start_time_utc;
  if (!preset.empty()) m["preset"] = preset;
  if (elements > 0) m["elements"] = std::to_string(elements);
  if (!input.empty()) m["input"] = input;
  if (!seed.empty()) m["seed"] = seed;
  m["controller.type"] = controller.type;
  if (!controller.description.empty()) m["controller.description"] = controller.description;
  for (const auto& [k, v] : controller.gains) m["controller.gains." + k] = detail::format_double(v);
  if (sensors.encoder_counts_per_rev > 0) {
    m["sensors.encoder_counts_per_rev"] = detail::format_double(sensors.encoder_counts_per_rev);
  }
  const auto list = [](const std::vector<double>& v) {
    std::string s;
    for (double x : v) s += (s.empty() ? "" : ",") + detail::format_double(x);
    return s;
  };
  if (!sensors.gauge_positions_m.empty())
    m["sensors.gauge_positions_m"] = list(sensors.gauge_positions_m);
  if (!sensors.gauge_gain.empty()) m["sensors.gauge_gain"] = list(sensors.gauge_gain);
  if (!sensors.gauge_offset_per_m.empty())
    m["sensors.gauge_offset_per_m"] = list(sensors.gauge_offset_per_m);
  if (!sensors.gauge_noise_std_per_m.empty())
    m["sensors.gauge_noise_std_per_m"] = list(sensors.gauge_noise_std_per_m);
  if (has_params) {
    YamlWriter w;
    write_params(w, params);
    const YamlReader r = YamlReader::parse(w.str());
    for (const auto& k : r.keys()) {
      if (r.is_number(k))
        m["params." + k] = detail::format_double(r.number(k));
      else if (r.is_text(k))
        m["params." + k] = r.text(k);
      else
        m["params." + k] = list(r.numbers(k));
    }
  }
  for (const auto& [k, v] : extra) m["extra." + k] = v;
  return m;
}

std::string sidecar_path(const std::string& log_path) {
  if (ends_with(log_path, ".csv")) return log_path.substr(0, log_path.size() - 4) + ".yaml";
  return log_path + ".yaml";
}

void write_log_metadata(const std::string& sidecar_file, const LogMetadata& m, bool overwrite) {
  YamlWriter w;
  w.write("format", "flexid-log");
  w.write("format_version", kFormatVersion);
  w.write("flexid_version", m.flexid_version);
  w.write("source", m.source);
  w.write("start_time_utc", m.start_time_utc);
  w.write("sample_period_s", m.sample_period_s);
  w.write("columns", m.columns);
  w.begin_map("units");
  for (const auto& c : m.columns) w.write(c, column_unit(c));
  w.end_map();
  w.write("preset", m.preset);
  w.write("elements", m.elements);
  w.write("input", m.input);
  w.write("seed", m.seed);
  w.begin_map("controller");
  w.write("type", m.controller.type);
  w.write("description", m.controller.description);
  w.begin_map("gains");
  for (const auto& [k, v] : m.controller.gains) w.write(k, v);
  w.end_map();
  w.end_map();
  w.begin_map("sensors");
  w.write("encoder_counts_per_rev", m.sensors.encoder_counts_per_rev);
  w.write("gauge_positions_m", m.sensors.gauge_positions_m);
  w.write("gauge_gain", m.sensors.gauge_gain);
  w.write("gauge_offset_per_m", m.sensors.gauge_offset_per_m);
  w.write("gauge_noise_std_per_m", m.sensors.gauge_noise_std_per_m);
  w.end_map();
  if (m.has_params) write_params(w, m.params, "params");
  w.begin_map("extra");
  for (const auto& [k, v] : m.extra) w.write(k, v);
  w.end_map();
  w.save(sidecar_file, overwrite);
}

namespace {
// Free-form maps of a sidecar (extra, controller gains) take the writer's rule for keys, so that
// what reads can be written back (fuzz_documents found "5.0s simulator" under extra).
void require_identifier_key(const YamlReader& map, const std::string& k, const char* what) {
  const bool identifier =
      !k.empty() && (std::isalpha(static_cast<unsigned char>(k[0])) || k[0] == '_') &&
      std::all_of(k.begin(), k.end(),
                  [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
  if (!identifier) {
    throw std::invalid_argument(map.where(k) + ": " + what +
                                " key must be an identifier ([A-Za-z_][A-Za-z0-9_]*)");
  }
}
}  // namespace

LogMetadata read_log_metadata(const std::string& sidecar_file) {
  const YamlReader r = YamlReader::open(sidecar_file);
  static const std::vector<std::string> known = {
      "format",         "format_version",  "flexid_version", "source",
      "start_time_utc", "sample_period_s", "columns",        "units",
      "preset",         "elements",        "input",          "seed",
      "controller",     "sensors",         "params",         "extra"};
  for (const auto& k : r.keys()) {
    if (std::find(known.begin(), known.end(), k) == known.end()) {
      const std::string near = closest_key(k, known);
      throw std::invalid_argument(r.where(k) + ": unknown key '" + k + "'" +
                                  (near.empty()
                                       ? std::string(" (free-form entries go under 'extra')")
                                       : " (did you mean '" + near + "'?)"));
    }
  }
  if (r.text("format") != "flexid-log") {
    throw std::invalid_argument(r.where("format") + ": expected 'flexid-log', got '" +
                                r.text("format") + "'");
  }
  const int version = r.integer("format_version");
  if (version != kFormatVersion) {
    throw std::invalid_argument(r.where("format_version") + ": this flexid reads format version " +
                                std::to_string(kFormatVersion) + ", got " +
                                std::to_string(version));
  }
  LogMetadata m;
  m.sample_period_s = r.number("sample_period_s");
  if (!(m.sample_period_s > 0.0)) {
    throw std::invalid_argument(r.where("sample_period_s") + ": expected a sample period > 0 s");
  }
  m.columns = r.texts("columns");
  // What the writer would refuse is refused here too (the fuzzer found a sidecar that read but
  // could not be written back): the same names, time first, no duplicates.
  try {
    check_columns_for_writing(m.columns);
  } catch (const std::invalid_argument& e) {
    std::string why = e.what();
    if (why.rfind("LogWriter: ", 0) == 0) why = why.substr(11);
    throw std::invalid_argument(r.where("columns") + ": " + why);
  }
  const auto opt_text = [&](const YamlReader& n, const char* k) {
    if (!n.has(k)) return std::string();
    if (n.is_number(k)) return detail::format_double(n.number(k));
    return n.text(k);
  };
  m.flexid_version = opt_text(r, "flexid_version");
  m.source = r.has("source") ? r.text("source") : "";
  m.start_time_utc = opt_text(r, "start_time_utc");
  m.preset = opt_text(r, "preset");
  m.elements = r.has("elements") ? r.integer("elements") : 0;
  m.input = opt_text(r, "input");
  m.seed = opt_text(r, "seed");
  if (r.has("controller")) {
    const YamlReader c = r.child("controller");
    m.controller.type = c.has("type") ? c.text("type") : "none";
    m.controller.description = opt_text(c, "description");
    if (c.has("gains")) {
      const YamlReader g = c.child("gains");
      for (const auto& k : g.keys()) {
        require_identifier_key(g, k, "a gain");
        m.controller.gains[k] = g.number(k);
      }
    }
  }
  if (r.has("sensors")) {
    const YamlReader s = r.child("sensors");
    const auto nums = [&](const char* k) {
      return s.has(k) ? s.numbers(k) : std::vector<double>{};
    };
    m.sensors.encoder_counts_per_rev =
        s.has("encoder_counts_per_rev") ? s.number("encoder_counts_per_rev") : 0.0;
    m.sensors.gauge_positions_m = nums("gauge_positions_m");
    m.sensors.gauge_gain = nums("gauge_gain");
    m.sensors.gauge_offset_per_m = nums("gauge_offset_per_m");
    m.sensors.gauge_noise_std_per_m = nums("gauge_noise_std_per_m");
  }
  if (r.has("params")) {
    m.params = read_params(r.child("params"));
    m.has_params = true;
  }
  if (r.has("extra")) {
    const YamlReader e = r.child("extra");
    for (const auto& k : e.keys()) {
      require_identifier_key(e, k, "an extra");
      m.extra[k] = opt_text(e, k.c_str());
    }
  }
  return m;
}

// --- Writer ----------------------------------------------------------------------------------

struct LogWriter::Impl {
  std::string path;
  LogMetadata meta;
  LogWriterOptions options;
  int fd = -1;
  std::string buffer;
  std::int64_t rows = 0;
  double last_time = -std::numeric_limits<double>::infinity();
  std::chrono::steady_clock::time_point last_flush;

  void write_out() {
    std::size_t done = 0;
    while (done < buffer.size()) {
      const ssize_t n = ::write(fd, buffer.data() + done, buffer.size() - done);
      if (n < 0) {
        if (errno == EINTR) continue;
        throw std::runtime_error(sys_error("cannot write log", path));
      }
      done += static_cast<std::size_t>(n);
    }
    buffer.clear();
    last_flush = std::chrono::steady_clock::now();
  }
};

LogWriter::LogWriter(const std::string& path, LogMetadata metadata, const LogWriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  check_columns_for_writing(metadata.columns);
  if (!(metadata.sample_period_s > 0.0) || !std::isfinite(metadata.sample_period_s)) {
    throw std::invalid_argument("LogWriter: sample period must be > 0 s, got " +
                                detail::format_double(metadata.sample_period_s));
  }
  if (metadata.start_time_utc.empty()) metadata.start_time_utc = detail::utc_timestamp_now();
  if (metadata.flexid_version.empty()) metadata.flexid_version = FLEXID_VERSION;
  const std::string side = sidecar_path(path);
  if (!options.overwrite) {
    for (const auto& f : {path, side}) {
      if (std::filesystem::exists(f)) {
        throw std::runtime_error("refusing to overwrite existing file '" + f +
                                 "' (--force replaces it)");
      }
    }
  }
  check_not_an_input(path);
  check_not_an_input(side);
  const int flags = O_WRONLY | O_CREAT | O_CLOEXEC | (options.overwrite ? O_TRUNC : O_EXCL);
  impl_->fd = ::open(path.c_str(), flags, 0644);
  if (impl_->fd < 0) {
    if (errno == EEXIST) {
      throw std::runtime_error("refusing to overwrite existing file '" + path +
                               "' (--force replaces it)");
    }
    throw std::runtime_error(sys_error("cannot create log", path));
  }
  impl_->path = path;
  impl_->options = options;
  impl_->meta = std::move(metadata);
  try {
    write_log_metadata(side, impl_->meta, options.overwrite);
  } catch (...) {
    ::close(impl_->fd);
    ::unlink(path.c_str());  // Empty and created by us a moment ago.
    throw;
  }
  impl_->buffer.reserve(options.max_buffer_bytes + 4096);
  impl_->buffer = join(impl_->meta.columns, ",") + "\n";
  impl_->write_out();
}

LogWriter::~LogWriter() {
  if (!impl_) return;
  try {
    close();
  } catch (...) {
    // A destructor cannot report; close() explicitly to see write errors.
  }
}
LogWriter::LogWriter(LogWriter&&) noexcept = default;
LogWriter& LogWriter::operator=(LogWriter&&) noexcept = default;

void LogWriter::append(std::span<const double> row) {
  Impl& s = *impl_;
  if (s.fd < 0) throw std::logic_error("LogWriter: append after close on '" + s.path + "'");
  if (row.size() != s.meta.columns.size()) {
    throw std::invalid_argument("LogWriter '" + s.path + "': row has " +
                                std::to_string(row.size()) + " values, expected " +
                                std::to_string(s.meta.columns.size()));
  }
  for (std::size_t j = 0; j < row.size(); ++j) {
    if (!std::isfinite(row[j])) {
      throw std::invalid_argument("LogWriter '" + s.path + "': column '" + s.meta.columns[j] +
                                  "' of row " + std::to_string(s.rows) + " is not finite");
    }
  }
  if (!(row[0] > s.last_time)) {
    throw std::invalid_argument("LogWriter '" + s.path + "': time " +
                                detail::format_double(row[0]) + " s of row " +
                                std::to_string(s.rows) + " is not after the previous " +
                                detail::format_double(s.last_time) + " s");
  }
  s.last_time = row[0];
  char cell[40];
  for (std::size_t j = 0; j < row.size(); ++j) {
    const auto r = std::to_chars(cell, cell + sizeof cell - 1, row[j]);
    *r.ptr = j + 1 < row.size() ? ',' : '\n';
    s.buffer.append(cell, r.ptr + 1);
  }
  ++s.rows;
  if (s.buffer.size() >= s.options.max_buffer_bytes ||
      std::chrono::steady_clock::now() - s.last_flush >=
          std::chrono::duration<double>(s.options.flush_interval_s)) {
    s.write_out();
  }
}

void LogWriter::append(const Eigen::Ref<const Eigen::VectorXd>& row) {
  append(std::span<const double>(row.data(), static_cast<std::size_t>(row.size())));
}

void LogWriter::flush() {
  if (impl_->fd >= 0) impl_->write_out();
}

void LogWriter::close() {
  Impl& s = *impl_;
  if (s.fd < 0) return;
  s.write_out();
  const int fd = s.fd;
  s.fd = -1;
  if (s.options.fsync_on_close && ::fsync(fd) != 0) {
    ::close(fd);
    throw std::runtime_error(sys_error("cannot sync log", s.path));
  }
  if (::close(fd) != 0) throw std::runtime_error(sys_error("cannot close log", s.path));
}

std::int64_t LogWriter::rows_written() const { return impl_->rows; }
const std::string& LogWriter::path() const { return impl_->path; }
const LogMetadata& LogWriter::metadata() const { return impl_->meta; }

void write_log(const std::string& path, const Dataset& data, LogMetadata metadata,
               const LogWriterOptions& options) {
  metadata.sample_period_s = data.sample_period_s();
  metadata.columns.clear();
  metadata.columns.emplace_back(columns::kTime);
  std::vector<int> source;  // data column per log column; -1: generated time
  source.push_back(data.has(columns::kTime) ? data.index(columns::kTime) : -1);
  for (int j = 0; j < data.column_count(); ++j) {
    if (data.names()[j] == columns::kTime) continue;
    metadata.columns.push_back(data.names()[j]);
    source.push_back(j);
  }
  LogWriter w(path, std::move(metadata), options);
  std::vector<double> row(source.size());
  for (int i = 0; i < data.samples(); ++i) {
    for (std::size_t j = 0; j < source.size(); ++j) {
      row[j] = source[j] < 0 ? i * data.sample_period_s() : data.data()(i, source[j]);
    }
    w.append(row);
  }
  w.close();
}

// --- Reader ----------------------------------------------------------------------------------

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
