#include "log_options.hpp"

#include <cmath>
#include <iostream>
#include <sstream>

#include "command.hpp"
#include "option_checks.hpp"

namespace flexid::cli {
namespace {

std::string trimmed(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

std::vector<std::string> split_commas(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(trimmed(item));
  return out;
}

}  // namespace

void add_log_options(CLI::App* cmd, LogOptions& o) {
  cmd->add_option("--columns", o.columns,
                  "Headerless file (e.g. MATLAB save -ascii): the name of each column in file "
                  "order, comma separated: a flexid column (time_s, torque_Nm, joint_angle_rad, "
                  "gauge1_per_m, tip_m, ...), your own name, or skip");
  cmd->add_option("--ts", o.ts,
                  "Sample period [s]: required when the file has no time_s column (time is then "
                  "k * ts); checks the period of one that has")
      // 1 us to an hour: 1e-12 was taken, and every model then had poles near 1e12 rad/s.
      ->check(finite_in(1e-6, 3600.0, "s"));
  cmd->add_option("--map", o.map,
                  "NAME=ROLE: read the file's column NAME as the flexid column ROLE, e.g. "
                  "--map t=time_s,u=torque_Nm,enc=joint_angle_rad (repeatable; other columns keep "
                  "their own names)")
      ->allow_extra_args(false);
  cmd->add_option("--skip-lines", o.skip_lines,
                  "Lines to skip at the top of the file (another tool's preamble) before the "
                  "header or the data; '#' comment lines are always skipped");
}

datasets::LogImportOptions import_options(const LogOptions& o, datasets::LogImportOptions base) {
  if (!(o.ts >= 0.0) || !std::isfinite(o.ts)) {
    std::ostringstream given;
    given << o.ts;
    throw UsageError("--ts: expected a sample period > 0 s, got " + given.str());
  }
  if (o.skip_lines < 0) {
    throw UsageError("--skip-lines: expected a number of lines >= 0, got " +
                     std::to_string(o.skip_lines));
  }
  base.sample_period_s = o.ts;
  base.skip_lines = o.skip_lines;
  base.plain_columns.clear();
  if (!trimmed(o.columns).empty()) base.plain_columns = split_commas(o.columns);
  base.column_map.clear();
  for (const auto& option : o.map) {
    for (const auto& entry : split_commas(option)) {
      // The role never holds '=', so a name may.
      const auto eq = entry.rfind('=');
      const std::string name =
          eq == std::string::npos ? std::string() : trimmed(entry.substr(0, eq));
      const std::string role =
          eq == std::string::npos ? std::string() : trimmed(entry.substr(eq + 1));
      if (name.empty() || role.empty()) {
        throw UsageError(
            "--map: expected NAME=ROLE (a column of the file = a flexid column, e.g. "
            "u=torque_Nm), got '" +
            entry + "'");
      }
      const auto [it, fresh] = base.column_map.emplace(name, role);
      if (!fresh) {
        throw UsageError("--map: column '" + name + "' is mapped twice (to " + it->second +
                         " and to " + role + ")");
      }
    }
  }
  return base;
}

datasets::LoadedLog load_full_log(const std::string& path, const LogOptions& o,
                                  const datasets::LogImportOptions& base) {
  datasets::LoadedLog log = datasets::load_any_log(path, import_options(o, base));
  for (const auto& w : log.warnings) std::cerr << "flexid: warning: " << w << "\n";
  return log;
}

datasets::Dataset load_log(const std::string& path, const LogOptions& o,
                           const datasets::LogImportOptions& base) {
  return std::move(load_full_log(path, o, base).data);
}

ident::FrfMethod frf_method(const std::string& name) {
  if (name == "welch") return ident::FrfMethod::kWelch;
  if (name == "lpm") return ident::FrfMethod::kLocalPolynomial;
  if (name == "lrm") return ident::FrfMethod::kLocalRational;
  throw UsageError("FRF method '" + name + "': expected welch, lpm or lrm");
}

}  // namespace flexid::cli
