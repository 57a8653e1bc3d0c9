// flexid identify rls|arx|armax|oe LOG: black-box identification of one input-output channel
// of a log, with estimation/validation split, a short report and the model as YAML.
// flexid identify n4sid LOG --outputs A,B,...: a multi-output discrete state-space model by
// subspace identification (ident/subspace.hpp), with the same log, split and file handling.
// flexid identify closed-loop LOG: the plant from a joint-loop log by the indirect and direct
// methods, compared (cmd_identify_closed_loop.cpp).
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include "cmd_identify_closed_loop.hpp"
#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/continuous.hpp"
#include "flexid/ident/identify.hpp"
#include "flexid/ident/pem.hpp"
#include "flexid/ident/subspace.hpp"
#include "flexid/ident/tfest.hpp"
#include "interrupt.hpp"
#include "log_options.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {

namespace {
std::string complex_text(std::complex<double> z) {
  char buf[96];
  if (z.imag() == 0.0) {
    std::snprintf(buf, sizeof buf, "%.6g", z.real());
  } else {
    std::snprintf(buf, sizeof buf, "%.6g%+.6gj", z.real(), z.imag());
  }
  return buf;
}
}  // namespace

std::string describe_continuous(const ident::ContinuousModel& c) {
  std::ostringstream os;
  os << "continuous (" << c.method << "): poles";
  for (Eigen::Index i = 0; i < c.poles.size(); ++i) os << " " << complex_text(c.poles(i));
  os << "\n  zeros";
  for (Eigen::Index i = 0; i < c.zeros.size(); ++i) {
    os << " " << complex_text(c.zeros(i));
    if (c.discretization_artifact[i]) {
      os << " (tustin artifact)";
    } else if (c.non_minimum_phase[i]) {
      os << " (NMP)";
    }
  }
  os << "\n  non-minimum-phase zeros: " << c.non_minimum_phase_count() << "\n";
  for (const auto& w : c.warnings) os << "  note: " << w << "\n";
  return os.str();
}

namespace {

struct IdentifyArgs {
  std::string method;
  std::string log;
  std::string orders;
  std::string input = "torque_Nm";
  std::string output;      ///< Empty: tip_m when the log has it, else joint_angle_rad.
  LogOptions log_options;  ///< --columns, --ts, --map, --skip-lines.
  std::string estimate;
  std::string validate;
  std::string out;
  double forgetting = 1.0;
  int max_iterations = ident::kDefaultMaxIterations;
  std::string start = "default";
  std::string continuous = "tustin";
  double prewarp = 0.0;
  bool force = false;
  std::string initial_condition = "estimate";
  // n4sid
  std::string outputs;  ///< Comma-separated columns; empty: as --output's default.
  int order = 0, max_order = 10, horizon = 0;
  bool estimate_d = false, enforce_stability = false;
  // tfest
  int poles = 4, zeros = -1, integrators = 0, segment = 0;
  std::string frf = "lrm";
  std::string band;
  ClosedLoopArgs closed_loop;
  // Which method-specific options were given (refused for the other methods).
  std::vector<std::string> polynomial_options_given, n4sid_options_given, tfest_options_given,
      closed_loop_options_given;
};

std::vector<int> parse_orders(const std::string& text, const std::string& method) {
  std::vector<int> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t pos = 0;
      v.push_back(std::stoi(item, &pos));
      if (pos != item.size()) throw std::invalid_argument("");
    } catch (const std::exception&) {
      throw UsageError("--orders: '" + item + "' is not an integer (in '" + text + "')");
    }
  }
  const std::size_t need = method == "armax" ? 4 : 3;
  if (v.size() != need && !(need == 3 && v.size() == 4 && method != "oe")) {
    throw UsageError("--orders for " + method + " takes " +
                     (method == "armax" ? std::string("na,nb,nc,nk")
                      : method == "oe"  ? std::string("nb,nf,nk")
                                        : std::string("na,nb,nk")) +
                     ", got '" + text + "'");
  }
  return v;
}

