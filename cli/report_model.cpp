#include "report_model.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <filesystem>
#include <numbers>
#include <stdexcept>

#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/lsim.hpp"

namespace flexid::cli::report {
namespace {

std::vector<double> to_std(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

ident::PolynomialModel read_polynomial(const datasets::YamlReader& in) {
  ident::PolynomialModel m;
  auto vec = [&](const char* key) {
    const std::vector<double> v = in.numbers(key);
    return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(v.data(), v.size()));
  };
  m.a = in.has("a") ? vec("a") : Eigen::VectorXd::Ones(1);
  m.b = vec("b");
  m.c = in.has("c") ? vec("c") : Eigen::VectorXd::Ones(1);
  m.f = in.has("f") ? vec("f") : Eigen::VectorXd::Ones(1);
  m.nk = in.integer("nk");
  if (in.has("Ts")) {
    m.sample_period_s = in.number("Ts");
  } else if (in.has("sample_period_s")) {
    m.sample_period_s = in.number("sample_period_s");
  } else {
    throw std::invalid_argument(in.where("Ts") +
                                ": missing (the sample period of the polynomial model, s)");
  }
  try {
    m.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(in.where() + ": " + e.what());
  }
  return m;
}

std::string output_column_for(const IdentifiedModel& m, const datasets::Dataset& d) {
  std::string name = m.ss.output_names.empty() ? "" : m.ss.output_names.front();
  if (!name.empty() && d.has(name)) return name;
  if (name == "tip") return std::string(datasets::columns::kTip);
  if (name == "hub" || name == "joint" || name == "theta") {
    return std::string(datasets::columns::kJointAngle);
  }
  if (name.rfind("gauge", 0) == 0 && d.has(name + "_per_m")) return name + "_per_m";
  return d.has(datasets::columns::kTip) ? std::string(datasets::columns::kTip)
                                        : std::string(datasets::columns::kJointAngle);
}

model::OutputChannel channel_for(const std::string& column) {
  if (column == datasets::columns::kJointAngle) return model::OutputChannel::kHub;
  if (column == datasets::columns::kGauge1) return model::OutputChannel::kGauge1;
  if (column == datasets::columns::kGauge2) return model::OutputChannel::kGauge2;
  if (column == datasets::columns::kGauge3) return model::OutputChannel::kGauge3;
  return model::OutputChannel::kTip;
}

std::vector<double> unwrap_deg(std::vector<double> phase_rad) {
  for (std::size_t i = 1; i < phase_rad.size(); ++i) {
    double d = phase_rad[i] - phase_rad[i - 1];
    while (d > std::numbers::pi) {
      phase_rad[i] -= 2 * std::numbers::pi;
      d -= 2 * std::numbers::pi;
    }
    while (d < -std::numbers::pi) {
      phase_rad[i] += 2 * std::numbers::pi;
      d += 2 * std::numbers::pi;
    }
  }
  for (double& p : phase_rad) p *= 180.0 / std::numbers::pi;
  return phase_rad;
}

struct PoleZero {
  Eigen::VectorXcd poles, zeros;
};

PoleZero pole_zero(const IdentifiedModel& m) {
  if (m.polynomial) {
    const model::TransferFunction g = ident::input_transfer_function(m.poly);
    return {g.poles(), g.zeros()};
  }
  return {m.ss.poles(), m.ss.zeros()};
}

void add_roots(Plot& plot, const Eigen::VectorXcd& r, const std::string& label, int marker,
               std::uint32_t color) {
  Series s;
  s.label = label;
  s.style = SeriesStyle::kPoints;
  s.marker = marker;
  s.color = color;
  for (const auto& z : r) {
    if (!std::isfinite(z.real()) || !std::isfinite(z.imag())) continue;
    s.x.push_back(z.real());
    s.y.push_back(z.imag());
  }
  plot.series.push_back(std::move(s));
}

constexpr std::uint32_t kPalette[] = {0x0072b2, 0xd55e00, 0x009e73, 0xcc79a7,
                                      0xe69f00, 0x56b4e9, 0x000000};
std::uint32_t color(std::size_t i) { return kPalette[i % std::size(kPalette)]; }

}  // namespace

IdentifiedModel load_identified_model(const std::string& path) {
  const datasets::YamlReader doc = datasets::YamlReader::open(path);
  IdentifiedModel m;
  m.file = path;
  m.name = doc.has("name") ? doc.text("name") : std::filesystem::path(path).stem().string();
  if (doc.has("A") || doc.has("model")) {
    m.ss = doc.has("A") ? datasets::read_linear_model(doc)
                        : datasets::read_linear_model(doc, "model");
  } else if (doc.has("b") || doc.has("polynomial")) {
    m.polynomial = true;
    m.poly = read_polynomial(doc.has("b") ? doc : doc.child("polynomial"));
    m.ss = ident::to_linear_model(m.poly);
    m.structure = m.poly.structure();
    m.parameters = m.poly.parameters();
    for (int i = 1; i <= m.poly.na(); ++i) m.parameter_names.push_back("a" + std::to_string(i));
    for (int i = 1; i <= m.poly.nb(); ++i) m.parameter_names.push_back("b" + std::to_string(i));
    for (int i = 1; i <= m.poly.nc(); ++i) m.parameter_names.push_back("c" + std::to_string(i));
    for (int i = 1; i <= m.poly.nf(); ++i) m.parameter_names.push_back("f" + std::to_string(i));
  } else {
    throw std::invalid_argument(path +
                                ": not a model file (expected a LinearModel with key A, a "
                                "'model' map, or a polynomial model with key b)");
  }
  if (doc.has("method")) m.method = doc.text("method");
  if (doc.has("structure")) m.structure = doc.text("structure");
  if (doc.has("parameters")) {
    const std::vector<double> p = doc.numbers("parameters");
    m.parameters = Eigen::Map<const Eigen::VectorXd>(p.data(), p.size());
  }
  if (doc.has("parameter_names")) m.parameter_names = doc.texts("parameter_names");
  if (doc.has("parameter_std")) {
    const std::vector<double> s = doc.numbers("parameter_std");
    m.parameter_std = Eigen::Map<const Eigen::VectorXd>(s.data(), s.size());
    if (m.parameter_std.size() != m.parameters.size()) {
      throw std::invalid_argument(doc.where("parameter_std") + ": " +
                                  std::to_string(m.parameter_std.size()) + " values for " +
                                  std::to_string(m.parameters.size()) + " parameters");
    }
  }
  if (doc.has("warnings")) m.warnings = doc.texts("warnings");
  if (m.structure.empty()) {
    m.structure = "state space, " + std::to_string(m.ss.states()) + " states, " +
                  (m.ss.is_continuous() ? "continuous" : "discrete");
  }
  return m;
}

std::string build_model_report(const ModelReportOptions& o) {
  if (o.model_files.empty()) throw std::invalid_argument("report model: no model file given");
  if (o.horizon < 1) throw std::invalid_argument("report model: --horizon must be >= 1");
  std::vector<IdentifiedModel> models;
  for (const auto& f : o.model_files) models.push_back(load_identified_model(f));

  std::vector<std::string> log_warnings;
  const datasets::Dataset data = datasets::read_log(o.log_file, {}, &log_warnings);
  const double ts = data.sample_period_s();
  const std::string in_col =
      !o.input_column.empty() ? o.input_column
      : data.has(datasets::columns::kTorque) ? std::string(datasets::columns::kTorque)
                                             : std::string(datasets::columns::kTorqueCommand);
  const std::string out_col =
      !o.output_column.empty() ? o.output_column : output_column_for(models.front(), data);
  for (const auto& c : {in_col, out_col}) {
    if (!data.has(c)) {
      throw std::invalid_argument(o.log_file + ": no column '" + c +
                                  "' (choose one with --input / --output)");
    }
  }
  const Eigen::VectorXd u = data.column(in_col), y = data.column(out_col);
  const Eigen::VectorXd t = data.time();
  ident::ResidualTestOptions rto;
  rto.max_lag = o.max_lag;

  const model::PhysicalParams params =
      o.params_file.empty() ? model::preset(o.preset) : datasets::load_params(o.params_file);
  const std::string physical_name =
      o.params_file.empty() ? "physical (" + o.preset + ")" : "physical (" + o.params_file + ")";
  const model::LinearModel physical =
      model::FlexibleLinkModel(params, 1).state_space({channel_for(out_col)});

  HtmlReport html("flexid model report");
  html.paragraph("Log " + o.log_file + ": " + std::to_string(data.samples()) + " samples at " +
                 format_number(ts * 1e3, 4) + " ms; input " + in_col + ", output " + out_col +
                 ". Models: " + std::to_string(models.size()) + ".");

  // Fits and residuals.
  Plot sim{"fit-simulation", "Measured vs simulated output", "time [s]", out_col};
  Plot kstep{"fit-kstep", "Measured vs " + std::to_string(o.horizon) + "-step-ahead prediction",
             "time [s]", out_col};
  Plot acf{"residual-autocorrelation", "Residual autocorrelation (99 % bounds)", "lag",
           "r_ee(k)"};
  Plot ccf{"residual-cross-correlation", "Input-residual cross-correlation (99 % bounds)", "lag",
           "r_ue(k)"};
  for (Plot* p : {&sim, &kstep}) {
    p->series.push_back({"measured", to_std(t), to_std(y), SeriesStyle::kLine, 2, 0x999999});
  }
  std::vector<std::vector<std::string>> fit_rows;
  std::vector<std::string> all_warnings = log_warnings;
  double bound = 0.0;
  for (std::size_t i = 0; i < models.size(); ++i) {
    const IdentifiedModel& m = models[i];
    for (const auto& w : m.warnings) all_warnings.push_back(m.name + ": " + w);
    ident::Fit sim_fit, k_fit;
    Eigen::VectorXd y_sim, y_k, residuals;
    std::string residual_kind;
    if (m.polynomial) {
      if (std::abs(m.poly.sample_period_s - ts) > 1e-9 * ts) {
        all_warnings.push_back(m.name + ": model sample period " +
                               format_number(m.poly.sample_period_s) + " s differs from the log's " +
                               format_number(ts) + " s");
      }
      y_sim = ident::simulate(m.poly, u);
      y_k = ident::predict(m.poly, u, y, o.horizon);
      residuals = ident::prediction_errors(m.poly, u, y);
      residual_kind = "one-step prediction errors";
    } else {
      const model::LsimResult r = model::lsim(m.ss, u, ts);
      y_sim = r.y.col(0);
      // A state-space model file carries no noise model: its k-step predictor is the
      // simulation (as MATLAB's compare for an OE-type model).
      y_k = y_sim;
      residuals = y - y_sim;
      residual_kind = "simulation errors (no noise model)";
    }
    sim_fit = {ident::fit_percent(y, y_sim), 0};
    k_fit = {ident::fit_percent(y, y_k), o.horizon};
    const ident::ResidualTest rt = ident::residual_test(residuals, u, rto);
    bound = rt.bound;
    const std::uint32_t c = color(i);
    char lbl[160];
    std::snprintf(lbl, sizeof lbl, "%s: %s fit %.1f %%", m.name.c_str(), sim_fit.label().c_str(),
                  sim_fit.percent);
    sim.series.push_back({lbl, to_std(t), to_std(y_sim), SeriesStyle::kLine, 2, c});
    std::snprintf(lbl, sizeof lbl, "%s: %d-step %s fit %.1f %%", m.name.c_str(), o.horizon,
                  m.polynomial ? "prediction" : "(= simulation)", k_fit.percent);
    kstep.series.push_back({lbl, to_std(t), to_std(y_k), SeriesStyle::kLine, 2, c});
    std::vector<double> lags(rt.autocorrelation.size()), xlags(rt.cross_correlation.size());
    for (std::size_t k = 0; k < lags.size(); ++k) lags[k] = static_cast<double>(k) + 0.15 * i;
    for (std::size_t k = 0; k < xlags.size(); ++k) {
      xlags[k] = static_cast<double>(k) - rt.max_lag + 0.15 * i;
    }
    acf.series.push_back({m.name, lags, to_std(rt.autocorrelation), SeriesStyle::kImpulses, 2, c});
    if (rt.cross_correlation.size() > 0) {
      ccf.series.push_back(
          {m.name, xlags, to_std(rt.cross_correlation), SeriesStyle::kImpulses, 2, c});
    }
    fit_rows.push_back({m.name, m.structure, m.method.empty() ? "\u2014" : m.method,
                        format_number(sim_fit.percent, 4), format_number(k_fit.percent, 4),
                        residual_kind, rt.white ? "yes" : "no", rt.independent ? "yes" : "no",
                        std::to_string(rt.autocorrelation_violations) + " / " +
                            std::to_string(rt.cross_correlation_violations)});
    std::vector<std::string> mw;
    ident::add_model_warnings(
        m.polynomial ? ident::input_transfer_function(m.poly) : m.ss.transfer_function(), mw);
    for (const auto& w : mw) all_warnings.push_back(m.name + ": " + w);
    if (!rt.white) all_warnings.push_back(m.name + ": residuals are not white (" + rt.brief() + ")");
    if (!rt.independent) {
      all_warnings.push_back(m.name + ": residuals correlate with the input (" + rt.brief() + ")");
    }
  }
  for (Plot* p : {&acf, &ccf}) {
    p->horizontal_lines = {bound, -bound};
    p->horizontal_lines_label = "99 % bound";
  }
  html.heading("Fit", 2, "fit");
  html.table({"model", "structure", "method", "simulation fit %",
              std::to_string(o.horizon) + "-step fit %", "residuals", "white", "independent",
              "violations (auto / cross)"},
             fit_rows, "fit-table");
  html.plot(sim, "Simulation: the model driven by the measured input only.");
  html.plot(kstep, std::to_string(o.horizon) +
                       "-step-ahead prediction: measured outputs up to t-k are used.");
  html.heading("Residual analysis", 2, "residuals");
  html.plot_row({acf, ccf});

  // Pole-zero map and Bode plot: identified models against the physical model.
  bool any_discrete = false;
  for (const auto& m : models) any_discrete = any_discrete || !m.ss.is_continuous();
  Plot pz{"pole-zero", any_discrete ? "Pole-zero map (z-plane)" : "Pole-zero map (s-plane)",
          "real", "imaginary"};
  pz.equal_axes = any_discrete;
  pz.unit_circle = any_discrete;
  pz.height_px = 460;
  const model::LinearModel physical_view =
      any_discrete ? model::c2d(physical, ts) : physical;
  add_roots(pz, physical_view.poles(), physical_name + " poles", 2, 0x444444);
  add_roots(pz, physical_view.zeros(), physical_name + " zeros", 6, 0x444444);
  for (std::size_t i = 0; i < models.size(); ++i) {
    PoleZero r = pole_zero(models[i]);
    if (any_discrete && models[i].ss.is_continuous()) {
      const model::LinearModel d = model::c2d(models[i].ss, ts);
      r = {d.poles(), d.zeros()};
    }
    add_roots(pz, r.poles, models[i].name + " poles", 2, color(i));
    add_roots(pz, r.zeros, models[i].name + " zeros", 6, color(i));
  }
  Plot mag{"bode-magnitude", "Bode magnitude", "frequency [rad/s]", "|G| [dB]"};
  Plot phase{"bode-phase", "Bode phase", "frequency [rad/s]", "phase [deg]"};
  mag.log_x = phase.log_x = true;
  const double w_max = std::numbers::pi / ts;
  const double w_min = std::min(1.0, w_max / 1e3);
  const int n_w = 400;
  auto bode = [&](const model::LinearModel& g, const std::string& name, std::uint32_t c,
                  bool dashed) {
    std::vector<double> w(n_w), db(n_w), ph(n_w);
    for (int k = 0; k < n_w; ++k) {
      w[k] = w_min * std::pow(w_max / w_min, k / (n_w - 1.0));
      // Just below Nyquist for discrete models, where the response is real and phase jumps.
      const double wk = g.is_continuous() ? w[k] : std::min(w[k], 0.999 * w_max);
      const std::complex<double> h = g.frequency_response(wk)(0, 0);
      db[k] = 20.0 * std::log10(std::abs(h));
      ph[k] = std::arg(h);
    }
    Series sm{name, w, db, SeriesStyle::kLine, 2, c, dashed};
    Series sp{name, w, unwrap_deg(ph), SeriesStyle::kLine, 2, c, dashed};
    mag.series.push_back(std::move(sm));
    phase.series.push_back(std::move(sp));
  };
  bode(physical, physical_name, 0x444444, true);
  for (std::size_t i = 0; i < models.size(); ++i) bode(models[i].ss, models[i].name, color(i), false);
  html.heading("Poles, zeros and frequency response", 2, "poles-zeros");
  html.plot(pz, any_discrete ? "x: poles, o: zeros. Continuous models (and the physical model) "
                               "are shown after ZOH discretization at the log's sample period."
                             : "x: poles, o: zeros.");
  html.plot_row({mag, phase});

  // Parameters.
  std::vector<std::vector<std::string>> prows;
  for (const auto& m : models) {
    for (Eigen::Index k = 0; k < m.parameters.size(); ++k) {
      const std::string pname =
          k < static_cast<Eigen::Index>(m.parameter_names.size()) ? m.parameter_names[k]
                                                                   : "p" + std::to_string(k + 1);
      const double sd = m.parameter_std.size() ? m.parameter_std(k) : std::nan("");
      const double rel = std::abs(m.parameters(k)) > 0 ? 100.0 * sd / std::abs(m.parameters(k))
                                                       : std::nan("");
      prows.push_back({m.name, pname, format_number(m.parameters(k), 7), format_number(sd, 3),
                       format_number(rel, 3)});
    }
  }
  html.heading("Parameters", 2, "parameters");
  if (prows.empty()) {
    html.paragraph("The model files record no parameter vector (state-space models).");
  } else {
    html.table({"model", "parameter", "value", "standard deviation", "std / |value| %"}, prows,
               "parameter-table");
  }
  html.heading("Warnings", 2, "warnings-heading");
  html.warnings(all_warnings, "warnings");
  html.provenance(o.provenance);
  return html.str();
}

}  // namespace flexid::cli::report
