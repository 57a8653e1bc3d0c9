// Log column names: the canonical set, extension columns and their units, the writer's checks.
#include <algorithm>
#include <set>
#include <stdexcept>

#include "flexid/datasets/log_io.hpp"
#include "log_io_internal.hpp"

namespace flexid::datasets {
namespace {

using detail::ends_with;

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

}  // namespace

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

namespace detail {

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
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

}  // namespace detail
}  // namespace flexid::datasets
