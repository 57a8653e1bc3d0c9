// flexid identify closed-loop LOG: the indirect and direct estimates of the open-loop plant from
// a log recorded under the joint PD loop, their modes compared (ident/closed_loop.hpp), the
// indirect plant written as a torque-input model file.
#include "cmd_identify_closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <sstream>

#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/closed_loop.hpp"
#include "interrupt.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {
namespace {

std::vector<std::string> split_list(const std::string& text, const std::string& option) {
  std::vector<std::string> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) throw UsageError(option + ": empty column name in '" + text + "'");
    if (std::find(v.begin(), v.end(), item) != v.end()) {
      throw UsageError(option + ": '" + item + "' is given twice (in '" + text + "')");
    }
    v.push_back(item);
  }
  if (v.empty()) throw UsageError(option + ": expected COL,COL,..., got '" + text + "'");
  return v;
}

std::string columns_text(const datasets::Dataset& data) {
  std::string known;
  for (const auto& n : data.names()) known += (known.empty() ? "" : ", ") + n;
  return known;
}

std::string cell(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// The loop's gains: --kp/--kv/--velocity-filter-hz when given (kp and kv together), else the
// log's recorded ones; neither is bad input.
model::JointPdGains loop_gains(const ClosedLoopArgs& a, const datasets::Dataset& data,
                               const std::string& log, std::string& source) {
  const bool kp = !std::isnan(a.kp), kv = !std::isnan(a.kv), f = !std::isnan(a.velocity_filter_hz);
  std::optional<model::JointPdGains> recorded;
  try {
    recorded = datasets::recorded_joint_loop(data.metadata);
  } catch (const std::invalid_argument& e) {
    if (!(kp && kv)) throw UsageError(log + ": " + e.what());
  }
  if (kp != kv) {
    throw UsageError(std::string(kp ? "--kp" : "--kv") + " without " + (kp ? "--kv" : "--kp") +
                     ": give both gains of the joint loop (or neither, to use the log's)");
  }
  if (kp) {
    source = "options";
    model::JointPdGains g{a.kp, a.kv, f ? a.velocity_filter_hz : 0.0};
    if (!f && recorded) g.velocity_filter_hz = recorded->velocity_filter_hz;
    return g;
  }
  if (!recorded) {
    throw UsageError(log +
                     ": no joint-PD gains recorded (controller.gains.kp, .kv in the sidecar): "
                     "give --kp, --kv and --velocity-filter-hz");
  }
  source = "log";
  if (f) recorded->velocity_filter_hz = a.velocity_filter_hz;
  return *recorded;
}

nlohmann::json modes_json(const std::vector<ident::ModeComparison>& modes) {
  nlohmann::json arr = nlohmann::json::array();
  for (const auto& m : modes) {
    arr.push_back({{"indirect_hz", to_json(m.indirect_hz)},
                   {"indirect_damping", to_json(m.indirect_damping)},
                   {"direct_hz", to_json(m.direct_hz)},
                   {"direct_damping", to_json(m.direct_damping)},
                   {"frequency_disagreement_percent", to_json(m.frequency_disagreement_percent)},
                   {"damping_disagreement_percent", to_json(m.damping_disagreement_percent)},
                   {"matched", m.matched},
                   {"coherence", to_json(m.coherence)},
                   {"excited", m.excited}});
  }
  return arr;
}

nlohmann::json poles_json(const Eigen::VectorXcd& z) {
  nlohmann::json pj = nlohmann::json::array();
  for (Eigen::Index i = 0; i < z.size(); ++i)
    pj.push_back({to_json(z(i).real()), to_json(z(i).imag())});
  return pj;
}

}  // namespace

const std::vector<std::string>& closed_loop_option_names() {
  static const std::vector<std::string> names = {"--reference",
                                                 "--kp",
                                                 "--kv",
                                                 "--velocity-filter-hz",
                                                 "--direct",
                                                 "--direct-order",
                                                 "--direct-output",
                                                 "--agreement-percent",
                                                 "--min-coherence",
                                                 "--max-mode-hz",
                                                 "--band-hz"};
  return names;
}

