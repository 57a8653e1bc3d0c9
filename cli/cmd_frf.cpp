// flexid frf LOG: the nonparametric frequency response of a log (Welch H1/H2, a multisine's
// periods, or the reference as instrument on closed-loop data), its coherence and standard
// deviation as CSV, and the resonances read off it (docs/identification.md, "Frequency
// response").
#include <cmath>
#include <iomanip>
#include <memory>
#include <sstream>

#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/dataset.hpp"
#include "flexid/ident/frf.hpp"
#include "flexid/ident/modal.hpp"
#include "log_options.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {
namespace {

namespace col = datasets::columns;

struct FrfArgs {
  std::string log;
  std::string input = std::string(col::kTorque);
  std::vector<std::string> outputs;
  std::string reference;  // "" (automatic), "none" or a column
  LogOptions log_options;
  std::string range;
  ident::FrfOptions frf;
  std::string estimator = "h1";
  std::string method = "welch";
  std::string out;
  bool force = false;
  double prominence_db = 6.0;
  double min_coherence = 0.8;
  // Modal parameters (ident/modal.hpp): off unless --modes.
  std::string modes;       // "", "auto" or a count
  std::string modal_data;  // "" (automatic), record or frf
  std::string band;        // F0:F1 [Hz]
  ident::ModalOptions modal;
  std::string modes_out, stabilization_out;
};

// Modes CSV: one row per mode; per output the residue and the mode shape (docs/identification.md).
std::string modes_csv(const ident::ModalFit& fit, const std::vector<std::string>& outputs) {
  std::ostringstream os;
  os.precision(10);
  os << "mode,frequency_hz,damping_ratio,frequency_spread_hz,damping_spread,stable_orders,"
        "order_used,complexity";
  for (const auto& o : outputs)
    os << "," << o << "_residue_re," << o << "_residue_im," << o << "_shape";
  os << "\n";
  for (std::size_t k = 0; k < fit.modes.size(); ++k) {
    const auto& m = fit.modes[k];
    os << k + 1 << "," << m.frequency_hz << "," << m.damping_ratio << "," << m.frequency_spread_hz
       << "," << m.damping_spread << "," << m.stable_orders << "," << m.order_used << ","
       << m.complexity;
    for (Eigen::Index j = 0; j < m.residues.size(); ++j) {
      os << "," << m.residues(j).real() << "," << m.residues(j).imag() << "," << m.shape(j);
    }
    os << "\n";
  }
  return os.str();
}

// Stabilization diagram CSV: every in-band pole of every order.
std::string stabilization_csv(const ident::ModalFit& fit) {
  std::ostringstream os;
  os.precision(10);
  os << "order,frequency_hz,damping_ratio,stable_frequency,stable\n";
  for (const auto& p : fit.diagram) {
    os << p.order << "," << p.frequency_hz << "," << p.damping_ratio << ","
       << (p.stable_frequency ? 1 : 0) << "," << (p.stable ? 1 : 0) << "\n";
  }
  return os.str();
}

// --modes: the modal fit on the record's DFT (open loop, not periodic: the full resolution, no
// window) or on the FRF (closed loop with the reference as instrument, or a multisine), and its
// report, JSON and files.
nlohmann::json run_modes(const FrfArgs& a, const datasets::Dataset& data,
                         const std::vector<std::string>& outputs, const Eigen::MatrixXd& y,
                         const ident::FrfEstimate& e, bool closed_loop) {
  ident::ModalOptions mo = a.modal;
  if (a.modes != "auto") {
    try {
      std::size_t used = 0;
      mo.modes = std::stoi(a.modes, &used);
      if (used != a.modes.size() || mo.modes < 1) throw std::invalid_argument("");
    } catch (const std::exception&) {
      throw UsageError("--modes " + a.modes + ": expected auto or a count >= 1");
    }
  }
  std::string source = a.modal_data;
  if (source.empty()) source = closed_loop || a.frf.period_samples > 0 ? "frf" : "record";
  if (source == "record" && closed_loop) {
    warn("frf",
         "--modal-data record on closed-loop data: the record's equation error is biased "
         "by the noise the loop feeds back (frf uses the reference as instrument)");
  }
  const double ts = data.sample_period_s();
  double f0 = 0.0, f1 = 0.0;
  if (!a.band.empty()) std::tie(f0, f1) = parse_band(a.band, "--band");
  ident::FrequencyData fd;
  try {
    if (source == "record") {
      fd = ident::record_spectra(data.column(a.input), y, ts, f0, f1);
    } else {
      fd = ident::frequency_data(e, ts, 0.0, f0, f1);
    }
    fd.output_names = outputs;
  } catch (const std::invalid_argument& ex) {
    throw UsageError(a.log + ": frf --modes: " + std::string(ex.what()));
  }
  ident::ModalFit fit;
  try {
    fit = ident::fit_modes(fd, mo);
  } catch (const std::invalid_argument& ex) {
    throw UsageError(
        a.log + ": frf --modes: " +
        with_flag_names(ex.what(), {{"max_order", "--max-order"}, {"min_order", "--max-order"}}));
  }
  results() << "modes        LSCF on the "
            << (source == "record" ? "record's DFT (with its transient)" : "FRF") << ", orders "
            << mo.min_order << " to " << mo.max_order << ", " << mo.sk_iterations
            << " Sanathanan-Koerner reweightings; " << fit.modes.size()
            << " mode(s) stable in frequency (" << 100 * mo.frequency_tolerance
            << " %) and damping (" << 100 * mo.damping_tolerance << " %)\n";
  nlohmann::json mj = nlohmann::json::array();
  for (std::size_t k = 0; k < fit.modes.size(); ++k) {
    const auto& m = fit.modes[k];
    results() << "  " << k + 1 << "  " << std::setw(9) << std::setprecision(6) << m.frequency_hz
              << " Hz  damping " << std::setprecision(4) << m.damping_ratio << "  (+- "
              << std::setprecision(2) << m.frequency_spread_hz << " Hz, " << m.damping_spread
              << "; stable at " << m.stable_orders << " orders)  shape";
    nlohmann::json shape = nlohmann::json::object(), res = nlohmann::json::object();
    for (std::size_t j = 0; j < outputs.size(); ++j) {
      const auto jj = static_cast<Eigen::Index>(j);
      results() << " " << outputs[j] << " " << std::setprecision(3) << m.shape(jj);
      shape[outputs[j]] = m.shape(jj);
      res[outputs[j]] = {m.residues(jj).real(), m.residues(jj).imag()};
    }
    results() << "\n";
    mj.push_back({{"frequency_hz", m.frequency_hz},
                  {"damping_ratio", m.damping_ratio},
                  {"frequency_spread_hz", m.frequency_spread_hz},
                  {"damping_spread", m.damping_spread},
                  {"stable_orders", m.stable_orders},
                  {"order_used", m.order_used},
                  {"complexity", m.complexity},
                  {"shape", shape},
                  {"residue", res}});
  }
  for (const auto& w : fit.warnings) warn("frf", w);
  if (!a.modes_out.empty()) {
    write_output_file(a.modes_out, modes_csv(fit, outputs), a.force);
    record_written(a.modes_out);
    results() << "wrote        " << a.modes_out << "\n";
  }
  if (!a.stabilization_out.empty()) {
    write_output_file(a.stabilization_out, stabilization_csv(fit), a.force);
    record_written(a.stabilization_out);
    results() << "wrote        " << a.stabilization_out << "\n";
  }
  return {{"data", source}, {"orders", fit.orders}, {"modes", mj}};
}

std::string db(double x) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << 20.0 * std::log10(std::max(x, 1e-300));
  return s.str();
}

