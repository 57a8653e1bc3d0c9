// flexid identify rls|arx|armax|oe LOG: black-box identification of one input-output channel
// of a log, with estimation/validation split, a short report and the model as YAML.
#include <cmath>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/continuous.hpp"
#include "flexid/ident/pem.hpp"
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
Eigen::MatrixXd complex_rows(const Eigen::VectorXcd& z) {
  Eigen::MatrixXd m(z.size(), 2);
  for (Eigen::Index i = 0; i < z.size(); ++i) m.row(i) << z(i).real(), z(i).imag();
  return m;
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
  std::string continuous = "tustin";
  double prewarp = 0.0;
  bool force = false;
  std::string initial_condition = "estimate";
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

// The model file (kind polynomial) of a fit: what design, validate and report read. Report
// figures and the continuous view go under details.
datasets::ModelFile polynomial_model_file(const ident::PolynomialFit& fit, const IdentifyArgs& a,
                                          const datasets::Dataset& data,
                                          const ident::ContinuousModel* cont) {
  const ident::PolynomialModel& m = fit.model;
  const ident::FitReport& r = fit.report;
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kPolynomial;
  f.method = r.method;
  f.structure = r.structure;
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
  f.inputs = {a.input};
  f.outputs = {a.output};
  f.sample_period_s = m.sample_period_s;
  f.polynomial = m;
  f.continuous_method = a.continuous;
  f.prewarp_rad_s = a.prewarp;
  // A model of the joint loop carries the PD it was identified under (the log's controller).
  if (a.input == datasets::columns::kJointReference) {
    std::optional<model::JointPdGains> loop;
    try {
      loop = datasets::recorded_joint_loop(data.metadata);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(a.log + ": " + e.what());
    }
    if (loop) {
      f.joint_loop = *loop;
    } else {
      f.warnings.push_back(
          "the log records no joint-PD gains: `flexid design inversion "
          "--joint-input` will need --joint-kp and --joint-kv");
    }
  }
  const ident::Fit& best =
      r.validation_simulation_fit ? *r.validation_simulation_fit : r.simulation_fit;
  f.fit_percent = best.percent;
  f.fit_kind = best.label();
  f.fit_data = r.validation_simulation_fit ? "validation" : "estimation";
  for (const auto& w : r.warnings) f.warnings.push_back(w);
  f.estimate.names = m.parameter_names();
  f.estimate.values = m.parameters();
  f.estimate.standard_deviations = fit.standard_deviations;
  int undetermined = 0;
  for (auto& sd : f.estimate.standard_deviations) {
    if (!std::isfinite(sd)) {
      sd = INFINITY;  // NaN from a singular covariance: not determined by these data
      ++undetermined;
    }
  }
  if (f.estimate.standard_deviations.size() != f.estimate.values.size()) {
    f.estimate.standard_deviations.resize(0);
  }
  if (undetermined > 0) {
    f.warnings.push_back("the parameter covariance is singular: " + std::to_string(undetermined) +
                         " of " + std::to_string(f.estimate.values.size()) +
                         " standard deviations are not determined by these data (written as .inf)");
  }
  f.estimate.noise_variance = fit.noise_variance;
  auto& d = f.details;
  if (r.validation_simulation_fit) {
    d.emplace_back("validation_initial_condition",
                   ident::to_string(r.validation_simulation_fit->initial_condition));
  }
  if (r.validation_prediction_fit) {
    d.emplace_back("validation_prediction_fit_percent", r.validation_prediction_fit->percent);
    d.emplace_back("validation_prediction_fit_kind", r.validation_prediction_fit->label());
  }
  if (r.prediction_fit) d.emplace_back("prediction_fit_percent", r.prediction_fit->percent);
  d.emplace_back("estimation_fit_percent", r.simulation_fit.percent);
  d.emplace_back("termination", ident::to_string(r.termination));
  d.emplace_back("iterations", static_cast<double>(r.iterations));
  d.emplace_back("loss", r.loss);
  d.emplace_back("aic", r.aic);
  d.emplace_back("bic", r.bic);
  d.emplace_back("fpe", r.fpe);
  if (r.residuals)
    d.emplace_back("residuals_white", std::string(r.residuals->white ? "yes" : "no"));
  if (cont) {
    d.emplace_back("continuous_method", cont->method);
    d.emplace_back("continuous_num", Eigen::MatrixXd(cont->tf.num.transpose()));
    d.emplace_back("continuous_den", Eigen::MatrixXd(cont->tf.den.transpose()));
    d.emplace_back("continuous_poles", complex_rows(cont->poles));  // rows: real, imaginary
    d.emplace_back("continuous_zeros", complex_rows(cont->zeros));
    Eigen::MatrixXd flags(cont->zeros.size(), 2);
    for (Eigen::Index i = 0; i < cont->zeros.size(); ++i) {
      flags(i, 0) = cont->non_minimum_phase[static_cast<std::size_t>(i)] ? 1.0 : 0.0;
      flags(i, 1) = cont->discretization_artifact[static_cast<std::size_t>(i)] ? 1.0 : 0.0;
    }
    d.emplace_back("continuous_zero_flags_nmp_artifact", flags);
  }
  return f;
}

void run(IdentifyArgs a) {
  const datasets::Dataset data = load_log(a.log, a.log_options);
  if (a.output.empty()) {
    // A default that exists on a real rig's log: its encoder angle. A simulated or
    // reconstructed log has the tip, what the seed's ch. 5 identification models.
    a.output = data.has(datasets::columns::kTip) ? std::string(datasets::columns::kTip)
                                                 : std::string(datasets::columns::kJointAngle);
    if (a.output != datasets::columns::kTip) {
      progress() << "flexid identify: " << a.log << " has no tip_m: output " << a.output
                 << " (give --output to choose)\n";
    }
  }
  for (const auto& col : {a.input, a.output}) {
    if (!data.has(col)) {
      std::string known;
      for (const auto& n : data.names()) known += (known.empty() ? "" : ", ") + n;
      throw UsageError(a.log + ": no column '" + col + "' (columns: " + known + ")");
    }
  }
  datasets::Dataset est = data, val;
  bool has_validation = false;
  if (!a.estimate.empty()) {
    const auto [t0, t1] = parse_range(a.estimate, "--estimate");
    est = data.slice_time(t0, t1);
  }
  if (!a.validate.empty()) {
    if (looks_like_range(a.validate)) {
      const auto [t0, t1] = parse_range(a.validate, "--validate");
      val = data.slice_time(t0, t1);
    } else {
      val = load_log(a.validate, a.log_options);
      if (!val.has(a.input) || !val.has(a.output)) {
        throw UsageError(a.validate + ": needs columns '" + a.input + "' and '" + a.output + "'");
      }
    }
    has_validation = true;
  }
  const Eigen::VectorXd u = est.column(a.input), y = est.column(a.output);
  const double ts = est.sample_period_s();
  ident::PolynomialFit fit;
  if (a.method == "armax") {
    const std::vector<int> o =
        a.orders.empty() ? std::vector<int>{6, 6, 4, 1} : parse_orders(a.orders, a.method);
    ident::ArmaxOptions opt;
    opt.na = o[0];
    opt.nb = o[1];
    opt.nc = o[2];
    opt.nk = o[3];
    opt.max_iterations = a.max_iterations;
    opt.stop_requested = [] { return stop_requested(); };
    const StopOnSignal stop;
    fit = ident::fit_armax(u, y, ts, opt);
  } else if (a.method == "oe") {
    const std::vector<int> o =
        a.orders.empty() ? std::vector<int>{6, 6, 1} : parse_orders(a.orders, a.method);
    ident::OeOptions opt;
    opt.nb = o[0];
    opt.nf = o[1];
    opt.nk = o[2];
    opt.max_iterations = a.max_iterations;
    opt.stop_requested = [] { return stop_requested(); };
    const StopOnSignal stop;
    fit = ident::fit_oe(u, y, ts, opt);
  } else {
    std::vector<int> o =
        a.orders.empty() ? std::vector<int>{6, 6, 1} : parse_orders(a.orders, a.method);
    if (o.size() == 4) o = {o[0], o[1], o[3]};
    ident::ArxOptions opt;
    opt.na = o[0];
    opt.nb = o[1];
    opt.nk = o[2];
    if (a.method == "rls") {
      ident::RlsOptions r;
      r.forgetting_factor = a.forgetting;
      r.initial_covariance = 1e8;
      fit = ident::fit_arx_rls(u, y, ts, opt, r);
    } else {
      fit = ident::fit_arx(u, y, ts, opt);
    }
  }
  if (has_validation) {
    ident::ValidationOptions vo;
    vo.initial_condition = parse_initial_condition(a.initial_condition);
    ident::attach_validation(fit, val.column(a.input), val.column(a.output), vo);
  }
  ident::ContinuousOptions copt;
  if (a.continuous == "zoh") {
    copt.method = model::DiscretizationMethod::kZoh;
  } else if (a.continuous != "tustin") {
    throw UsageError("--continuous must be tustin or zoh, got '" + a.continuous + "'");
  }
  copt.prewarp_rad_s = a.prewarp;
  std::optional<ident::ContinuousModel> cont;
  std::string cont_error;
  try {
    cont = ident::to_continuous(fit.model, copt);
  } catch (const std::exception& e) {
    cont_error = e.what();
    fit.report.warnings.push_back(std::string("no continuous model: ") + e.what());
  }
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
    datasets::save_model_file(a.out, polynomial_model_file(fit, a, data, cont ? &*cont : nullptr),
                              a.force);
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
      "identify", "Identify a discrete polynomial model (ARX by RLS or QR, ARMAX, OE) from a log");
  cmd->add_option("method", args->method, "rls | arx | armax | oe")
      ->required()
      ->check(CLI::IsMember({"rls", "arx", "armax", "oe"}));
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
  cmd->add_option("--forgetting", args->forgetting, "rls: forgetting factor in (0, 1]")
      ->capture_default_str();
  cmd->add_option("--continuous", args->continuous, "Discrete -> continuous: tustin | zoh")
      ->capture_default_str();
  cmd->add_option("--prewarp", args->prewarp, "Tustin prewarp frequency [rad/s] (0: none)");
  cmd->add_flag("--force", args->force, "Replace an existing --out file");
  add_initial_condition_option(cmd, args->initial_condition);
  cmd->callback([args] { run_with_usage_errors([&] { run(*args); }); });
});

}  // namespace
}  // namespace flexid::cli
