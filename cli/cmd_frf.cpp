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
  std::string out;
  bool force = false;
  double prominence_db = 6.0;
  double min_coherence = 0.8;
};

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
  datasets::Dataset data = load_log(a.log, a.log_options);
  if (!a.range.empty()) {
    const auto [t0, t1] = parse_range(a.range, "--range");
    data = data.slice_time(t0, t1);
  }
  std::vector<std::string> outputs = a.outputs;
  if (outputs.empty()) outputs = {std::string(data.has(col::kTip) ? col::kTip : col::kJointAngle)};
  // Closed loop: a log with the joint reference was recorded under the PD joint loop (the torque
  // feeds back the noise), so by default the reference is the instrument.
  std::string reference = a.reference;
  if (reference.empty()) {
    reference = data.has(col::kJointReference) && a.input != col::kJointReference &&
                        data.column(col::kJointReference).maxCoeff() >
                            data.column(col::kJointReference).minCoeff()
                    ? std::string(col::kJointReference)
                    : "none";
  }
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
  const Eigen::VectorXd r = reference != "none" ? data.column(reference) : Eigen::VectorXd();
  ident::FrfEstimate e;
  try {
    e = ident::estimate_frf(data.column(a.input), y, data.sample_period_s(), o,
                            reference != "none" ? &r : nullptr);
  } catch (const std::invalid_argument& ex) {
    // The library names its options; say them as this command's flags.
    std::string m = ex.what();
    for (const auto& [from, to] :
         std::vector<std::pair<std::string, std::string>>{{"segment_length", "--segment"},
                                                          {"period_samples", "--period"},
                                                          {"skip_periods", "--skip-periods"},
                                                          {"overlap", "--overlap"},
                                                          {"window", "--window"}}) {
      const auto at = m.find(from);
      if (at != std::string::npos) m.replace(at, from.size(), to);
    }
    throw UsageError(a.log + ": frf: " + m);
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
  results() << "averaging    " << e.averages
            << (o.period_samples > 0 ? " periods of " : " segments of ") << e.segment_length
            << " samples";
  if (o.period_samples == 0) results() << ", " << e.window << " window, overlap " << e.overlap;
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
  cmd->add_option("--out", args->out, "CSV of the estimate (docs/identification.md)");
  cmd->add_flag("--force", args->force, "Overwrite an existing --out file");
  cmd->callback([args] { run_with_usage_errors([&] { run(*args); }); });
});

}  // namespace
}  // namespace flexid::cli
