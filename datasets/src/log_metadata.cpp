// Log metadata: the sidecar (write_log_metadata, read_log_metadata), its flat form, joint gains.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <stdexcept>

#include "file_util.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "log_io_internal.hpp"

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

using detail::check_columns_for_writing;
using detail::ends_with;

}  // namespace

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

model::PhysicalParams rig_params_for_log(const LogMetadata& metadata,
                                         const std::string& params_file, const std::string& preset,
                                         const std::string& where) {
  if (!params_file.empty()) return load_params(params_file);
  if (!preset.empty()) return model::preset(preset);
  if (metadata.has_params) return metadata.params;
  throw std::invalid_argument(where +
                              ": the sidecar holds no rig parameters; pass --params or --preset");
}

}  // namespace flexid::datasets