// Where a model came from, for both method families: the command, the log, the estimation
// range and the validation range or log.
void add_provenance(datasets::ModelFile& f, const IdentifyArgs& a) {
  f.command = own_command_line();
  f.logs = {a.log};
  if (!a.estimate.empty()) f.estimation_range_s = parse_range(a.estimate, "--estimate");
  if (!a.validate.empty()) {
    if (looks_like_range(a.validate)) {
      f.validation_range_s = parse_range(a.validate, "--validate");
    } else {
      f.validation_log = a.validate;
    }
  }
}

// The model file of the identification (ident::polynomial_model_file) with where it came from:
// the command, the log and ranges, the channel and, for a joint-loop model, the PD it ran under.
datasets::ModelFile model_file(const ident::Identification& id, const ident::IdentifyOptions& o,
                               const IdentifyArgs& a, const datasets::Dataset& data) {
  datasets::ModelFile f = ident::polynomial_model_file(id, o);
  add_provenance(f, a);
  f.inputs = {a.input};
  f.outputs = {a.output};
  // A model of the joint loop carries the PD it was identified under (the log's controller).
  ident::attach_joint_loop(f, a.input, data, a.log);
  return f;
}

std::vector<std::string> split_columns(const std::string& text) {
  std::vector<std::string> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) throw UsageError("--outputs: empty column name in '" + text + "'");
    if (std::find(v.begin(), v.end(), item) != v.end()) {
      throw UsageError("--outputs: '" + item + "' is given twice (in '" + text + "')");
    }
    v.push_back(item);
  }
  if (v.empty()) throw UsageError("--outputs: expected COL,COL,..., got '" + text + "'");
  return v;
}

std::string column_list(const datasets::Dataset& data) {
  std::string known;
  for (const auto& n : data.names()) known += (known.empty() ? "" : ", ") + n;
  return known;
}

// The estimation data (--estimate: a range of the log, else all of it) and the validation data
// (--validate: a range, or another log read with the same options), both checked for the
// columns the fit needs: one split for the polynomial methods and n4sid.
struct SplitData {
  datasets::Dataset estimation, validation;
  bool has_validation = false;
};
SplitData split_data(const datasets::Dataset& data, const IdentifyArgs& a,
                     const std::vector<std::string>& needed) {
  for (const auto& col : needed) {
    if (!data.has(col)) {
      throw UsageError(a.log + ": no column '" + col + "' (columns: " + column_list(data) + ")");
    }
  }
  SplitData d{data, {}, false};
  if (!a.estimate.empty()) {
    const auto [t0, t1] = parse_range(a.estimate, "--estimate");
    d.estimation = data.slice_time(t0, t1);
  }
  if (!a.validate.empty()) {
    if (looks_like_range(a.validate)) {
      const auto [t0, t1] = parse_range(a.validate, "--validate");
      d.validation = data.slice_time(t0, t1);
    } else {
      d.validation = load_log(a.validate, a.log_options);
      for (const auto& col : needed) {
        if (!d.validation.has(col)) {
          throw UsageError(a.validate + ": no column '" + col +
                           "' (columns: " + column_list(d.validation) + ")");
        }
      }
    }
    d.has_validation = true;
  }
  return d;
}

Eigen::MatrixXd columns_of(const datasets::Dataset& data, const std::vector<std::string>& cols) {
  Eigen::MatrixXd m(data.samples(), static_cast<Eigen::Index>(cols.size()));
  for (std::size_t i = 0; i < cols.size(); ++i)
    m.col(static_cast<Eigen::Index>(i)) = data.column(cols[i]);
  return m;
}

std::string percent_list(const std::vector<std::string>& names, const Eigen::VectorXd& f) {
  std::ostringstream os;
  for (std::size_t i = 0; i < names.size(); ++i) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.2f%%", f(static_cast<Eigen::Index>(i)));
    os << (i ? ", " : "") << names[i] << " " << buf;
  }
  return os.str();
}

