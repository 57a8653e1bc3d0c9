#include "flexid/ident/identify.hpp"

#include <cmath>
#include <optional>
#include <stdexcept>

#include "flexid/datasets/log_io.hpp"

namespace flexid::ident {
namespace {}  // namespace

std::vector<int> identify_orders(const std::string& method, std::vector<int> o) {
  if (method != "rls" && method != "arx" && method != "armax" && method != "oe") {
    throw std::invalid_argument("method must be rls, arx, armax or oe, got '" + method + "'");
  }
  if (o.empty())
    return method == "armax" ? std::vector<int>{6, 6, 4, 1} : std::vector<int>{6, 6, 1};
  if (o.size() == 4 && (method == "arx" || method == "rls")) o = {o[0], o[1], o[3]};
  const std::size_t need = method == "armax" ? 4 : 3;
  if (o.size() != need) {
    throw std::invalid_argument("orders of " + method + ": expected " +
                                (method == "armax" ? std::string("na,nb,nc,nk")
                                 : method == "oe"  ? std::string("nb,nf,nk")
                                                   : std::string("na,nb,nk")) +
                                ", got " + std::to_string(o.size()) + " numbers");
  }
  return o;
}

Identification identify_polynomial(const Eigen::Ref<const Eigen::VectorXd>& u,
                                   const Eigen::Ref<const Eigen::VectorXd>& y, double ts,
                                   const IdentifyOptions& a, const Eigen::VectorXd* u_val,
                                   const Eigen::VectorXd* y_val) {
  const std::vector<int> o = identify_orders(a.method, a.orders);
  ContinuousOptions copt;
  if (a.continuous == "zoh") {
    copt.method = model::DiscretizationMethod::kZoh;
  } else if (a.continuous != "tustin") {
    throw std::invalid_argument("continuous must be tustin or zoh, got '" + a.continuous + "'");
  }
  copt.prewarp_rad_s = a.prewarp_rad_s;
  if ((u_val == nullptr) != (y_val == nullptr)) {
    throw std::invalid_argument("identify: validation needs both u and y");
  }
  Identification id;
  PolynomialFit& fit = id.fit;
  if (a.method == "armax") {
    ArmaxOptions opt;
    opt.na = o[0];
    opt.nb = o[1];
    opt.nc = o[2];
    opt.nk = o[3];
    opt.max_iterations = a.max_iterations;
    opt.subspace_start = a.subspace_start;
    opt.stop_requested = a.stop_requested;
    fit = fit_armax(u, y, ts, opt);
  } else if (a.method == "oe") {
    OeOptions opt;
    opt.nb = o[0];
    opt.nf = o[1];
    opt.nk = o[2];
    opt.max_iterations = a.max_iterations;
    opt.subspace_start = a.subspace_start;
    opt.stop_requested = a.stop_requested;
    fit = fit_oe(u, y, ts, opt);
  } else {
    ArxOptions opt;
    opt.na = o[0];
    opt.nb = o[1];
    opt.nk = o[2];
    if (a.method == "rls") {
      RlsOptions r;
      r.forgetting_factor = a.forgetting_factor;
      r.initial_covariance = 1e8;
      fit = fit_arx_rls(u, y, ts, opt, r);
    } else {
      fit = fit_arx(u, y, ts, opt);
    }
  }
  if (u_val) {
    ValidationOptions vo;
    vo.initial_condition = a.validation_initial_condition;
    attach_validation(fit, *u_val, *y_val, vo);
  }
  try {
    id.continuous = to_continuous(fit.model, copt);
  } catch (const std::exception& e) {
    fit.report.warnings.push_back(std::string("no continuous model: ") + e.what());
  }
  return id;
}

datasets::ModelFile polynomial_model_file(const Identification& id, const IdentifyOptions& a) {
  const PolynomialFit& fit = id.fit;
  const PolynomialModel& m = fit.model;
  const FitReport& r = fit.report;
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kPolynomial;
  f.method = r.method;
  f.structure = r.structure;
  f.sample_period_s = m.sample_period_s;
  f.polynomial = m;
  f.continuous_method = a.continuous;
  f.prewarp_rad_s = a.prewarp_rad_s;
  const Fit& best = r.validation_simulation_fit ? *r.validation_simulation_fit : r.simulation_fit;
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
  // The correlations complete the covariance (ident/uncertainty.hpp: the Bode band, pole and
  // zero ellipses and design --uncertainty need the whole of it, not its diagonal).
  const Eigen::Index np = f.estimate.values.size();
  if (undetermined == 0 && np > 0 && f.estimate.standard_deviations.size() == np &&
      fit.covariance.rows() == np && fit.covariance.cols() == np && fit.covariance.allFinite() &&
      (f.estimate.standard_deviations.array() > 0.0).all()) {
    const Eigen::VectorXd inv = f.estimate.standard_deviations.cwiseInverse();
    Eigen::MatrixXd r = inv.asDiagonal() * fit.covariance * inv.asDiagonal();
    r = 0.5 * (r + r.transpose()).eval();
    r.diagonal().setOnes();
    f.estimate.correlations = r;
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
                   to_string(r.validation_simulation_fit->initial_condition));
  }
  if (r.validation_prediction_fit) {
    d.emplace_back("validation_prediction_fit_percent", r.validation_prediction_fit->percent);
    d.emplace_back("validation_prediction_fit_kind", r.validation_prediction_fit->label());
  }
  if (r.prediction_fit) d.emplace_back("prediction_fit_percent", r.prediction_fit->percent);
  d.emplace_back("estimation_fit_percent", r.simulation_fit.percent);
  d.emplace_back("termination", to_string(r.termination));
  d.emplace_back("iterations", static_cast<double>(r.iterations));
  d.emplace_back("loss", r.loss);
  d.emplace_back("aic", r.aic);
  d.emplace_back("bic", r.bic);
  d.emplace_back("fpe", r.fpe);
  if (r.residuals)
    d.emplace_back("residuals_white", std::string(r.residuals->white ? "yes" : "no"));
  if (id.continuous) {
    const ContinuousModel& c = *id.continuous;
    d.emplace_back("continuous_method", c.method);
    d.emplace_back("continuous_num", Eigen::MatrixXd(c.tf.num.transpose()));
    d.emplace_back("continuous_den", Eigen::MatrixXd(c.tf.den.transpose()));
    d.emplace_back("continuous_poles", datasets::complex_rows(c.poles));  // rows: real, imaginary
    d.emplace_back("continuous_zeros", datasets::complex_rows(c.zeros));
    Eigen::MatrixXd flags(c.zeros.size(), 2);
    for (Eigen::Index i = 0; i < c.zeros.size(); ++i) {
      flags(i, 0) = c.non_minimum_phase[static_cast<std::size_t>(i)] ? 1.0 : 0.0;
      flags(i, 1) = c.discretization_artifact[static_cast<std::size_t>(i)] ? 1.0 : 0.0;
    }
    d.emplace_back("continuous_zero_flags_nmp_artifact", flags);
  }
  return f;
}

void attach_joint_loop(datasets::ModelFile& f, const std::string& input,
                       const datasets::Dataset& data, const std::string& log) {
  if (input != datasets::columns::kJointReference) return;
  std::optional<model::JointPdGains> loop;
  try {
    loop = datasets::recorded_joint_loop(data.metadata);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(log + ": " + e.what());
  }
  if (loop) {
    f.joint_loop = *loop;
  } else {
    f.warnings.insert(f.warnings.begin(),
                      "the log records no joint-PD gains: `flexid design inversion "
                      "--joint-input` will need --joint-kp and --joint-kv");
  }
}

}  // namespace flexid::ident
