// Files from other tools: option checks, column names (header or --columns), --map and roles.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "file_util.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "log_import_internal.hpp"

namespace flexid::datasets::detail {
namespace {

/// The names a map role or a near-miss column name is compared with for suggestions.
const std::vector<std::string>& role_names() { return canonical_column_names(); }

/// The flexid column name `name` is a near miss of ("" when none). Names far longer than every
/// flexid name cannot be one (the edit distance is at least the length difference), and are not
/// compared: a megabyte-long header cell must not cost a megabyte-by-name distance table.
std::string near_role(std::string_view name) {
  if (name.size() > 40) return {};
  return closest_key(name, role_names());
}

bool is_skip_role(const std::string& role) { return role.empty() || role == "skip"; }

/// A name users give their time column, for the hint when neither time_s nor a period is given.
bool looks_like_time(std::string name) {
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return name == "t" || name.starts_with("time") || name.starts_with("zeit") ||
         name.starts_with("t_") || name.starts_with("t[") || name.starts_with("t (");
}

}  // namespace

void Importer::check_options() const {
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

void Importer::name_columns() {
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

void Importer::apply_map() {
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
    if (!target && !cols_.empty() && cols_[0].unnamed_index && name == "index") target = &cols_[0];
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

void Importer::check_names() {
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
            at(first_line_, j) + ": '" + c.name + "' is not a flexid column name (did you mean '" +
            near + "'?): kept under its own name; give it the role with column_map (--map " +
            c.name + "=" + near + ")");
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
        hint =
            " (if '" + c.file_name + "' is the time in seconds: --map " + c.file_name + "=time_s)";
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
    throw std::invalid_argument(at(first_line_) + ": missing column '" + r +
                                "' (columns: " + join(out) +
                                "; give a column that role with column_map, --map NAME=" + r + ")");
  }
}

}  // namespace flexid::datasets::detail