// flexid identify n4sid: ident::fit_n4sid on the estimation range, validation per output, the
// model file (kind state_space, discrete) with the command's provenance.
void run_n4sid(IdentifyArgs a) {
  if (!a.polynomial_options_given.empty()) {
    std::string given;
    for (const auto& o : a.polynomial_options_given) given += (given.empty() ? "" : ", ") + o;
    throw UsageError("identify n4sid: " + given +
                     " apply to rls|arx|armax|oe only (n4sid takes --outputs, --order, "
                     "--max-order, --horizon, --estimate-d, --enforce-stability)");
  }
  const datasets::Dataset data = load_log(a.log, a.log_options);
  std::vector<std::string> outputs;
  if (a.outputs.empty()) {
    outputs = {datasets::default_output_column(data)};
    if (outputs[0] != datasets::columns::kTip) {
      progress() << "flexid identify: " << a.log << " has no tip_m: output " << outputs[0]
                 << " (give --outputs to choose)\n";
    }
  } else {
    outputs = split_columns(a.outputs);
  }
  if (std::find(outputs.begin(), outputs.end(), a.input) != outputs.end()) {
    throw UsageError("--outputs: '" + a.input + "' is the input (--input)");
  }
  std::vector<std::string> needed = outputs;
  needed.insert(needed.begin(), a.input);
  const auto [est, val, has_validation] = split_data(data, a, needed);
  const double ts = est.sample_period_s();
  ident::N4sidOptions opt;
  opt.order = a.order;
  opt.max_order = a.max_order;
  opt.horizon = a.horizon;
  opt.estimate_d = a.estimate_d;
  opt.enforce_stability = a.enforce_stability;
  detail() << "flexid identify: n4sid on " << est.samples() << " samples, " << outputs.size()
           << " output(s)\n";
  if (has_validation && std::abs(val.sample_period_s() - ts) > 1e-9 * ts) {
    throw UsageError(a.validate + ": sample period " + std::to_string(val.sample_period_s()) +
                     " s differs from the estimation data's " + std::to_string(ts) + " s");
  }
  const Eigen::MatrixXd u_val = has_validation ? columns_of(val, {a.input}) : Eigen::MatrixXd();
  const Eigen::MatrixXd y_val = has_validation ? columns_of(val, outputs) : Eigen::MatrixXd();
  // The library's run (ident::identify_n4sid): the same model as Python's identify_n4sid.
  ident::N4sidIdentification id = ident::identify_n4sid(
      columns_of(est, {a.input}), columns_of(est, outputs), ts, opt, {a.input}, outputs,
      has_validation ? &u_val : nullptr, has_validation ? &y_val : nullptr);
  const ident::N4sidFit& fit = id.fit;
  const Eigen::VectorXd& sv = fit.singular_values;
  print_result(
      "n4sid (PO-MOESP): state space, %d states, discrete, Ts = %g s; horizon %d block "
      "rows, %d samples\n",
      fit.order, ts, fit.horizon, fit.samples);
  results() << "singular values:";
  const Eigen::Index shown = std::min<Eigen::Index>(sv.size(), 12);
  for (Eigen::Index i = 0; i < shown; ++i) {
    char buf[48];
    std::snprintf(buf, sizeof buf, " %ld:%.4g", static_cast<long>(i + 1), sv(i));
    results() << buf;
  }
  results() << (sv.size() > shown ? " ... (" + std::to_string(sv.size()) + " in the model file)"
                                  : std::string())
            << "\n";
  print_result("order %d (%s): gap sigma%d/sigma%d = %.3g decades\n", fit.order,
               a.order > 0 ? "given by --order"
                           : ("largest gap among orders 1.." + std::to_string(a.max_order)).c_str(),
               fit.order, fit.order + 1, fit.order_gap_decades);
  std::ostringstream poles;
  for (Eigen::Index i = 0; i < fit.poles.size(); ++i) poles << " " << complex_text(fit.poles(i));
  results() << "poles (z):" << poles.str() << "\n";
  results() << "stable: " << (fit.stable ? "yes" : "no") << "\n";
  results() << "fit (simulation, x0 estimated), estimation: "
            << percent_list(outputs, fit.fit_percent) << "\n";
  if (has_validation) {
    results() << "fit (simulation, x0 estimated), validation: "
              << percent_list(outputs, fit.validation_fit_percent) << "\n";
  }
  for (const auto& w : fit.warnings) {
    results() << "warning: " << w << "\n";
    record_warning(w);
  }
  const auto per_output = [&](const Eigen::VectorXd& f) {
    nlohmann::json o = nlohmann::json::object();
    for (std::size_t i = 0; i < outputs.size(); ++i)
      o[outputs[i]] = to_json(f(static_cast<Eigen::Index>(i)));
    return o;
  };
  const auto matrix = [](const Eigen::MatrixXd& m) {
    nlohmann::json rows = nlohmann::json::array();
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      rows.push_back(to_json(Eigen::VectorXd(m.row(r).transpose())));
    return rows;
  };
  nlohmann::json& j = summary();
  const ident::FitReport report = ident::n4sid_report(fit);
  j["method"] = report.method;
  j["structure"] = report.structure;
  j["termination"] = ident::to_string(report.termination);
  j["log"] = a.log;
  j["input"] = a.input;
  j["outputs"] = outputs;
  j["sample_period_s"] = ts;
  j["samples"] = fit.samples;
  j["order"] = fit.order;
  j["order_chosen"] = a.order > 0 ? "given" : "gap";
  j["max_order"] = a.max_order;
  j["horizon"] = fit.horizon;
  j["singular_values"] = to_json(sv);
  j["order_gap_decades"] = to_json(fit.order_gap_decades);
  j["fit_percent"] = per_output(fit.fit_percent);
  if (has_validation) j["validation_fit_percent"] = per_output(fit.validation_fit_percent);
  j["stable"] = fit.stable;
  nlohmann::json pj = nlohmann::json::array();
  for (Eigen::Index i = 0; i < fit.poles.size(); ++i) {
    pj.push_back({to_json(fit.poles(i).real()), to_json(fit.poles(i).imag())});
  }
  j["poles"] = pj;
  j["model"] = {{"A", matrix(fit.A)},
                {"B", matrix(fit.B)},
                {"C", matrix(fit.C)},
                {"D", matrix(fit.D)},
                {"x0", to_json(fit.x0)}};
  j["warnings"] = fit.warnings;
  if (!a.out.empty()) {
    datasets::ModelFile& f = id.file;
    add_provenance(f, a);
    ident::attach_joint_loop(f, a.input, data, a.log);
    datasets::save_model_file(a.out, f, a.force);
    record_written(a.out);
    results() << "wrote " << a.out << "\n";
  }
}

