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
#include "flexid/ident/identify.hpp"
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

// The model file of the identification (ident::polynomial_model_file) with where it came from:
// the command, the log and ranges, the channel and, for a joint-loop model, the PD it ran under.
datasets::ModelFile model_file(const ident::Identification& id, const ident::IdentifyOptions& o,
                               const IdentifyArgs& a, const datasets::Dataset& data) {
  datasets::ModelFile f = ident::polynomial_model_file(id, o);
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
  // A model of the joint loop carries the PD it was identified under (the log's controller).
  ident::attach_joint_loop(f, a.input, data, a.log);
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
  ident::IdentifyOptions opt;
  opt.method = a.method;
  opt.orders = a.orders.empty() ? std::vector<int>{} : parse_orders(a.orders, a.method);
  opt.max_iterations = a.max_iterations;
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
      ->capture_default_str()
      ->check(CLI::IsMember({"tustin", "zoh"}));
  cmd->add_option("--prewarp", args->prewarp, "Tustin prewarp frequency [rad/s] (0: none)");
  cmd->add_flag("--force", args->force, "Replace an existing --out file");
  add_initial_condition_option(cmd, args->initial_condition);
  cmd->callback([args] { run_with_usage_errors([&] { run(*args); }); });
});

}  // namespace
}  // namespace flexid::cli
