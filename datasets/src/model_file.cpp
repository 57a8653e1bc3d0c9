#include "flexid/datasets/model_file.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "file_util.hpp"
#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/version.hpp"

namespace flexid::datasets {
namespace {

constexpr int kFormatVersion = 1;
constexpr const char* kFormatName = "flexid-model";

const std::vector<std::pair<std::string, std::string>>& channel_columns() {
  static const std::vector<std::pair<std::string, std::string>> map = {
      {"tip", std::string(columns::kTip)},       {"hub", std::string(columns::kJointAngle)},
      {"gauge1", std::string(columns::kGauge1)}, {"gauge2", std::string(columns::kGauge2)},
      {"gauge3", std::string(columns::kGauge3)},
  };
  return map;
}

[[noreturn]] void bad(const std::string& where, const std::string& what) {
  throw std::invalid_argument(where + ": " + what);
}

void require_known_keys(const YamlReader& in, const std::vector<std::string>& known) {
  for (const auto& k : in.keys()) {
    if (std::find(known.begin(), known.end(), k) != known.end()) continue;
    std::string msg = "unknown key '" + k + "'";
    const std::string near = closest_key(k, known);
    msg += near.empty() ? " (see docs/model-format.md)" : " (did you mean '" + near + "'?)";
    bad(in.where(k), msg);
  }
}

Eigen::VectorXd as_vector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}
std::vector<double> as_std(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

std::pair<double, double> read_range(const YamlReader& in, const char* key) {
  const std::vector<double> r = in.numbers(key);
  if (r.size() != 2 || !(r[1] > r[0])) {
    bad(in.where(key), "expected [T0, T1] in seconds with T1 > T0");
  }
  return {r[0], r[1]};
}

ParameterEstimate read_estimate(const YamlReader& e) {
  require_known_keys(e, {"parameter_names", "parameters", "standard_deviations", "correlations",
                         "noise_variance"});
  ParameterEstimate p;
  p.values = as_vector(e.numbers("parameters"));
  const Eigen::Index n = p.values.size();
  if (e.has("parameter_names")) p.names = e.texts("parameter_names");
  if (!p.names.empty() && static_cast<Eigen::Index>(p.names.size()) != n) {
    bad(e.where("parameter_names"), "expected " + std::to_string(n) +
                                        " names (one per parameter), got " +
                                        std::to_string(p.names.size()));
  }
  if (e.has("standard_deviations")) {
    p.standard_deviations = as_vector(e.numbers("standard_deviations"));
    if (p.standard_deviations.size() != n) {
      bad(e.where("standard_deviations"), "expected " + std::to_string(n) + " values, got " +
                                              std::to_string(p.standard_deviations.size()));
    }
  }
  if (e.has("correlations")) {
    p.correlations = e.matrix("correlations");
    if (p.correlations.rows() != n || p.correlations.cols() != n) {
      bad(e.where("correlations"),
          "expected a " + std::to_string(n) + "x" + std::to_string(n) + " matrix");
    }
  }
  if (e.has("noise_variance")) p.noise_variance = e.number("noise_variance");
  return p;
}

bool is_identifier(const std::string& k) {
  const auto alpha = [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
  };
  if (k.empty() || !alpha(k[0])) return false;
  return std::all_of(k.begin(), k.end(),
                     [&](char c) { return alpha(c) || (c >= '0' && c <= '9'); });
}

// Details are kept as they were read and written back as they are: the same rules as the
// writer's (identifier keys, no NaN), so what loads can be saved again.
std::vector<std::pair<std::string, DetailValue>> read_details(const YamlReader& d) {
  std::vector<std::pair<std::string, DetailValue>> out;
  for (const auto& k : d.keys()) {
    if (!is_identifier(k))
      bad(d.where(k), "a details key must be an identifier ([A-Za-z_][A-Za-z0-9_]*)");
    for (const auto& [seen, v] : out) {
      if (seen == k) bad(d.where(k), "duplicate key");
    }
    if (d.is_number(k)) {
      if (std::isnan(d.number(k))) bad(d.where(k), "expected a number, got NaN");
      out.emplace_back(k, d.number(k));
    } else if (d.is_text(k)) {
      out.emplace_back(k, d.text(k));
    } else if (d.is_sequence(k)) {
      try {
        const Eigen::MatrixXd m = d.matrix(k);
        if (m.array().isNaN().any()) bad(d.where(k), "expected numbers, got NaN");
        out.emplace_back(k, m);
      } catch (const std::invalid_argument&) {
        out.emplace_back(k, d.texts(k));
      }
    } else {
      bad(d.where(k), "expected a number, text or a sequence (details are flat)");
    }
  }
  return out;
}

// ------------------------------------------------------------------ older files
// Files written before the one schema: a LinearModel at top level (greybox, rig --live-rls),
// identify's flat polynomial keys, a bare parameter file (refine, hand-written).
bool is_legacy_params(const YamlReader& doc) { return doc.has("beam_length_m"); }

ModelFile read_legacy(const YamlReader& doc) {
  ModelFile m;
  const std::string file = doc.file();
  if (doc.has("format") && doc.is_text("format") && doc.text("format") == "flexid-log") {
    bad(file,
        "a log sidecar, not a model file; make a physical model of its parameters with "
        "`flexid model --params " +
            file + " --format yaml --out MODEL.yaml`");
  }
  if (doc.has("type") && doc.has("sample_period_s") && !doc.has("A")) {
    bad(file, "a controller file (type '" + (doc.is_text("type") ? doc.text("type") : "?") +
                  "', written by flexid design), not a model file");
  }
  if (doc.has("Cy") && doc.has("M")) {
    bad(file,
        "an old `flexid model --format yaml` printout (it holds no parameters); write a "
        "model file with `flexid model --preset NAME|--params FILE --format yaml --out " +
            file + " --force`");
  }
  if (doc.has("A") && doc.has("states")) {
    m.kind = ModelKind::kStateSpace;
    m.state_space = read_linear_model(doc);
    m.sample_period_s = m.state_space.sample_period_s();
    m.inputs = m.state_space.input_names;
    for (const auto& o : m.state_space.output_names) m.outputs.push_back(column_of_channel(o));
    if (doc.has("method")) m.method = doc.text("method");
    if (doc.has("fit_percent")) m.fit_percent = doc.number("fit_percent");
    if (doc.has("fit_kind")) m.fit_kind = doc.text("fit_kind");
    if (doc.has("parameters") && doc.has("parameter_std")) {
      const Eigen::MatrixXd p = doc.matrix("parameters"), s = doc.matrix("parameter_std");
      if (p.size() == s.size()) {
        m.estimate.values = Eigen::Map<const Eigen::VectorXd>(p.data(), p.size());
        m.estimate.standard_deviations = Eigen::Map<const Eigen::VectorXd>(s.data(), s.size());
      }
    }
  } else if (doc.has("b") && doc.has("nk")) {
    m.kind = ModelKind::kPolynomial;
    auto vec = [&](const char* key) { return as_vector(doc.numbers(key)); };
    m.polynomial.a = doc.has("a") ? vec("a") : Eigen::VectorXd::Ones(1);
    m.polynomial.b = vec("b");
    m.polynomial.c = doc.has("c") ? vec("c") : Eigen::VectorXd::Ones(1);
    m.polynomial.f = doc.has("f") ? vec("f") : Eigen::VectorXd::Ones(1);
    m.polynomial.nk = doc.integer("nk");
    const char* ts_key = doc.has("sample_period_s") ? "sample_period_s" : "Ts";
    m.polynomial.sample_period_s = doc.number(ts_key);
    m.sample_period_s = m.polynomial.sample_period_s;
    m.inputs = {doc.has("input") ? doc.text("input") : std::string(columns::kTorque)};
    m.outputs = {doc.has("output") ? doc.text("output") : std::string(columns::kTip)};
    if (doc.has("method")) m.method = doc.text("method");
    if (doc.has("source_log")) m.logs = {doc.text("source_log")};
    if (doc.has("fit_percent")) m.fit_percent = doc.number("fit_percent");
    if (doc.has("fit_kind")) m.fit_kind = doc.text("fit_kind");
    if (doc.has("fit_data")) m.fit_data = doc.text("fit_data");
    if (doc.has("continuous_method")) m.continuous_method = doc.text("continuous_method");
    if (doc.has("warnings")) m.warnings = doc.texts("warnings");
    m.estimate.values = m.polynomial.parameters();
    m.estimate.names = m.polynomial.parameter_names();
    for (const char* key : {"parameter_standard_deviations", "parameter_std"}) {
      if (doc.has(key)) m.estimate.standard_deviations = vec(key);
    }
  } else if (is_legacy_params(doc)) {
    m.kind = ModelKind::kPhysical;
    m.params = read_params(doc);
    m.method = "physical";
    m.inputs = {std::string(columns::kTorque)};
    m.outputs = {std::string(columns::kTip)};
  } else {
    bad(file,
        "not a model file (expected 'format: flexid-model' with kind physical, "
        "state_space or polynomial; see docs/model-format.md)");
  }
  m.structure = m.kind == ModelKind::kPolynomial ? m.polynomial.structure() : "";
  m.name = doc.is_text("name") ? doc.text("name") : std::filesystem::path(file).stem().string();
  if (doc.is_text("method")) m.method = doc.text("method");
  if (m.kind != ModelKind::kPolynomial && doc.has("warnings")) {
    for (const auto& w : doc.texts("warnings")) m.warnings.push_back(w);
  }
  m.warnings.push_back(
      "read from an older file layout; `flexid` commands now write "
      "docs/model-format.md (re-save to convert)");
  check_model_file(m, file);
  return m;
}

std::string default_structure(const ModelFile& m) {
  switch (m.kind) {
    case ModelKind::kPhysical:
      return std::to_string(m.elements) + " Hermite element" + (m.elements == 1 ? "" : "s");
    case ModelKind::kStateSpace:
      return "state space, " + std::to_string(m.state_space.states()) + " states, " +
             (m.is_continuous() ? "continuous" : "discrete");
    case ModelKind::kPolynomial:
      return m.polynomial.structure();
  }
  return "";
}

}  // namespace

std::string to_string(ModelKind kind) {
  switch (kind) {
    case ModelKind::kPhysical:
      return "physical";
    case ModelKind::kStateSpace:
      return "state_space";
    case ModelKind::kPolynomial:
      return "polynomial";
  }
  return "?";
}

bool ModelFile::has_joint_reference_input() const {
  return inputs.size() == 1 && inputs[0] == columns::kJointReference;
}

std::string channel_of_column(const std::string& column) {
  for (const auto& [ch, col] : channel_columns()) {
    if (col == column) return ch;
  }
  return column;
}
std::string column_of_channel(const std::string& channel) {
  for (const auto& [ch, col] : channel_columns()) {
    if (ch == channel) return col;
  }
  return channel;
}

void check_model_file(const ModelFile& m, const std::string& where) {
  const auto fail = [&](const std::string& key, const std::string& what) {
    bad(where + ": " + key, what);
  };
  if (!(m.sample_period_s >= 0.0) || !std::isfinite(m.sample_period_s)) {
    fail("sample_period_s", "expected a sample period >= 0 s (0: continuous time)");
  }
  if (m.inputs.empty()) fail("inputs", "expected at least one input name");
  if (m.outputs.empty()) fail("outputs", "expected at least one output name");
  for (const auto* names : {&m.inputs, &m.outputs}) {
    for (const auto& n : *names) {
      if (n.empty()) fail(names == &m.inputs ? ": inputs" : ": outputs", "empty name");
    }
  }
  switch (m.kind) {
    case ModelKind::kPhysical:
      if (m.sample_period_s != 0.0) {
        fail("sample_period_s", "a physical model is continuous (expected 0)");
      }
      if (m.elements < 1 || m.elements > model::kMaxElements) {
        fail("physical.elements", "expected 1.." + std::to_string(model::kMaxElements) +
                                      " Hermite elements, got " + std::to_string(m.elements));
      }
      if (m.inputs.size() != 1 || m.inputs[0] != columns::kTorque) {
        fail("inputs", "a physical model's input is torque_Nm");
      }
      try {
        model::validate(m.params);
      } catch (const std::invalid_argument& e) {
        fail("physical.params", e.what());
      }
      break;
    case ModelKind::kStateSpace: {
      const model::LinearModel& s = m.state_space;
      if (s.states() == 0) fail("state_space.A", "expected at least one state");
      if (static_cast<int>(m.inputs.size()) != s.inputs()) {
        fail("inputs", "expected " + std::to_string(s.inputs()) + " names (columns of B), got " +
                           std::to_string(m.inputs.size()));
      }
      if (static_cast<int>(m.outputs.size()) != s.outputs()) {
        fail("outputs", "expected " + std::to_string(s.outputs()) + " names (rows of C), got " +
                            std::to_string(m.outputs.size()));
      }
      if (s.sample_period_s() != m.sample_period_s) {
        fail("sample_period_s", "differs from the state-space model's");
      }
      break;
    }
    case ModelKind::kPolynomial:
      try {
        m.polynomial.validate();
      } catch (const std::invalid_argument& e) {
        fail("polynomial", e.what());
      }
      if (m.inputs.size() != 1 || m.outputs.size() != 1) {
        fail("inputs", "a polynomial model has one input and one output");
      }
      if (m.polynomial.sample_period_s != m.sample_period_s) {
        fail("sample_period_s", "expected the polynomial model's sample period (> 0)");
      }
      if (m.continuous_method != "tustin" && m.continuous_method != "zoh") {
        fail("polynomial.continuous_method",
             "expected tustin or zoh, got '" + m.continuous_method + "'");
      }
      if (!(m.prewarp_rad_s >= 0.0) || !std::isfinite(m.prewarp_rad_s)) {
        fail("polynomial.prewarp_rad_s", "expected a frequency >= 0 rad/s (0: no prewarp)");
      }
      break;
  }
  const ParameterEstimate& e = m.estimate;
  if (!e.names.empty() && static_cast<Eigen::Index>(e.names.size()) != e.values.size()) {
    fail("estimate.parameter_names", "one name per parameter");
  }
  if (e.standard_deviations.size() != 0 && e.standard_deviations.size() != e.values.size()) {
    fail("estimate.standard_deviations", "one value per parameter");
  }
  if (!e.values.allFinite()) fail("estimate.parameters", "every parameter must be finite");
  for (Eigen::Index i = 0; i < e.standard_deviations.size(); ++i) {
    if (!(e.standard_deviations(i) >= 0.0)) {
      fail("estimate.standard_deviations", "expected values >= 0 (+inf: not determined)");
    }
  }
  if (m.joint_loop) {
    const model::JointPdGains& j = *m.joint_loop;
    if (!(j.kp_n_m_per_rad > 0) || !std::isfinite(j.kp_n_m_per_rad))
      fail("joint_loop.kp", "expected > 0 N m/rad");
    if (!(j.kv_n_m_s_per_rad >= 0) || !std::isfinite(j.kv_n_m_s_per_rad))
      fail("joint_loop.kv", "expected >= 0 N m s/rad");
    if (!(j.velocity_filter_hz >= 0) || !std::isfinite(j.velocity_filter_hz)) {
      fail("joint_loop.velocity_filter_hz", "expected >= 0 Hz (0: no filter)");
    }
  }
}

void write_model_file(YamlWriter& w, const ModelFile& m) {
  check_model_file(m);
  w.write("format", kFormatName);
  w.write("format_version", kFormatVersion);
  w.write("kind", to_string(m.kind));
  if (!m.name.empty()) w.write("name", m.name);
  if (!m.method.empty()) w.write("method", m.method);
  w.write("structure", m.structure.empty() ? default_structure(m) : m.structure);
  w.write("flexid_version", FLEXID_VERSION);
  w.write("created_utc", detail::utc_timestamp_now());
  if (!m.command.empty()) w.write("command", m.command);
  if (!m.logs.empty()) {
    w.begin_map("data");
    w.write("logs", m.logs);
    if (m.estimation_range_s) {
      w.write("estimation_range_s",
              std::vector<double>{m.estimation_range_s->first, m.estimation_range_s->second});
    }
    if (m.validation_range_s) {
      w.write("validation_range_s",
              std::vector<double>{m.validation_range_s->first, m.validation_range_s->second});
    }
    if (!m.validation_log.empty()) w.write("validation_log", m.validation_log);
    w.end_map();
  }
  w.write("inputs", m.inputs);
  w.write("outputs", m.outputs);
  bool any_unit = false;
  for (const auto* names : {&m.inputs, &m.outputs}) {
    for (const auto& n : *names) any_unit = any_unit || is_known_column(n);
  }
  if (any_unit) {
    w.begin_map("units");
    std::vector<std::string> done;
    for (const auto* names : {&m.inputs, &m.outputs}) {
      for (const auto& n : *names) {
        if (!is_known_column(n) || std::find(done.begin(), done.end(), n) != done.end()) continue;
        w.write(n, column_unit(n));
        done.push_back(n);
      }
    }
    w.end_map();
  }
  w.write("sample_period_s", m.sample_period_s);
  if (m.joint_loop) {
    w.begin_map("joint_loop");
    w.write("type", "joint-pd");
    w.write("kp", m.joint_loop->kp_n_m_per_rad);
    w.write("kv", m.joint_loop->kv_n_m_s_per_rad);
    w.write("velocity_filter_hz", m.joint_loop->velocity_filter_hz);
    w.end_map();
  }
  if (std::isfinite(m.fit_percent)) {
    w.begin_map("fit");
    w.write("percent", m.fit_percent);
    if (!m.fit_kind.empty()) w.write("kind", m.fit_kind);
    if (!m.fit_data.empty()) w.write("data", m.fit_data);
    w.end_map();
  }
  w.write("warnings", m.warnings);
  if (m.estimate.values.size() > 0) {
    const ParameterEstimate& e = m.estimate;
    w.begin_map("estimate");
    if (!e.names.empty()) w.write("parameter_names", e.names);
    w.write("parameters", as_std(e.values));
    if (e.standard_deviations.size()) w.write("standard_deviations", as_std(e.standard_deviations));
    if (e.correlations.size()) w.write("correlations", e.correlations);
    if (std::isfinite(e.noise_variance)) w.write("noise_variance", e.noise_variance);
    w.end_map();
  }
  switch (m.kind) {
    case ModelKind::kPhysical:
      w.begin_map("physical");
      if (!m.preset.empty()) w.write("preset", m.preset);
      w.write("elements", m.elements);
      write_params(w, m.params, "params");
      w.end_map();
      break;
    case ModelKind::kStateSpace:
      w.begin_map("state_space");
      w.write("A", m.state_space.a());
      w.write("B", m.state_space.b());
      w.write("C", m.state_space.c());
      w.write("D", m.state_space.d());
      if (!m.state_space.state_names.empty()) w.write("state_names", m.state_space.state_names);
      w.end_map();
      break;
    case ModelKind::kPolynomial: {
      const model::PolynomialModel& p = m.polynomial;
      w.begin_map("polynomial");
      w.write("na", p.na());
      w.write("nb", p.nb());
      w.write("nc", p.nc());
      w.write("nf", p.nf());
      w.write("nk", p.nk);
      // Ascending powers of q^-1 (MATLAB idpoly); b holds the nk leading zeros.
      w.write("a", as_std(p.a));
      w.write("b", as_std(p.b));
      w.write("c", as_std(p.c));
      w.write("f", as_std(p.f));
      w.write("continuous_method", m.continuous_method);
      w.write("prewarp_rad_s", m.prewarp_rad_s);
      w.end_map();
      break;
    }
  }
  if (!m.details.empty()) {
    w.begin_map("details");
    for (const auto& detail : m.details) {
      std::visit([&](const auto& x) { w.write(detail.first, x); }, detail.second);
    }
    w.end_map();
  }
}

void save_model_file(const std::string& path, const ModelFile& m, bool overwrite) {
  YamlWriter w;
  write_model_file(w, m);
  w.save(path, overwrite);
}

ModelFile read_model_file(const YamlReader& doc) {
  if (!doc.has("format")) return read_legacy(doc);
  if (!doc.is_text("format") || doc.text("format") != kFormatName) {
    if (doc.is_text("format") && doc.text("format") == "flexid-log") return read_legacy(doc);
    bad(doc.where("format"), "expected 'flexid-model'");
  }
  require_known_keys(
      doc, {"format",         "format_version",  "kind",       "name",   "method",   "structure",
            "flexid_version", "created_utc",     "command",    "data",   "inputs",   "outputs",
            "units",          "sample_period_s", "joint_loop", "fit",    "warnings", "estimate",
            "physical",       "state_space",     "polynomial", "details"});
  const int version = doc.integer("format_version");
  if (version < 1 || version > kFormatVersion) {
    bad(doc.where("format_version"), "this flexid reads model format version 1 to " +
                                         std::to_string(kFormatVersion) + ", got " +
                                         std::to_string(version) + " (a newer flexid wrote it?)");
  }
  ModelFile m;
  const std::string kind = doc.text("kind");
  if (kind == "physical") {
    m.kind = ModelKind::kPhysical;
  } else if (kind == "state_space") {
    m.kind = ModelKind::kStateSpace;
  } else if (kind == "polynomial") {
    m.kind = ModelKind::kPolynomial;
  } else {
    bad(doc.where("kind"), "expected physical, state_space or polynomial, got '" + kind + "'");
  }
  const char* payload = kind == "physical"      ? "physical"
                        : kind == "state_space" ? "state_space"
                                                : "polynomial";
  for (const char* other : {"physical", "state_space", "polynomial"}) {
    if (std::string(other) != payload && doc.has(other)) {
      bad(doc.where(other), "a " + kind + " model has no '" + other + "' section");
    }
  }
  m.name = doc.has("name") ? doc.text("name") : std::filesystem::path(doc.file()).stem().string();
  if (doc.has("method")) m.method = doc.text("method");
  if (doc.has("structure")) m.structure = doc.text("structure");
  if (doc.has("command")) m.command = doc.text("command");
  if (doc.has("data")) {
    const YamlReader d = doc.child("data");
    require_known_keys(d, {"logs", "estimation_range_s", "validation_range_s", "validation_log"});
    if (d.has("logs")) m.logs = d.texts("logs");
    if (d.has("estimation_range_s")) m.estimation_range_s = read_range(d, "estimation_range_s");
    if (d.has("validation_range_s")) m.validation_range_s = read_range(d, "validation_range_s");
    if (d.has("validation_log")) m.validation_log = d.text("validation_log");
  }
  m.inputs = doc.texts("inputs");
  m.outputs = doc.texts("outputs");
  m.sample_period_s = doc.number("sample_period_s");
  if (doc.has("joint_loop")) {
    const YamlReader j = doc.child("joint_loop");
    require_known_keys(j, {"type", "kp", "kv", "velocity_filter_hz"});
    if (j.has("type") && j.text("type") != "joint-pd") {
      bad(j.where("type"), "expected joint-pd, got '" + j.text("type") + "'");
    }
    model::JointPdGains info;
    info.kp_n_m_per_rad = j.number("kp");
    info.kv_n_m_s_per_rad = j.number("kv");
    info.velocity_filter_hz = j.has("velocity_filter_hz") ? j.number("velocity_filter_hz") : 0.0;
    m.joint_loop = info;
  }
  if (doc.has("fit")) {
    const YamlReader f = doc.child("fit");
    require_known_keys(f, {"percent", "kind", "data"});
    m.fit_percent = f.number("percent");
    if (f.has("kind")) m.fit_kind = f.text("kind");
    if (f.has("data")) m.fit_data = f.text("data");
  }
  if (doc.has("warnings"))
    m.warnings = doc.is_sequence("warnings") || doc.is_text("warnings")
                     ? doc.texts("warnings")
                     : std::vector<std::string>{};
  if (doc.has("estimate")) m.estimate = read_estimate(doc.child("estimate"));
  switch (m.kind) {
    case ModelKind::kPhysical: {
      const YamlReader p = doc.child("physical");
      require_known_keys(p, {"preset", "elements", "params"});
      if (p.has("preset")) m.preset = p.text("preset");
      m.elements = p.has("elements") ? p.integer("elements") : 1;
      m.params = read_params(p.child("params"));
      break;
    }
    case ModelKind::kStateSpace: {
      const YamlReader s = doc.child("state_space");
      require_known_keys(s, {"A", "B", "C", "D", "state_names"});
      const Eigen::MatrixXd a = s.matrix("A");
      const Eigen::Index n = a.rows();
      if (a.cols() != n)
        bad(s.where("A"), "expected a square matrix, got " + std::to_string(a.rows()) + "x" +
                              std::to_string(a.cols()));
      const Eigen::Index nu = static_cast<Eigen::Index>(m.inputs.size());
      const Eigen::Index ny = static_cast<Eigen::Index>(m.outputs.size());
      const auto sized = [&](const char* key, Eigen::Index rows, Eigen::Index cols) {
        const bool zero_d = std::string(key) == "D" && !s.has("D");  // D may be left out
        const Eigen::MatrixXd x = zero_d ? Eigen::MatrixXd::Zero(rows, cols) : s.matrix(key);
        if (x.rows() != rows || x.cols() != cols) {
          bad(s.where(key), "expected a " + std::to_string(rows) + "x" + std::to_string(cols) +
                                " matrix (" + std::to_string(n) + " states, " + std::to_string(nu) +
                                " inputs, " + std::to_string(ny) + " outputs), got " +
                                std::to_string(x.rows()) + "x" + std::to_string(x.cols()));
        }
        return x;
      };
      const Eigen::MatrixXd b = sized("B", n, nu), c = sized("C", ny, n), d = sized("D", ny, nu);
      try {
        m.state_space = model::LinearModel(a, b, c, d, m.sample_period_s);
      } catch (const std::invalid_argument& e) {
        bad(s.where(), e.what());
      }
      if (s.has("state_names")) {
        m.state_space.state_names = s.texts("state_names");
        if (static_cast<Eigen::Index>(m.state_space.state_names.size()) != n) {
          bad(s.where("state_names"), "expected " + std::to_string(n) + " names");
        }
      }
      m.state_space.input_names = m.inputs;
      for (const auto& o : m.outputs) m.state_space.output_names.push_back(channel_of_column(o));
      break;
    }
    case ModelKind::kPolynomial: {
      const YamlReader p = doc.child("polynomial");
      require_known_keys(p, {"na", "nb", "nc", "nf", "nk", "a", "b", "c", "f", "continuous_method",
                             "prewarp_rad_s"});
      model::PolynomialModel& poly = m.polynomial;
      poly.a = as_vector(p.numbers("a"));
      poly.b = as_vector(p.numbers("b"));
      poly.c = p.has("c") ? as_vector(p.numbers("c")) : Eigen::VectorXd::Ones(1);
      poly.f = p.has("f") ? as_vector(p.numbers("f")) : Eigen::VectorXd::Ones(1);
      poly.nk = p.integer("nk");
      poly.sample_period_s = m.sample_period_s;
      const std::pair<const char*, int> orders[] = {
          {"na", poly.na()}, {"nb", poly.nb()}, {"nc", poly.nc()}, {"nf", poly.nf()}};
      for (const auto& [key, have] : orders) {
        if (p.has(key) && p.integer(key) != have) {
          bad(p.where(key), std::to_string(p.integer(key)) + " disagrees with the coefficients (" +
                                std::to_string(have) + ")");
        }
      }
      if (p.has("continuous_method")) m.continuous_method = p.text("continuous_method");
      if (p.has("prewarp_rad_s")) m.prewarp_rad_s = p.number("prewarp_rad_s");
      break;
    }
  }
  if (doc.has("details")) m.details = read_details(doc.child("details"));
  check_model_file(m, doc.file());
  if (m.structure.empty()) m.structure = default_structure(m);
  return m;
}

ModelFile load_model_file(const std::string& path) {
  return read_model_file(YamlReader::open(path));
}

Eigen::MatrixXd complex_rows(const Eigen::Ref<const Eigen::VectorXcd>& z) {
  Eigen::MatrixXd m(z.size(), 2);
  for (Eigen::Index i = 0; i < z.size(); ++i) m.row(i) << z(i).real(), z(i).imag();
  return m;
}

}  // namespace flexid::datasets