// flexid identify tfest: the FRF of the estimation range (Welch H1, or the joint reference as
// instrument on closed-loop logs, as flexid frf), ident::fit_tfest on the band, the model file
// (kind state_space, continuous) with the command's provenance.
void run_tfest(IdentifyArgs a) {
  std::string refused;
  for (const auto& o : a.polynomial_options_given) {
    if (o != "--output" && o != "--max-iterations") refused += (refused.empty() ? "" : ", ") + o;
  }
  for (const auto& o : a.n4sid_options_given) refused += (refused.empty() ? "" : ", ") + o;
  if (!refused.empty()) {
    throw UsageError("identify tfest: " + refused +
                     " do not apply (tfest takes --output, --poles, --zeros, --integrators, "
                     "--band, --segment, --max-iterations)");
  }
  if (!a.validate.empty()) {
    throw UsageError(
        "identify tfest: --validate: validate the model with flexid validate MODEL "
        "LOG (it simulates the continuous model on the log)");
  }
  const datasets::Dataset data = load_log(a.log, a.log_options);
  if (a.output.empty()) {
    a.output = datasets::default_output_column(data);
  }
  const SplitData split = split_data(data, a, {a.input, a.output});
  const datasets::Dataset& est = split.estimation;
  const double ts = est.sample_period_s();
  const std::string reference = datasets::closed_loop_instrument(est, a.input);
  ident::FrfOptions fo;
  fo.segment_length = a.segment;
  fo.method = frf_method(a.frf);
  const Eigen::VectorXd r = reference != "none" ? est.column(reference) : Eigen::VectorXd();
  ident::FrfEstimate e;
  try {
    e = ident::estimate_frf(est.column(a.input), est.column(a.output), ts, fo,
                            reference != "none" ? &r : nullptr);
  } catch (const std::invalid_argument& ex) {
    throw UsageError(
        a.log + ": identify tfest: " +
        with_flag_names(ex.what(), {{"segment_length", "--segment"}, {"lpm_degree", "--frf"}}));
  }
  double f0 = 0.0, f1 = 0.1 / ts;
  if (!a.band.empty()) std::tie(f0, f1) = parse_band(a.band, "--band");
  ident::FrequencyData fd = ident::frequency_data(e, ts, 0.0, f0, f1);
  fd.output_names = {a.output};
  ident::TfestOptions to;
  to.poles = a.poles;
  to.integrators = a.integrators;
  to.zeros = a.zeros >= 0 ? a.zeros : std::max(0, a.poles + a.integrators - 2);
  to.max_iterations = a.max_iterations;
  ident::TfestFit fit;
  try {
    fit = ident::fit_tfest(fd, to);
  } catch (const std::invalid_argument& ex) {
    throw UsageError(a.log + ": identify tfest: " +
                     with_flag_names(ex.what(), {{"poles ", "--poles "},
                                                 {"zeros ", "--zeros "},
                                                 {"integrators ", "--integrators "}}));
  }
  results() << "tfest        " << fit.report.structure << ", continuous; FRF " << e.method
            << (reference != "none" ? " with " + reference : std::string()) << ", " << e.averages
            << " segments of " << e.segment_length << " samples; band " << f0 << " to " << f1
            << " Hz (" << fit.report.samples << " lines)\n";
  results() << "start        " << fit.start << "\n";
  results() << "termination  " << ident::to_string(fit.report.termination) << " after "
            << fit.report.iterations << " iterations (cost " << fit.report.initial_cost << " -> "
            << fit.report.final_cost << ")\n";
  print_result("fit          %.2f %% (frequency response, weighted by 1/sigma)\n", fit.fit_percent);
  nlohmann::json mj = nlohmann::json::array();
  for (std::size_t i = 0; i < fit.frequency_hz.size(); ++i) {
    print_result("mode %zu       %.5g Hz +- %.2g, damping %.4g +- %.2g\n", i + 1,
                 fit.frequency_hz[i], fit.frequency_std_hz[i], fit.damping_ratio[i],
                 fit.damping_std[i]);
    mj.push_back({{"frequency_hz", fit.frequency_hz[i]},
                  {"frequency_std_hz", to_json(fit.frequency_std_hz[i])},
                  {"damping_ratio", fit.damping_ratio[i]},
                  {"damping_std", to_json(fit.damping_std[i])}});
  }
  std::ostringstream zs, ps;
  for (Eigen::Index i = 0; i < fit.zeros.size(); ++i) zs << " " << complex_text(fit.zeros(i));
  for (Eigen::Index i = 0; i < fit.poles.size(); ++i) ps << " " << complex_text(fit.poles(i));
  results() << "poles (s):" << ps.str() << "\nzeros (s):" << zs.str() << "\n";
  for (const auto& w : fit.warnings) {
    results() << "warning: " << w << "\n";
    record_warning(w);
  }
  const auto complex_json = [](const Eigen::VectorXcd& v) {
    nlohmann::json j = nlohmann::json::array();
    for (Eigen::Index i = 0; i < v.size(); ++i) j.push_back({v(i).real(), v(i).imag()});
    return j;
  };
  nlohmann::json& j = summary();
  j["method"] = fit.report.method;
  j["structure"] = fit.report.structure;
  j["termination"] = ident::to_string(fit.report.termination);
  j["iterations"] = fit.report.iterations;
  j["log"] = a.log;
  j["input"] = a.input;
  j["output"] = a.output;
  j["frf_method"] = e.method;
  j["reference"] = reference == "none" ? nlohmann::json() : nlohmann::json(reference);
  j["band_hz"] = {f0, f1};
  j["lines"] = fit.report.samples;
  j["fit_percent"] = fit.fit_percent;
  j["modes"] = mj;
  j["num"] = to_json(fit.tf.num);
  j["den"] = to_json(fit.tf.den);
  j["poles"] = complex_json(fit.poles);
  j["zeros"] = complex_json(fit.zeros);
  j["warnings"] = fit.warnings;
  if (!a.out.empty()) {
    datasets::ModelFile f = ident::tfest_model_file(fit, a.input, a.output);
    add_provenance(f, a);
    f.details.emplace_back("frf_method", e.method);
    f.details.emplace_back("frf_segment_length", static_cast<double>(e.segment_length));
    f.details.emplace_back("band_hz",
                           Eigen::MatrixXd((Eigen::MatrixXd(1, 2) << f0, f1).finished()));
    ident::attach_joint_loop(f, a.input, data, a.log);
    datasets::save_model_file(a.out, f, a.force);
    record_written(a.out);
    results() << "wrote " << a.out << "\n";
  }
}

