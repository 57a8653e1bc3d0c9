// flexid identify rls|arx|armax|oe LOG: black-box identification of one input-output channel
// of a log, with estimation/validation split, a short report and the model as YAML.
#include <complex>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/ident/continuous.hpp"
#include "flexid/ident/pem.hpp"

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
std::vector<double> as_vector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }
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

void write_polynomial_fit(datasets::YamlWriter& w, const ident::PolynomialFit& fit,
                          const std::string& input, const std::string& output,
                          const std::string& source, const ident::ContinuousModel* cont) {
  const ident::PolynomialModel& m = fit.model;
  const ident::FitReport& r = fit.report;
  w.write("kind", "polynomial_model");
  w.write("method", r.method);
  w.write("structure", r.structure);
  w.write("source_log", source);
  w.write("input", input);
  w.write("output", output);
  w.write("sample_period_s", m.sample_period_s);
  w.write("na", m.na());
  w.write("nb", m.nb());
  w.write("nc", m.nc());
  w.write("nf", m.nf());
  w.write("nk", m.nk);
  // Discrete polynomials in ascending powers of q^-1 (MATLAB idpoly), b with nk leading zeros.
  w.write("a", as_vector(m.a));
  w.write("b", as_vector(m.b));
  w.write("c", as_vector(m.c));
  w.write("f", as_vector(m.f));
  w.write("parameter_standard_deviations", as_vector(fit.standard_deviations));
  w.write("noise_variance", fit.noise_variance);
  const ident::Fit& best =
      r.validation_simulation_fit ? *r.validation_simulation_fit : r.simulation_fit;
  w.write("fit_percent", best.percent);
  w.write("fit_kind", best.label());
  w.write("fit_data", r.validation_simulation_fit ? "validation" : "estimation");
  if (r.validation_simulation_fit) {
    w.write("validation_initial_condition",
            ident::to_string(r.validation_simulation_fit->initial_condition));
  }
  if (r.validation_prediction_fit) {
    w.write("validation_prediction_fit_percent", r.validation_prediction_fit->percent);
    w.write("validation_prediction_fit_kind", r.validation_prediction_fit->label());
  }
  if (r.prediction_fit) w.write("prediction_fit_percent", r.prediction_fit->percent);
  w.write("estimation_fit_percent", r.simulation_fit.percent);
  w.write("termination", ident::to_string(r.termination));
  w.write("iterations", r.iterations);
  w.write("loss", r.loss);
  w.write("aic", r.aic);
  w.write("bic", r.bic);
  w.write("fpe", r.fpe);
  if (r.residuals) w.write("residuals_white", r.residuals->white ? "yes" : "no");
  w.write("warnings", r.warnings);
  if (cont) {
    w.write("continuous_method", cont->method);
    w.write("num", as_vector(cont->tf.num));
    w.write("den", as_vector(cont->tf.den));
    w.write("poles", complex_rows(cont->poles));  // rows: real, imaginary
    w.write("zeros", complex_rows(cont->zeros));
    std::vector<double> nmp, art;
    for (std::size_t i = 0; i < cont->non_minimum_phase.size(); ++i) {
      nmp.push_back(cont->non_minimum_phase[i] ? 1.0 : 0.0);
      art.push_back(cont->discretization_artifact[i] ? 1.0 : 0.0);
    }
    w.write("zeros_non_minimum_phase", nmp);
    w.write("zeros_tustin_artifact", art);
  }
}

namespace {

struct IdentifyArgs {
  std::string method;
  std::string log;
  std::string orders;
  std::string input = "torque_Nm";
  std::string output = "tip_m";
  double ts = 0.0;
  std::string columns;  ///< Plain numeric file: column roles.
  std::string estimate;
  std::string validate;
  std::string out;
  double forgetting = 1.0;
  int max_iterations = 100;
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

void run(const IdentifyArgs& a) {
  const datasets::Dataset data = load_dataset(a.log, a.columns, a.ts);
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
      val = load_dataset(a.validate, a.columns, a.ts);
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
    fit = ident::fit_armax(u, y, ts, opt);
  } else if (a.method == "oe") {
    const std::vector<int> o =
        a.orders.empty() ? std::vector<int>{6, 6, 1} : parse_orders(a.orders, a.method);
    ident::OeOptions opt;
    opt.nb = o[0];
    opt.nf = o[1];
    opt.nk = o[2];
    opt.max_iterations = a.max_iterations;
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
  std::cout << fit.report.full_report();
  if (cont) std::cout << describe_continuous(*cont);
  if (!a.out.empty()) {
    datasets::YamlWriter w;
    write_polynomial_fit(w, fit, a.input, a.output, a.log, cont ? &*cont : nullptr);
    w.save(a.out, a.force);
    std::cout << "wrote " << a.out << "\n";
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
  cmd->add_option("--output", args->output, "Output column")->capture_default_str();
  cmd->add_option("--ts", args->ts, "Sample period [s] (plain files; checks a log's)");
  cmd->add_option("--columns", args->columns,
                  "Plain numeric file: comma-separated column roles (names or skip)");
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
