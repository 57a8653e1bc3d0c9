#include "flexid/report/model_report.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <filesystem>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "flexid/control/designs.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/ident/frf.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/ident/uncertainty.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/lsim.hpp"

namespace flexid::report {
namespace {

std::vector<double> to_std(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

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
  if (m.sim.polynomial) {
    const model::TransferFunction g = ident::input_transfer_function(m.sim.poly);
    return {g.poles(), g.zeros()};
  }
  return {m.sim.ss.poles(), m.sim.ss.zeros()};
}

// The model's discrete simulation poles outside the unit circle: its simulation diverges.
std::string instability(const IdentifiedModel& m) {
  const Eigen::VectorXcd p = pole_zero(m).poles;
  double worst = 0.0;
  for (Eigen::Index i = 0; i < p.size(); ++i) worst = std::max(worst, std::abs(p(i)));
  if (worst <= 1.0 + 1e-9) return "";
  return "the model is unstable (a pole at |z| = " + format_number(worst, 6) +
         " > 1 at the log's sample period): its simulation diverges, so the simulation fit says "
         "nothing; judge it by the k-step prediction";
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

// The parameter covariance of a polynomial model that records one (ident/uncertainty.hpp);
// none for other kinds or when a deviation is missing or not determined: no band, no ellipses.
std::optional<Eigen::MatrixXd> covariance_of(const IdentifiedModel& m) {
  if (!m.sim.polynomial || m.model.kind != datasets::ModelKind::kPolynomial) return std::nullopt;
  try {
    Eigen::MatrixXd cov = ident::parameter_covariance(m.model.estimate, m.file);
    if (cov.rows() != m.sim.poly.parameter_count()) return std::nullopt;
    return cov;
  } catch (const std::invalid_argument&) {
    return std::nullopt;
  }
}

constexpr std::uint32_t kPalette[] = {0x0072b2, 0xd55e00, 0x009e73, 0xcc79a7,
                                      0xe69f00, 0x56b4e9, 0x000000};
std::uint32_t color(std::size_t i) { return kPalette[i % std::size(kPalette)]; }

}  // namespace

IdentifiedModel load_identified_model(const std::string& path) {
  IdentifiedModel m;
  m.file = path;
  m.model = datasets::load_model_file(path);
  m.name = m.model.name.empty() ? std::filesystem::path(path).stem().string() : m.model.name;
  m.method = m.model.method;
  m.structure = m.model.structure;
  m.parameter_names = m.model.estimate.names;
  m.parameters = m.model.estimate.values;
  m.parameter_std = m.model.estimate.standard_deviations;
  m.warnings = m.model.warnings;
  return m;
}

std::string build_model_report(const ModelReportOptions& o) {
  if (o.model_files.empty()) throw std::invalid_argument("report model: no model file given");
  if (o.horizon < 1) throw std::invalid_argument("report model: --horizon must be >= 1");
  std::vector<IdentifiedModel> models;
  for (const auto& f : o.model_files) models.push_back(load_identified_model(f));

  std::vector<std::string> log_warnings;
  datasets::Dataset data = datasets::read_any_log(o.log_file, o.log_import, &log_warnings);
  const double ts = data.sample_period_s();
  // Scored range: --range, else the first model's validation range when the log is the one it
  // was identified on (scoring the estimation data says little), else the whole log.
  std::string range_note = "the whole log";
  const datasets::ModelFile& first = models.front().model;
  const bool own_log = !first.logs.empty() && std::filesystem::exists(first.logs.front()) &&
                       std::filesystem::equivalent(first.logs.front(), o.log_file);
  std::optional<std::pair<double, double>> range = o.range;
  if (range) {
    range_note = "--range";
  } else if (own_log && first.validation_range_s) {
    range = first.validation_range_s;
    range_note = models.front().name + "'s validation range";
  } else if (own_log && first.estimation_range_s) {
    log_warnings.push_back(models.front().name + " was identified on " + o.log_file +
                           " without a validation range: the fit scores its estimation data");
  }
  if (range) {
    data = data.slice_time(range->first, range->second);
    range_note +=
        " (" + format_number(range->first, 4) + " to " + format_number(range->second, 4) + " s)";
  }
  for (auto& m : models) {
    const std::string model_output = ident::model_output_for_column(m.model, o.output_column);
    m.sim = ident::simulation_model(m.model, ts, model_output, m.file);
    m.input_column = o.input_column.empty() ? m.sim.input : o.input_column;
    m.output_column = o.output_column.empty() ? m.sim.output : o.output_column;
    for (const auto& c : {m.input_column, m.output_column}) {
      if (!data.has(c)) {
        throw std::invalid_argument(o.log_file + ": no column '" + c + "' (model " + m.file +
                                    " uses " + m.sim.input + " -> " + m.sim.output +
                                    "; choose log columns with --input / --output)");
      }
    }
  }
  const std::string in_col = models.front().input_column, out_col = models.front().output_column;
  const Eigen::VectorXd t = data.time();
  ident::ResidualTestOptions rto;
  rto.max_lag = o.max_lag;

  // The physical model compared in the pole-zero map and Bode plot: the first model's own
  // parameters when it is physical, else --params / --preset / the log's preset; with the same
  // input (a joint-loop model is compared with the physical joint loop under its PD gains).
  std::string preset = o.preset;
  if (preset.empty()) {
    const auto it = data.metadata.find("preset");
    preset = it != data.metadata.end() && !it->second.empty() ? it->second
                                                              : std::string(model::kDefaultPreset);
  }
  const bool own_params = first.kind == datasets::ModelKind::kPhysical;
  const model::PhysicalParams params = own_params ? first.params
                                       : o.params_file.empty()
                                           ? model::preset(preset)
                                           : datasets::load_params(o.params_file);
  std::string physical_name = own_params              ? "physical (" + models.front().name + ")"
                              : o.params_file.empty() ? "physical (" + preset + ")"
                                                      : "physical (" + o.params_file + ")";
  model::LinearModel physical;
  {
    const model::FlexibleLinkModel link(params, own_params ? first.elements : 1);
    if (first.has_joint_reference_input() && first.joint_loop) {
      const model::LinearModel plant =
          link.state_space({channel_for(out_col), model::OutputChannel::kHub});
      const model::JointPdGains& g = *first.joint_loop;
      physical = control::joint_closed_loop(plant, g).select({0}, {0});
      physical_name += ", joint loop kp " + format_number(g.kp_n_m_per_rad, 4) + ", kv " +
                       format_number(g.kv_n_m_s_per_rad, 4);
    } else {
      physical = link.state_space({channel_for(out_col)});
    }
  }

  HtmlReport html("flexid model report", o.rendering);
  html.paragraph("Log " + o.log_file + ": " + std::to_string(data.samples()) + " samples at " +
                 format_number(ts * 1e3, 4) + " ms scored (" + range_note + "); input " + in_col +
                 ", output " + out_col + ". Models: " + std::to_string(models.size()) +
                 ". Simulations start from the initial state that fits the data best (as "
                 "MATLAB's compare) unless --initial-condition zero.");

  // Fits and residuals.
  Plot sim{"fit-simulation", "Measured vs simulated output", "time [s]", out_col};
  Plot kstep{"fit-kstep", "Measured vs " + std::to_string(o.horizon) + "-step-ahead prediction",
             "time [s]", out_col};
  Plot acf{"residual-autocorrelation", "Residual autocorrelation (99 % bounds)", "lag", "r_ee(k)"};
  Plot ccf{"residual-cross-correlation", "Input-residual cross-correlation (99 % bounds)", "lag",
           "r_ue(k)"};
  std::vector<std::string> measured;
  for (const auto& m : models) {
    if (std::find(measured.begin(), measured.end(), m.output_column) != measured.end()) continue;
    measured.push_back(m.output_column);
    const Eigen::VectorXd y = data.column(m.output_column);
    for (Plot* p : {&sim, &kstep}) {
      p->series.push_back({"measured " + m.output_column, to_std(t), to_std(y), SeriesStyle::kLine,
                           2, measured.size() == 1 ? 0x999999u : 0xbbbbbbu});
    }
  }
  std::vector<std::vector<std::string>> fit_rows;
  std::vector<std::string> all_warnings = log_warnings;
  double bound = 0.0;
  for (std::size_t i = 0; i < models.size(); ++i) {
    const IdentifiedModel& m = models[i];
    for (const auto& w : m.warnings) all_warnings.push_back(m.name + ": " + w);
    const Eigen::VectorXd u = data.column(m.input_column), y = data.column(m.output_column);
    ident::ValidationOptions vo;
    vo.initial_condition = o.initial_condition;
    vo.horizon = o.horizon;
    vo.residual_options = rto;
    const ident::Validation v = m.sim.polynomial ? ident::validate(m.sim.poly, u, y, vo)
                                                 : ident::validate(m.sim.ss, u, y, vo);
    for (const auto& w : v.warnings) all_warnings.push_back(m.name + ": " + w);
    const std::string unstable = instability(m);
    if (!unstable.empty()) all_warnings.push_back(m.name + ": " + unstable);
    const Eigen::VectorXd& y_sim = v.simulated;
    const Eigen::VectorXd& y_k = v.predicted;
    const std::string residual_kind =
        m.sim.polynomial ? "one-step prediction errors" : "simulation errors (no noise model)";
    const ident::Fit sim_fit = v.simulation, k_fit = v.prediction;
    const ident::ResidualTest& rt = v.residuals;

    bound = rt.bound;
    const std::uint32_t c = color(i);
    char lbl[160];
    std::snprintf(lbl, sizeof lbl, "%s: %s fit %.1f %%", m.name.c_str(), sim_fit.label().c_str(),
                  sim_fit.percent);
    sim.series.push_back({lbl, to_std(t), to_std(y_sim), SeriesStyle::kLine, 2, c});
    std::snprintf(lbl, sizeof lbl, "%s: %d-step %s fit %.1f %%", m.name.c_str(), o.horizon,
                  m.sim.polynomial ? "prediction" : "(= simulation)", k_fit.percent);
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
    ident::add_model_warnings(m.sim.polynomial ? ident::input_transfer_function(m.sim.poly)
                                               : m.sim.ss.transfer_function(),
                              mw);
    for (const auto& w : mw) all_warnings.push_back(m.name + ": " + w);
    if (!rt.white)
      all_warnings.push_back(m.name + ": residuals are not white (" + rt.brief() + ")");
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

  // Pole-zero map and Bode plot: identified models against the physical model. Every model is
  // shown as simulated (discrete at the log's sample period); in the s-plane its roots are
  // mapped by s = ln(z) / T (exact for the poles of a sampled continuous system) and the physical
  // model is shown as it is. Polynomial models with a recorded covariance get +-1 sigma
  // confidence ellipses around their poles and zeros (ident/uncertainty.hpp, first order, as
  // MATLAB's showConfidence).
  const bool s_plane = o.pz_plane != "z";
  if (o.pz_plane != "s" && o.pz_plane != "z") {
    throw std::invalid_argument("report model: --pz-plane must be s or z, got '" + o.pz_plane +
                                "'");
  }
  Plot pz{"pole-zero", s_plane ? "Pole-zero map (s-plane)" : "Pole-zero map (z-plane)",
          s_plane ? "real [rad/s]" : "real", s_plane ? "imaginary [rad/s]" : "imaginary"};
  // Equal axes for the z-plane (the unit circle round); not in the s-plane, where the modes'
  // imaginary parts are several times the real parts and an equal-aspect frame is a thin strip.
  pz.equal_axes = !s_plane;
  pz.unit_circle = !s_plane;
  pz.xy_plane = true;
  pz.height_px = 460;
  const auto to_plane = [&](std::complex<double> z) { return s_plane ? std::log(z) / ts : z; };
  const auto view = [&](const Eigen::VectorXcd& roots) {
    Eigen::VectorXcd v(roots.size());
    for (Eigen::Index k = 0; k < roots.size(); ++k) v(k) = to_plane(roots(k));
    return v;
  };
  const model::LinearModel physical_z = model::c2d(physical, ts);
  std::vector<std::pair<std::string, PoleZero>> shown;
  shown.push_back({physical_name, s_plane ? PoleZero{physical.poles(), physical.zeros()}
                                          : PoleZero{physical_z.poles(), physical_z.zeros()}});
  for (const auto& m : models) {
    const PoleZero r = pole_zero(m);
    shown.push_back({m.name, {view(r.poles), view(r.zeros)}});
  }
  // In the s-plane a 1 kHz model's sampling zeros sit near |s| = pi / T, far beyond the modes:
  // the view ends at 3 times the largest pole modulus (and Nyquist), and says what it leaves.
  double radius = std::numeric_limits<double>::infinity();
  if (s_plane) {
    double largest = 0.0;
    for (const auto& [name, r] : shown) {
      for (const auto& p : r.poles) {
        if (std::isfinite(std::abs(p))) largest = std::max(largest, std::abs(p));
      }
    }
    radius = std::min(std::numbers::pi / ts, 3.0 * std::max(largest, 1.0));
  }
  int beyond = 0;
  const auto clip = [&](const Eigen::VectorXcd& r) {
    std::vector<std::complex<double>> kept;
    for (const auto& z : r) {
      if (std::abs(z) <= radius) {
        kept.push_back(z);
      } else if (std::isfinite(std::abs(z))) {
        ++beyond;
      }
    }
    return Eigen::Map<const Eigen::VectorXcd>(kept.data(), static_cast<Eigen::Index>(kept.size()))
        .eval();
  };
  for (std::size_t i = 0; i < shown.size(); ++i) {
    const std::uint32_t c = i == 0 ? 0x444444u : color(i - 1);
    add_roots(pz, clip(shown[i].second.poles), shown[i].first + " poles", 2, c);
    add_roots(pz, clip(shown[i].second.zeros), shown[i].first + " zeros", 6, c);
  }
  int with_ellipses = 0;
  for (std::size_t i = 0; i < models.size(); ++i) {
    const IdentifiedModel& m = models[i];
    const std::optional<Eigen::MatrixXd> cov = covariance_of(m);
    if (!cov) continue;
    ident::PoleZeroConfidence pzc = ident::pole_zero_confidence(m.sim.poly, *cov);
    if (s_plane) pzc = ident::to_s_plane(pzc, ident::SPlaneMap::kZoh);
    Series e{m.name + " +-1 sigma", {}, {}, SeriesStyle::kLine, 1, color(i), false};
    for (const auto* roots : {&pzc.poles, &pzc.zeros}) {
      for (const auto& r : *roots) {
        if (!(std::abs(r.value) <= radius)) continue;
        const auto pts = ident::confidence_ellipse(r, 1.0);
        if (pts.empty()) continue;
        for (const auto& q : pts) {
          e.x.push_back(q.real());
          e.y.push_back(q.imag());
        }
        e.x.push_back(std::numeric_limits<double>::quiet_NaN());  // a gap between ellipses
        e.y.push_back(std::numeric_limits<double>::quiet_NaN());
      }
    }
    if (!e.x.empty()) {
      pz.series.push_back(std::move(e));
      ++with_ellipses;
    }
  }
  std::string pz_note =
      s_plane ? "x: poles, o: zeros, in the s-plane: the models' discrete roots at the log's "
                "sample period mapped by s = ln(z) / T, the physical model's continuous roots as "
                "they are."
              : "x: poles, o: zeros. Continuous models (and the physical model) are shown after "
                "ZOH discretization at the log's sample period.";
  if (with_ellipses > 0) {
    pz_note +=
        " Closed curves: +-1 sigma confidence ellipses of the roots from the parameter "
        "covariance (first order).";
  }
  if (beyond > 0) {
    pz_note += " " + std::to_string(beyond) + " root(s) beyond |s| = " + format_number(radius, 4) +
               " rad/s (3 times the largest pole modulus) are not drawn; --pz-plane z shows all.";
  }
  Plot mag{"bode-magnitude", "Bode magnitude", "frequency [rad/s]", "|G| [dB]"};
  Plot phase{"bode-phase", "Bode phase", "frequency [rad/s]", "phase [deg]"};
  mag.log_x = phase.log_x = true;
  const double w_max = std::numbers::pi / ts;
  const double w_min = std::min(1.0, w_max / 1e3);
  // One grid for every Bode line and band: log-spaced to Nyquist; discrete models are evaluated
  // just below it (w_discrete), where the response is real and the phase jumps.
  const int n_w = 400;
  std::vector<double> w(n_w), w_discrete(n_w);
  for (int k = 0; k < n_w; ++k) {
    w[k] = w_min * std::pow(w_max / w_min, k / (n_w - 1.0));
    w_discrete[k] = std::min(w[k], 0.999 * w_max);
  }
  auto bode = [&](const model::LinearModel& g, const std::string& name, std::uint32_t c,
                  bool dashed) {
    std::vector<double> db(n_w), ph(n_w);
    for (int k = 0; k < n_w; ++k) {
      const double wk = g.is_continuous() ? w[k] : w_discrete[k];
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
  for (std::size_t i = 0; i < models.size(); ++i) {
    const model::LinearModel g =
        models[i].sim.polynomial ? ident::to_linear_model(models[i].sim.poly) : models[i].sim.ss;
    bode(g, models[i].name, color(i), false);
  }
  // The models' +-1 sigma band from their parameter covariance (first order; polynomial models
  // that record one).
  int with_band = 0;
  for (std::size_t i = 0; i < models.size(); ++i) {
    const IdentifiedModel& m = models[i];
    const std::optional<Eigen::MatrixXd> cov = covariance_of(m);
    if (!cov) continue;
    const Eigen::VectorXd f =
        Eigen::Map<const Eigen::VectorXd>(w_discrete.data(), n_w) / (2.0 * std::numbers::pi);
    const ident::ResponseBand band = ident::response_band(m.sim.poly, *cov, f);
    std::vector<double> ph(n_w);
    for (int k = 0; k < n_w; ++k) ph[k] = std::arg(band.response(k));
    const std::vector<double> ph_deg = unwrap_deg(ph);
    Series mhi{m.name + " +-1 sigma", {}, {}, SeriesStyle::kLine, 1, color(i), true};
    Series mlo{"", {}, {}, SeriesStyle::kLine, 1, color(i), true};
    Series phi = mhi, plo = mlo;
    for (int k = 0; k < n_w; ++k) {
      const double sd = band.magnitude_db_std(k), sp = band.phase_deg_std(k);
      for (Series* sr : {&mhi, &mlo, &phi, &plo}) sr->x.push_back(w[k]);
      mhi.y.push_back(band.magnitude_db(k) + sd);
      mlo.y.push_back(band.magnitude_db(k) - sd);
      phi.y.push_back(ph_deg[k] + sp);
      plo.y.push_back(ph_deg[k] - sp);
    }
    mag.series.push_back(std::move(mhi));
    mag.series.push_back(std::move(mlo));
    phase.series.push_back(std::move(phi));
    phase.series.push_back(std::move(plo));
    ++with_band;
  }
  // The log's own frequency response (ident::estimate_frf, local rational: the whole record,
  // leakage estimated; on a closed-loop log the joint reference is the instrument) with its
  // +-1 sigma band, where the coherence is at least 0.5.
  std::string measured_note;
  try {
    const std::string instrument = datasets::closed_loop_instrument(data, in_col);
    const Eigen::VectorXd r = instrument != "none" ? data.column(instrument) : Eigen::VectorXd();
    ident::FrfOptions fo;
    fo.method = ident::FrfMethod::kLocalRational;
    const ident::FrfEstimate e = ident::estimate_frf(data.column(in_col), data.column(out_col), ts,
                                                     fo, instrument != "none" ? &r : nullptr);
    Series m_db{"measured (" + e.method + ")", {}, {}, SeriesStyle::kLine, 1, 0x111111, false};
    Series hi{"measured +-1 sigma", {}, {}, SeriesStyle::kLine, 1, 0x999999, true};
    Series lo{"", {}, {}, SeriesStyle::kLine, 1, 0x999999, true};
    Series m_ph{"measured", {}, {}, SeriesStyle::kLine, 1, 0x111111, false};
    std::vector<double> phase_rad;
    for (Eigen::Index k = 0; k < e.frequency_hz.size(); ++k) {
      const double w = 2.0 * std::numbers::pi * e.frequency_hz(k);
      if (w < w_min || w > w_max) continue;
      const std::complex<double> g = e.response(k, 0);
      const bool shown = e.coherence(k, 0) >= 0.5 && std::abs(g) > 0.0;
      const double nan = std::numeric_limits<double>::quiet_NaN();
      const double sd = e.std_dev(k, 0);
      m_db.x.push_back(w);
      m_db.y.push_back(shown ? 20.0 * std::log10(std::abs(g)) : nan);
      hi.x.push_back(w);
      hi.y.push_back(shown ? 20.0 * std::log10(std::abs(g) + sd) : nan);
      lo.x.push_back(w);
      lo.y.push_back(shown && sd < std::abs(g) ? 20.0 * std::log10(std::abs(g) - sd) : nan);
      m_ph.x.push_back(w);
      phase_rad.push_back(std::arg(g));
    }
    m_ph.y = unwrap_deg(phase_rad);
    for (std::size_t k = 0; k < m_ph.y.size(); ++k) {
      if (!std::isfinite(m_db.y[k])) m_ph.y[k] = std::numeric_limits<double>::quiet_NaN();
    }
    if (!m_db.x.empty()) {
      mag.series.insert(mag.series.begin(), {std::move(m_db), std::move(hi), std::move(lo)});
      phase.series.insert(phase.series.begin(), std::move(m_ph));
      measured_note = " Black: the log's measured frequency response (" + e.method +
                      (instrument != "none" ? ", " + instrument + " as instrument" : "") +
                      ") with its +-1 sigma band (grey, dashed), where the coherence is 0.5 or "
                      "more.";
    }
  } catch (const std::invalid_argument& ex) {
    all_warnings.push_back("measured frequency response not shown: " + std::string(ex.what()));
  }
  html.heading("Poles, zeros and frequency response", 2, "poles-zeros");
  html.plot(pz, pz_note);
  html.plot_row({mag, phase});
  if (with_band > 0) {
    measured_note +=
        " Thin dashed lines in a model's colour: its +-1 sigma band from the "
        "parameter covariance (first order).";
  }
  if (!measured_note.empty()) html.paragraph(measured_note.substr(1));

  // Parameters.
  std::vector<std::vector<std::string>> prows;
  for (const auto& m : models) {
    for (Eigen::Index k = 0; k < m.parameters.size(); ++k) {
      const std::string pname = k < static_cast<Eigen::Index>(m.parameter_names.size())
                                    ? m.parameter_names[k]
                                    : "p" + std::to_string(k + 1);
      const double sd =
          m.parameter_std.size() == m.parameters.size() ? m.parameter_std(k) : std::nan("");
      const double rel =
          std::abs(m.parameters(k)) > 0 ? 100.0 * sd / std::abs(m.parameters(k)) : std::nan("");
      prows.push_back({m.name, pname, format_number(m.parameters(k), 7), format_number(sd, 3),
                       format_number(rel, 3)});
    }
  }
  html.heading("Parameters", 2, "parameters");
  if (prows.empty()) {
    html.paragraph("The model files record no estimated parameters.");
  } else {
    html.table({"model", "parameter", "value", "standard deviation", "std / |value| %"}, prows,
               "parameter-table");
  }
  html.heading("Warnings", 2, "warnings-heading");
  html.warnings(all_warnings, "warnings");
  html.provenance(o.provenance);
  return html.str();
}

}  // namespace flexid::report