// flexid identify closed-loop: the n4sid options it shares (--outputs, --order, --max-order,
// --horizon), the closed-loop ones, the log, --estimate and --out.
void run_closed_loop_method(const IdentifyArgs& a) {
  std::vector<std::string> refused = a.polynomial_options_given;
  refused.insert(refused.end(), a.tfest_options_given.begin(), a.tfest_options_given.end());
  for (const auto& o : a.n4sid_options_given)
    if (o == "--estimate-d" || o == "--enforce-stability") refused.push_back(o);
  if (!a.validate.empty()) refused.emplace_back("--validate");
  if (!refused.empty()) {
    std::string given;
    for (const auto& o : refused) given += (given.empty() ? "" : ", ") + o;
    throw UsageError("identify closed-loop: " + given +
                     " do not apply (closed-loop takes --outputs, --order, --max-order, "
                     "--horizon, --estimate and its own options; validate the written model with "
                     "flexid validate)");
  }
  run_closed_loop({a.log, a.log_options, a.input, a.outputs, a.order, a.max_order, a.horizon,
                   a.estimate, a.out, a.force},
                  a.closed_loop);
}

void run(IdentifyArgs a) {
  if (a.method == "closed-loop") return run_closed_loop_method(a);
  if (!a.closed_loop_options_given.empty()) {
    throw UsageError("identify " + a.method + ": " + a.closed_loop_options_given.front() +
                     " applies to closed-loop only");
  }
  if (a.method == "tfest") return run_tfest(std::move(a));
  if (!a.tfest_options_given.empty()) {
    std::string given;
    for (const auto& o : a.tfest_options_given) given += (given.empty() ? "" : ", ") + o;
    throw UsageError("identify " + a.method + ": " + given + " apply to tfest only");
  }
  if (a.method == "n4sid") return run_n4sid(std::move(a));
  if (!a.n4sid_options_given.empty()) {
    std::string given;
    for (const auto& o : a.n4sid_options_given) given += (given.empty() ? "" : ", ") + o;
    throw UsageError("identify " + a.method + ": " + given + " apply to n4sid only");
  }
  const datasets::Dataset data = load_log(a.log, a.log_options);
  if (a.output.empty()) {
    a.output = datasets::default_output_column(data);
    if (a.output != datasets::columns::kTip) {
      progress() << "flexid identify: " << a.log << " has no tip_m: output " << a.output
                 << " (give --output to choose)\n";
    }
  }
  const auto [est, val, has_validation] = split_data(data, a, {a.input, a.output});
  const Eigen::VectorXd u = est.column(a.input), y = est.column(a.output);
  const double ts = est.sample_period_s();
  ident::IdentifyOptions opt;
  opt.method = a.method;
  opt.orders = a.orders.empty() ? std::vector<int>{} : parse_orders(a.orders, a.method);
  opt.max_iterations = a.max_iterations;
  if (a.start == "n4sid" && a.method != "armax" && a.method != "oe") {
    throw UsageError("identify " + a.method + ": --start n4sid applies to armax and oe");
  }
  opt.subspace_start = a.start == "n4sid";
  opt.forgetting_factor = a.forgetting;
  opt.continuous = a.continuous;
  opt.prewarp_rad_s = a.prewarp;
  opt.validation_initial_condition = parse_initial_condition(a.initial_condition);
  // Ctrl-C ends armax/oe at the best estimate so far; it is written, and the exit code is 3.
  opt.stop_requested = [] { return stop_requested(); };
  ident::Identification id;
  {
    const StopOnSignal stop;
    const Eigen::VectorXd u_val = has_validation ? val.column(a.input) : Eigen::VectorXd();
    const Eigen::VectorXd y_val = has_validation ? val.column(a.output) : Eigen::VectorXd();
    id = ident::identify_polynomial(u, y, ts, opt, has_validation ? &u_val : nullptr,
                                    has_validation ? &y_val : nullptr);
  }
  const ident::PolynomialFit& fit = id.fit;
  const std::optional<ident::ContinuousModel>& cont = id.continuous;
  results() << fit.report.full_report();
  if (cont) results() << describe_continuous(*cont);
  for (const auto& w : fit.report.warnings) record_warning(w);  // the report shows them
  nlohmann::json& j = summary();
  j = fit_report_json(fit.report);
  j["log"] = a.log;
  j["input"] = a.input;
  j["output"] = a.output;
  j["sample_period_s"] = ts;
  j["model"] = {
      {"na", fit.model.na()},      {"nb", fit.model.nb()},      {"nc", fit.model.nc()},
      {"nf", fit.model.nf()},      {"nk", fit.model.nk},        {"a", to_json(fit.model.a)},
      {"b", to_json(fit.model.b)}, {"c", to_json(fit.model.c)}, {"f", to_json(fit.model.f)}};
  j["standard_deviations"] = to_json(fit.standard_deviations);
  j["noise_variance"] = to_json(fit.noise_variance);
  if (cont) {
    j["continuous"] = {
        {"method", cont->method}, {"num", to_json(cont->tf.num)}, {"den", to_json(cont->tf.den)}};
  }
  if (!a.out.empty()) {
    datasets::save_model_file(a.out, model_file(id, opt, a, data), a.force);
    record_written(a.out);
    results() << "wrote " << a.out << "\n";
  }
  if (fit.report.termination == ident::Termination::kInterrupted) {
    throw CommandExit(kExitInterrupted,
                      "identify: interrupted after " + std::to_string(fit.report.iterations) +
                          " iterations" +
                          (a.out.empty() ? "" : "; the best estimate so far is in " + a.out));
  }
}