void add_closed_loop_options(CLI::App* cmd, ClosedLoopArgs& a) {
  cmd->add_option("--reference", a.reference, "closed-loop: the joint reference column")
      ->capture_default_str();
  cmd->add_option("--kp", a.kp,
                  "closed-loop: the loop's kp [N m/rad] (default: the gains the log recorded)");
  cmd->add_option("--kv", a.kv, "closed-loop: the loop's kv [N m s/rad] (with --kp)");
  cmd->add_option("--velocity-filter-hz", a.velocity_filter_hz,
                  "closed-loop: the velocity filter's corner [Hz] (0: plain difference; default: "
                  "the log's)");
  cmd->add_option("--direct", a.direct,
                  "closed-loop: the direct method, armax (PEM with a noise model) | n4sid "
                  "(biased in closed loop)")
      ->capture_default_str()
      ->check(CLI::IsMember({"armax", "n4sid"}));
  cmd->add_option("--direct-order", a.direct_order,
                  "closed-loop: the direct model's order (ARMAX na = nb = nc; 0: the indirect "
                  "plant's)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--direct-output", a.direct_output,
                  "closed-loop: the output ARMAX fits (default: tip_m when among the outputs, else "
                  "the joint angle; a gauge needs --direct-order 2 below the plant's)");
  cmd->add_option("--agreement-percent", a.agreement_percent,
                  "closed-loop: largest relative difference of a modal frequency between the "
                  "methods [%]; beyond it the command exits 1")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--min-coherence", a.min_coherence,
                  "closed-loop: coherence of the reference with the outputs around each mode "
                  "below which a warning says the reference does not excite it")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--band-hz", a.band_hz,
                  "closed-loop: a band of interest F0:F1 [Hz] the reference must excite too "
                  "(coherence averaged over it >= --min-coherence; default: the modes' bands)");
  cmd->add_option("--max-mode-hz", a.max_mode_hz,
                  "closed-loop: compare only the modes below this frequency [Hz] (0: all)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
}