// The CSV: one row per bin; per output, the complex response, magnitude [dB], phase [deg],
// coherence and the standard deviation of the magnitude (docs/identification.md).
std::string frf_csv(const ident::FrfEstimate& e, const std::vector<std::string>& outputs) {
  std::ostringstream os;
  os.precision(10);
  os << "frequency_hz";
  for (const auto& o : outputs) {
    os << "," << o << "_re," << o << "_im," << o << "_mag_db," << o << "_phase_deg," << o
       << "_coherence," << o << "_std";
  }
  os << "\n";
  for (Eigen::Index i = 0; i < e.frequency_hz.size(); ++i) {
    os << e.frequency_hz(i);
    for (Eigen::Index j = 0; j < e.response.cols(); ++j) {
      const std::complex<double> g = e.response(i, j);
      os << "," << g.real() << "," << g.imag() << ","
         << 20.0 * std::log10(std::max(std::abs(g), 1e-300)) << ","
         << std::arg(g) * 180.0 / 3.14159265358979323846 << "," << e.coherence(i, j) << ","
         << e.std_dev(i, j);
    }
    os << "\n";
  }
  return os.str();
}

void run(const FrfArgs& a) {
  if (a.modes.empty() && (!a.modes_out.empty() || !a.stabilization_out.empty() || !a.band.empty() ||
                          !a.modal_data.empty())) {
    throw UsageError(
        "--band, --modal-data, --modes-out and --stabilization-out apply to the "
        "modal fit: add --modes auto or --modes N");
  }
  datasets::Dataset data = load_log(a.log, a.log_options);
  if (!a.range.empty()) {
    const auto [t0, t1] = parse_range(a.range, "--range");
    data = data.slice_time(t0, t1);
  }
  std::vector<std::string> outputs = a.outputs;
  if (outputs.empty()) outputs = {datasets::default_output_column(data)};
  // Closed loop: a log with the joint reference was recorded under the PD joint loop (the torque
  // feeds back the noise), so by default the reference is the instrument.
  std::string reference = a.reference;
  if (reference.empty()) reference = datasets::closed_loop_instrument(data, a.input);
  std::vector<std::string> needed = {a.input};
  needed.insert(needed.end(), outputs.begin(), outputs.end());
  if (reference != "none") needed.push_back(reference);
  for (const auto& c : needed) {
    if (!data.has(c)) {
      std::string known;
      for (const auto& n : data.names()) known += (known.empty() ? "" : ", ") + n;
      throw UsageError(a.log + ": no column '" + c + "' (log columns: " + known +
                       "; choose with --input, --output, --reference)");
    }
  }
  Eigen::MatrixXd y(data.samples(), static_cast<Eigen::Index>(outputs.size()));
  for (std::size_t j = 0; j < outputs.size(); ++j) {
    y.col(static_cast<Eigen::Index>(j)) = data.column(outputs[j]);
  }
  ident::FrfOptions o = a.frf;
  o.estimator = a.estimator == "h2" ? ident::FrfEstimator::kH2 : ident::FrfEstimator::kH1;
  o.method = frf_method(a.method);
  const Eigen::VectorXd r = reference != "none" ? data.column(reference) : Eigen::VectorXd();
  ident::FrfEstimate e;
  try {
    e = ident::estimate_frf(data.column(a.input), y, data.sample_period_s(), o,
                            reference != "none" ? &r : nullptr);
  } catch (const std::invalid_argument& ex) {
    // The library names its options; say them as this command's flags.
    throw UsageError(a.log + ": frf: " +
                     with_flag_names(ex.what(), {{"segment_length", "--segment"},
                                                 {"period_samples", "--period"},
                                                 {"skip_periods", "--skip-periods"},
                                                 {"overlap", "--overlap"},
                                                 {"window", "--window"},
                                                 {"lpm_degree", "--lpm-degree"},
                                                 {"lpm_half_width", "--lpm-degree"}}));
  }
  results() << "frf          " << a.log << " (" << data.samples() << " samples, "
            << 1.0 / data.sample_period_s() << " Hz): " << a.input << " -> ";
  for (std::size_t j = 0; j < outputs.size(); ++j) results() << (j ? ", " : "") << outputs[j];
  results() << "\n";
  results() << "method       " << e.method;
  if (reference != "none") {
    results() << " with " << reference << " (closed-loop data: S_uy/S_uu would be biased by the "
              << "noise the loop feeds back; --reference none for it)";
  }
  results() << "\n";
  if (o.method != ident::FrfMethod::kWelch && o.period_samples == 0) {
    results() << "record       " << e.segment_length << " samples, no window, the transient "
              << "estimated at each bin";
  } else {
    results() << "averaging    " << e.averages
              << (o.period_samples > 0 ? " periods of " : " segments of ") << e.segment_length
              << " samples";
    if (o.period_samples == 0) results() << ", " << e.window << " window, overlap " << e.overlap;
  }
  results() << "; " << e.frequency_hz.size() << " bins, "
            << (e.frequency_hz.size() ? e.frequency_hz(0) : 0.0) << " to "
            << (e.frequency_hz.size() ? e.frequency_hz(e.frequency_hz.size() - 1) : 0.0) << " Hz\n";
  nlohmann::json out_json = nlohmann::json::array();
  for (std::size_t j = 0; j < outputs.size(); ++j) {
    const auto peaks =
        ident::pick_frf_peaks(e, static_cast<int>(j), a.prominence_db, a.min_coherence);
    results() << outputs[j] << ": " << peaks.size() << " resonance(s)";
    if (o.period_samples > 0) {
      results() << "; off the excited lines: odd "
                << e.unexcited_odd_rms(static_cast<Eigen::Index>(j)) << ", even "
                << e.unexcited_even_rms(static_cast<Eigen::Index>(j)) << ", noise "
                << e.noise_rms(static_cast<Eigen::Index>(j)) << " (RMS amplitude)";
    }
    results() << "\n";
    nlohmann::json pj = nlohmann::json::array();
    for (const auto& p : peaks) {
      std::ostringstream damping;
      damping << std::setprecision(3) << p.damping_ratio;
      results() << "  " << std::setw(9) << std::setprecision(4) << p.frequency_hz << " Hz  "
                << std::setw(7) << db(p.magnitude) << " dB  damping "
                << (!std::isfinite(p.damping_ratio) ? std::string("n/a")
                    : p.damping_resolved
                        ? damping.str()
                        : "<= " + damping.str() + " (band under 5 bins: longer --segment)")
                << "  coherence " << std::setprecision(3) << p.coherence << "\n";
      pj.push_back({{"frequency_hz", p.frequency_hz},
                    {"magnitude_db", 20.0 * std::log10(std::max(p.magnitude, 1e-300))},
                    {"damping_ratio", to_json(p.damping_ratio)},
                    {"damping_resolved", p.damping_resolved},
                    {"coherence", p.coherence}});
    }
    nlohmann::json oj = {{"output", outputs[j]}, {"peaks", pj}};
    if (o.period_samples > 0) {
      oj["unexcited_odd_rms"] = e.unexcited_odd_rms(static_cast<Eigen::Index>(j));
      oj["unexcited_even_rms"] = e.unexcited_even_rms(static_cast<Eigen::Index>(j));
      oj["noise_rms"] = e.noise_rms(static_cast<Eigen::Index>(j));
    }
    out_json.push_back(oj);
  }
  for (const auto& w : e.warnings) {
    warn("frf", w);
  }
  summary() = {{"log", a.log},
               {"input", a.input},
               {"reference", reference == "none" ? nlohmann::json() : nlohmann::json(reference)},
               {"method", e.method},
               {"averages", e.averages},
               {"segment_length", e.segment_length},
               {"bins", e.frequency_hz.size()},
               {"outputs", out_json}};
  if (!a.modes.empty()) {
    summary()["modal"] = run_modes(a, data, outputs, y, e, reference != "none");
  }
  if (!a.out.empty()) {
    write_output_file(a.out, frf_csv(e, outputs), a.force);
    record_written(a.out);
    summary()["out"] = a.out;
    results() << "wrote        " << a.out << "\n";
  }
}