const bool registered = register_command("identify", [](CLI::App& app) {
  auto args = std::make_shared<IdentifyArgs>();
  CLI::App* cmd = app.add_subcommand(
      "identify",
      "Identify a discrete polynomial model (ARX by RLS or QR, ARMAX, OE) or a multi-output "
      "state-space model (n4sid) from a log, a continuous transfer function fitted to its "
      "frequency response (tfest), or the open-loop plant of a joint-loop log (closed-loop)");
  cmd->add_option("method", args->method, "rls | arx | armax | oe | n4sid | tfest | closed-loop")
      ->required()
      ->check(CLI::IsMember({"rls", "arx", "armax", "oe", "n4sid", "tfest", "closed-loop"}));
  cmd->add_option("log", args->log, "flexid log (CSV + sidecar) or plain numeric file")->required();
  cmd->add_option("--orders", args->orders,
                  "armax: na,nb,nc,nk (default 6,6,4,1, seed ch. 5); arx/rls: na,nb,nk "
                  "(default 6,6,1); oe: nb,nf,nk (default 6,6,1)");
  cmd->add_option("--input", args->input, "Input column")->capture_default_str();
  cmd->add_option("--output", args->output,
                  "Output column (default tip_m when the log has it, else joint_angle_rad)");
  add_log_options(cmd, args->log_options);
  cmd->add_option("--estimate", args->estimate, "Estimation time range T0:T1 [s]");
  cmd->add_option("--validate", args->validate, "Validation time range T0:T1 [s] or a second log");
  cmd->add_option("--out", args->out, "Write the model (YAML)");
  cmd->add_option("--max-iterations", args->max_iterations,
                  "armax, oe: Levenberg-Marquardt iteration limit (a fit that reaches it is "
                  "reported as not converged)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--start", args->start,
                  "armax, oe: default (Hannan-Rissanen and OE, or Steiglitz-McBride) or n4sid "
                  "(also a subspace model of the same order; the lower-cost start is iterated)")
      ->capture_default_str()
      ->check(CLI::IsMember({"default", "n4sid"}));
  cmd->add_option("--forgetting", args->forgetting, "rls: forgetting factor in (0, 1]")
      ->capture_default_str();
  cmd->add_option("--continuous", args->continuous, "Discrete -> continuous: tustin | zoh")
      ->capture_default_str()
      ->check(CLI::IsMember({"tustin", "zoh"}));
  cmd->add_option("--prewarp", args->prewarp, "Tustin prewarp frequency [rad/s] (0: none)");
  cmd->add_flag("--force", args->force, "Replace an existing --out file");
  add_initial_condition_option(cmd, args->initial_condition);
  cmd->add_option("--outputs", args->outputs,
                  "n4sid: output columns COL,COL,... (default tip_m when the log has it, else "
                  "joint_angle_rad)");
  cmd->add_option("--order", args->order,
                  "n4sid: model order (0: the largest gap of the log singular values)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--max-order", args->max_order, "n4sid: largest order the gap is sought in")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--horizon", args->horizon,
                  "n4sid: block rows of the Hankel matrices (0: chosen from the order and data)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--estimate-d", args->estimate_d,
                "n4sid: estimate the feedthrough D (default: D = 0, strictly proper)");
  cmd->add_flag("--enforce-stability", args->enforce_stability,
                "n4sid: reflect poles outside the unit circle into it (default: report them)");
  cmd->add_option("--poles", args->poles,
                  "tfest: free poles (pairs for the modes; one real pole if odd)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--zeros", args->zeros,
                  "tfest: zeros (default: poles + integrators - 2, a position-like output)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--integrators", args->integrators,
                  "tfest: poles fixed at s = 0 (2 for the rigid mode of torque -> tip or hub)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--band", args->band, "tfest: frequency band F0:F1 [Hz] (default 0 to 0.1/Ts)");
  cmd->add_option(
         "--frf", args->frf,
         "tfest: the FRF fitted: lrm (local rational: the record's full resolution, no leakage), "
         "lpm or welch (flexid frf --method)")
      ->capture_default_str()
      ->check(CLI::IsMember({"welch", "lpm", "lrm"}));
  cmd->add_option("--segment", args->segment,
                  "tfest: samples per Welch segment of the FRF (default: 8 segments, 50 % overlap)")
      ->check(CLI::NonNegativeNumber);
  add_closed_loop_options(cmd, args->closed_loop);
  cmd->callback([args, cmd] {
    args->polynomial_options_given.clear();
    args->n4sid_options_given.clear();
    args->tfest_options_given.clear();
    args->closed_loop_options_given.clear();
    for (const auto& o : closed_loop_option_names()) {
      if (cmd->count(o) > 0) args->closed_loop_options_given.push_back(o);
    }
    for (const char* o : {"--poles", "--zeros", "--integrators", "--band", "--segment", "--frf"}) {
      if (cmd->count(o) > 0) args->tfest_options_given.push_back(o);
    }
    for (const char* o : {"--orders", "--output", "--max-iterations", "--start", "--forgetting",
                          "--continuous", "--prewarp", "--initial-condition"}) {
      if (cmd->count(o) > 0) args->polynomial_options_given.push_back(o);
    }
    for (const char* o : {"--outputs", "--order", "--max-order", "--horizon", "--estimate-d",
                          "--enforce-stability"}) {
      if (cmd->count(o) > 0) args->n4sid_options_given.push_back(o);
    }
    run_with_usage_errors([&] { run(*args); });
  });
});

}  // namespace
}  // namespace flexid::cli