void run_closed_loop(const ClosedLoopRun& run, const ClosedLoopArgs& a) {
  const datasets::Dataset data = load_log(run.log, run.log_options);
  std::vector<std::string> outputs;
  const std::string joint = std::string(datasets::columns::kJointAngle);
  if (run.outputs.empty()) {
    outputs = {joint};
    if (data.has(datasets::columns::kTip)) outputs.emplace_back(datasets::columns::kTip);
  } else {
    outputs = split_list(run.outputs, "--outputs");
  }
  const auto joint_it = std::find(outputs.begin(), outputs.end(), joint);
  if (joint_it == outputs.end()) {
    throw UsageError("--outputs: expected the joint angle " + joint +
                     " among the outputs (the loop feeds it back), got '" + run.outputs + "'");
  }
  for (const auto& col : {run.torque, a.reference}) {
    if (std::find(outputs.begin(), outputs.end(), col) != outputs.end()) {
      throw UsageError("--outputs: '" + col + "' is the " +
                       (col == run.torque ? "torque (--input)" : "reference (--reference)"));
    }
  }
  std::vector<std::string> needed = outputs;
  needed.insert(needed.begin(), {a.reference, run.torque});
  for (const auto& col : needed) {
    if (!data.has(col)) {
      throw UsageError(run.log + ": no column '" + col + "' (columns: " + columns_text(data) + ")" +
                       (col == a.reference ? "; closed-loop identification needs the joint "
                                             "reference the loop ran on"
                                           : ""));
    }
  }
  std::string gains_source;
  const model::JointPdGains gains = loop_gains(a, data, run.log, gains_source);
  const datasets::Dataset est = run.estimate.empty() ? data : [&] {
    const auto [t0, t1] = parse_range(run.estimate, "--estimate");
    return data.slice_time(t0, t1);
  }();
  const double ts = est.sample_period_s();
  const int joint_output = static_cast<int>(joint_it - outputs.begin());
  Eigen::MatrixXd y(est.samples(), static_cast<Eigen::Index>(outputs.size()));
  for (std::size_t i = 0; i < outputs.size(); ++i)
    y.col(static_cast<Eigen::Index>(i)) = est.column(outputs[i]);

  ident::ClosedLoopOptions o;
  o.closed_loop_order = run.order;
  o.max_order = run.max_order;
  o.horizon = run.horizon;
  o.direct = a.direct == "n4sid" ? ident::DirectMethod::kN4sid : ident::DirectMethod::kArmax;
  o.direct_order = a.direct_order;
  // ARMAX's output: the tip when logged (it sees the rigid and the flexible modes, and carries
  // no encoder counts), else the joint angle.
  const std::string direct_output =
      !a.direct_output.empty() ? a.direct_output
      : std::find(outputs.begin(), outputs.end(), std::string(datasets::columns::kTip)) !=
              outputs.end()
          ? std::string(datasets::columns::kTip)
          : joint;
  {
    const auto it = std::find(outputs.begin(), outputs.end(), direct_output);
    if (it == outputs.end()) {
      throw UsageError("--direct-output: '" + direct_output + "' is not among the outputs (" + [&] {
        std::string s;
        for (const auto& c : outputs) s += (s.empty() ? "" : ", ") + c;
        return s;
      }() + ")");
    }
    o.direct_output = static_cast<int>(it - outputs.begin());
  }
  o.agreement_percent = a.agreement_percent;
  o.min_coherence = a.min_coherence;
  o.max_mode_hz = a.max_mode_hz;
  if (!a.band_hz.empty()) {
    const auto [f0, f1] = parse_range(a.band_hz, "--band-hz");
    if (!(f0 >= 0.0)) throw UsageError("--band-hz: expected F0 >= 0 Hz, got '" + a.band_hz + "'");
    o.band_low_hz = f0;
    o.band_high_hz = f1;
  }
  o.stop_requested = [] { return stop_requested(); };
  ident::ClosedLoopComparison c;
  {
    const StopOnSignal stop;
    c = ident::identify_closed_loop(est.column(a.reference), est.column(run.torque), y,
                                    joint_output, ts, gains, o);
  }
  const model::JointPdLoop loop(gains, ts);
  // The log's own record of saturation: the commanded torque against the applied one.
  if (est.has(datasets::columns::kTorqueCommand) && run.torque == datasets::columns::kTorque) {
    const Eigen::VectorXd cmd = est.column(datasets::columns::kTorqueCommand);
    const Eigen::VectorXd applied = est.column(datasets::columns::kTorque);
    const Eigen::Index saturated = (cmd - applied).cwiseAbs().cast<bool>().count();
    if (saturated > 0) {
      c.warnings.push_back(std::to_string(saturated) + " sample(s) of " + run.log +
                           " have the torque limited (torque_cmd_Nm != torque_Nm): the loop was "
                           "not linear there, and neither estimate models it");
    }
  }

  print_result("closed-loop identification: %ld samples, Ts = %g s, under the joint loop %s (%s)\n",
               static_cast<long>(est.samples()), ts, loop.describe().c_str(),
               gains_source == "log" ? "recorded in the log" : "given by --kp/--kv");
  std::string outs;
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    outs += (i ? ", " : "") + outputs[i] + " " +
            cell(c.closed_loop.fit_percent(static_cast<Eigen::Index>(i)), 2) + "%";
  }
  print_result("indirect: n4sid %s -> outputs, order %d (%s), fit %s\n", a.reference.c_str(),
               c.closed_loop.order,
               c.closed_loop_order_choice == "given" ? "given by --order"
               : c.closed_loop_order_choice == "gap"
                   ? "the largest singular-value gap"
                   : "raised from the largest singular-value gap until the inversion cancels",
               outs.c_str());
  {
    const Eigen::VectorXd& sv = c.closed_loop.singular_values;
    results() << "  singular values:";
    for (Eigen::Index i = 0; i < std::min<Eigen::Index>(sv.size(), 12); ++i) {
      char buf[48];
      std::snprintf(buf, sizeof buf, " %ld:%.4g", static_cast<long>(i + 1), sv(i));
      results() << buf;
    }
    results() << "\n";
  }
  results() << "  " << c.indirect.notes.front() << "\n";
  results() << "direct: " << c.direct_method
            << (a.direct == "armax" ? " (" + direct_output + ")" : std::string()) << ": "
            << ident::to_string(c.direct_report.termination) << ", simulation fit "
            << cell(c.direct_report.simulation_fit.percent, 2) << "%\n";
  results() << "mode  indirect Hz   zeta     direct Hz     zeta     freq diff %  zeta diff %  "
               "coherence\n";
  int k = 0;
  for (const auto& m : c.modes) {
    char line[200];
    std::snprintf(line, sizeof line, "%-5d %-13s %-8s %-13s %-8s %-12s %-12s %s%s\n", ++k,
                  cell(m.indirect_hz, 4).c_str(), cell(m.indirect_damping, 4).c_str(),
                  cell(m.direct_hz, 4).c_str(), cell(m.direct_damping, 4).c_str(),
                  cell(m.frequency_disagreement_percent, 3).c_str(),
                  cell(m.damping_disagreement_percent, 1).c_str(), cell(m.coherence, 3).c_str(),
                  m.excited ? "" : " (not excited)");
    results() << line;
  }
  const auto rigid = [](const std::vector<std::complex<double>>& v) {
    std::string s;
    for (const auto& x : v) {
      char buf[64];
      if (x.imag() == 0.0) {
        std::snprintf(buf, sizeof buf, " %.4g", x.real());
      } else {
        std::snprintf(buf, sizeof buf, " %.4g%+.4gj", x.real(), x.imag());
      }
      s += buf;
    }
    return s.empty() ? std::string(" none") : s;
  };
  results() << "rigid-mode poles s [rad/s] (below " << o.rigid_below_hz
            << " Hz; listed, not compared): indirect" << rigid(c.indirect_modes.rigid_poles_s)
            << "; direct" << rigid(c.direct_modes.rigid_poles_s) << "\n";
  results() << "controller check: the loop run on the logged angle and reference differs from the "
               "logged torque by "
            << cell(c.controller_mismatch_percent, 3) << " % RMS\n";
  results() << "verdict: " << c.verdict() << "\n";
  for (const auto& w : c.warnings) {
    results() << "warning: " << w << "\n";
    record_warning(w);
  }

  nlohmann::json& j = summary();
  j["method"] = "closed-loop";
  j["log"] = run.log;
  j["reference"] = a.reference;
  j["input"] = run.torque;
  j["outputs"] = outputs;
  j["joint_output"] = joint_output;
  j["sample_period_s"] = ts;
  j["samples"] = est.samples();
  j["gains"] = {{"kp_n_m_per_rad", gains.kp_n_m_per_rad},
                {"kv_n_m_s_per_rad", gains.kv_n_m_s_per_rad},
                {"velocity_filter_hz", gains.velocity_filter_hz},
                {"source", gains_source}};
  nlohmann::json fits = nlohmann::json::object();
  for (std::size_t i = 0; i < outputs.size(); ++i)
    fits[outputs[i]] = to_json(c.closed_loop.fit_percent(static_cast<Eigen::Index>(i)));
  j["closed_loop"] = {{"order", c.closed_loop.order},
                      {"order_chosen", c.closed_loop_order_choice},
                      {"singular_values", to_json(c.closed_loop.singular_values)},
                      {"horizon", c.closed_loop.horizon},
                      {"fit_percent", fits},
                      {"poles", poles_json(c.closed_loop.poles)}};
  j["indirect"] = {
      {"states", c.indirect.plant.states()},
      {"augmented_states", c.indirect.augmented_states},
      {"uncontrollable_removed", c.indirect.minimal.uncontrollable_removed},
      {"unobservable_removed", c.indirect.minimal.unobservable_removed},
      {"minimal_tolerance", c.indirect.minimal.tolerance},
      {"balanced_truncation_removed", c.indirect.truncated},
      {"hankel_singular_values_relative", to_json(c.indirect.hankel_singular_values_relative)},
      {"poles", poles_json(c.indirect.plant.poles())}};
  j["direct"] = {{"method", c.direct_method},
                 {"termination", ident::to_string(c.direct_report.termination)},
                 {"converged", c.direct_report.converged()},
                 {"states", c.direct.states()},
                 {"poles", poles_json(c.direct.poles())}};
  j["modes"] = modes_json(c.modes);
  const auto s_json = [](const std::vector<std::complex<double>>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& x : v) a.push_back({to_json(x.real()), to_json(x.imag())});
    return a;
  };
  j["rigid_poles_s"] = {{"indirect", s_json(c.indirect_modes.rigid_poles_s)},
                        {"direct", s_json(c.direct_modes.rigid_poles_s)}};
  j["agreement_percent"] = c.agreement_percent;
  j["worst_frequency_disagreement_percent"] = to_json(c.worst_frequency_disagreement_percent);
  j["judged_modes"] = c.judged_modes;
  j["agree"] = c.agree;
  j["excited"] = c.excited;
  j["band_coherence"] = to_json(c.band_coherence);
  j["controller_mismatch_percent"] = to_json(c.controller_mismatch_percent);
  j["warnings"] = c.warnings;

  if (!run.out.empty()) {
    datasets::ModelFile f = ident::closed_loop_model_file(c, gains, outputs, run.torque);
    f.command = own_command_line();
    f.logs = {run.log};
    if (!run.estimate.empty()) f.estimation_range_s = parse_range(run.estimate, "--estimate");
    datasets::save_model_file(run.out, f, run.force);
    record_written(run.out);
    results() << "wrote " << run.out << "\n";
  }
  if (c.direct_report.termination == ident::Termination::kInterrupted) {
    throw CommandExit(kExitInterrupted, "identify closed-loop: interrupted in the direct fit");
  }
  if (!c.agree) {
    throw CommandExit(
        kExitCheckFailed,
        "identify closed-loop: the indirect and direct estimates " +
            std::string(c.modes.empty() ? "have no flexible mode to compare" : "disagree") + " (" +
            c.verdict() + ")");
  }
}

}  // namespace flexid::cli