const bool registered = register_command("frf", [](CLI::App& app) {
  auto args = std::make_shared<FrfArgs>();
  CLI::App* cmd = app.add_subcommand(
      "frf", "Frequency response of a log: Welch H1/H2, multisine periods or closed loop");
  cmd->add_option("log", args->log, "flexid log or plain numeric file")->required();
  cmd->add_option("--input", args->input, "Input column")->capture_default_str();
  cmd->add_option("--output", args->outputs,
                  "Output column(s), comma separated (default tip_m when the log has it, else "
                  "joint_angle_rad)")
      ->delimiter(',');
  cmd->add_option("--reference", args->reference,
                  "Instrument for closed-loop data (S_ry/S_ru), or none (default: joint_ref_rad "
                  "when the log has a varying one, else none)");
  add_log_options(cmd, args->log_options);
  cmd->add_option("--range", args->range, "Only the samples in T0:T1 [s]");
  cmd->add_option("--segment", args->frf.segment_length,
                  "Samples per Welch segment (default: 8 segments with 50 % overlap)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--overlap", args->frf.overlap, "Segment overlap fraction in [0, 1)")
      ->capture_default_str();
  cmd->add_option("--window", args->frf.window, "hann, hamming or rectangular")
      ->capture_default_str()
      ->check(CLI::IsMember({"hann", "hamming", "rectangular"}));
  cmd->add_option("--method", args->method,
                  "welch (averaged segments), lpm (local polynomial) or lrm (local rational: the "
                  "whole record's resolution, leakage estimated; lrm for lightly damped modes)")
      ->capture_default_str()
      ->check(CLI::IsMember({"welch", "lpm", "lrm"}));
  cmd->add_option("--lpm-degree", args->frf.lpm_degree, "lpm, lrm: degree of the local polynomials")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--estimator", args->estimator, "h1 (S_uy/S_uu) or h2 (S_yy/S_yu)")
      ->capture_default_str()
      ->check(CLI::IsMember({"h1", "h2"}));
  cmd->add_option("--period", args->frf.period_samples,
                  "Periodic input (multisine) of this many samples: average whole periods, no "
                  "window, no leakage")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--skip-periods", args->frf.skip_periods,
                  "With --period: periods left out at the start (the transient)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--prominence", args->prominence_db,
                  "Resonances: peaks at least this many dB above their surroundings")
      ->capture_default_str();
  cmd->add_option("--min-coherence", args->min_coherence,
                  "Resonances: only where the coherence is at least this")
      ->capture_default_str();
  cmd->add_option("--modes", args->modes,
                  "Modal parameters (LSCF, stabilization diagram): auto (every stable mode) or "
                  "the count of the most persistent modes");
  cmd->add_option("--max-order", args->modal.max_order,
                  "--modes: highest LSCF order (orders 2, 4, .. are fitted)")
      ->capture_default_str()
      ->check(CLI::Range(2, 400));
  cmd->add_option("--band", args->band, "--modes: frequency band F0:F1 [Hz] the fit uses");
  cmd->add_option("--modal-data", args->modal_data,
                  "--modes: record (the whole record's DFT: full resolution, open loop) or frf "
                  "(default: frf for closed-loop or periodic data, else record)")
      ->check(CLI::IsMember({"record", "frf"}));
  cmd->add_option("--modes-out", args->modes_out, "--modes: CSV of the modes");
  cmd->add_option("--stabilization-out", args->stabilization_out,
                  "--modes: CSV of the stabilization diagram (every pole of every order)");
  cmd->add_option("--out", args->out, "CSV of the estimate (docs/identification.md)");
  cmd->add_flag("--force", args->force, "Overwrite an existing --out file");
  cmd->callback([args] { run_with_usage_errors([&] { run(*args); }); });
});

}  // namespace
}  // namespace flexid::cli
