// Argument checks of the polynomial fits and their reports (fit statistics, covariance, warnings).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include "flexid/ident/pem.hpp"
#include "flexid/model/polynomial.hpp"
#include "pem_internal.hpp"

namespace flexid::ident {
namespace {

using Eigen::VectorXd;

}  // namespace

namespace detail {

// Numbers in messages: three significant digits at any scale (std::to_string prints a relative
// cost decrease of 1e-12 as "0.000000").
std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

void check_signals(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y,
                   double ts, const char* who) {
  if (u.size() != y.size()) {
    throw std::invalid_argument(std::string(who) + ": input has " + std::to_string(u.size()) +
                                " samples, output " + std::to_string(y.size()));
  }
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    throw std::invalid_argument(std::string(who) + ": sample period must be > 0 s, got " +
                                std::to_string(ts));
  }
  for (Eigen::Index t = 0; t < u.size(); ++t) {
    if (!std::isfinite(u(t)) || !std::isfinite(y(t))) {
      throw std::invalid_argument(std::string(who) + ": non-finite " +
                                  (std::isfinite(u(t)) ? "output" : "input") + " at sample " +
                                  std::to_string(t));
    }
  }
  if (u.size() > 0 && (u.array() == u(0)).all()) {
    throw std::invalid_argument(std::string(who) +
                                ": the input is constant: no excitation, B cannot be identified");
  }
  if (y.size() > 0 && (y.array() == y(0)).all()) {
    throw std::invalid_argument(std::string(who) + ": the output is constant");
  }
}

void check_orders(int na, int nb, int nc, int nf, int nk, const char* who) {
  if (na < 0 || nb < 1 || nc < 0 || nf < 0 || nk < 0) {
    throw std::invalid_argument(std::string(who) + ": orders must satisfy na >= 0, nb >= 1, " +
                                "nc >= 0, nf >= 0, nk >= 0 (got na " + std::to_string(na) +
                                ", nb " + std::to_string(nb) + ", nc " + std::to_string(nc) +
                                ", nf " + std::to_string(nf) + ", nk " + std::to_string(nk) + ")");
  }
}

void check_samples(Eigen::Index n, int t0, int d, const char* who) {
  // At least twice as many equations as parameters, and 10 more.
  if (n - t0 < 2 * d + 10) {
    throw std::invalid_argument(std::string(who) + ": " + std::to_string(n) +
                                " samples are too few for " + std::to_string(d) +
                                " parameters with a start-up of " + std::to_string(t0) +
                                " samples (need at least " + std::to_string(t0 + 2 * d + 10) + ")");
  }
}

PolynomialModel make_structure(int na, int nb, int nc, int nf, int nk, double ts) {
  PolynomialModel m;
  m.a = VectorXd::Zero(na + 1);
  m.a(0) = 1.0;
  m.b = VectorXd::Zero(nk + nb);
  m.c = VectorXd::Zero(nc + 1);
  m.c(0) = 1.0;
  m.f = VectorXd::Zero(nf + 1);
  m.f(0) = 1.0;
  m.nk = nk;
  m.sample_period_s = ts;
  return m;
}

/// Everything a report holds that depends only on the final model and the data.
void finish_report(PolynomialFit& fit, const Eigen::Ref<const VectorXd>& u,
                   const Eigen::Ref<const VectorXd>& y, int t0, const Information* info,
                   bool residual_tests, const ResidualTestOptions& ro) {
  FitReport& r = fit.report;
  const PolynomialModel& m = fit.model;
  r.structure = m.structure();
  const int d = m.parameter_count();
  const int ns = static_cast<int>(y.size()) - t0;
  r.samples = ns;
  r.parameters = d;
  // One filter pass gives the one-step errors (in the form that keeps the digits at 1 kHz) and,
  // from them, the one-step prediction. The signal-length temporaries are the thread's
  // SignalScratch, kept between fits.
  SignalScratch& scratch = SignalScratch::for_this_thread();
  VectorXd &e_all = scratch.report_e, &yhat1 = scratch.report_yhat, &ysim = scratch.report_sim;
  prediction_errors_into(m, u, y, e_all, scratch.work);
  yhat1.resize(y.size());
  yhat1 = y - e_all;
  const auto e = e_all.tail(ns);
  const double sse = e.squaredNorm();
  r.final_cost = 0.5 * sse;
  r.loss = sse / ns;
  const double lv = std::log(std::max(r.loss, std::numeric_limits<double>::min()));
  r.aic = ns * lv + 2.0 * d;
  r.bic = ns * lv + d * std::log(static_cast<double>(ns));
  r.fpe = r.loss * (1.0 + static_cast<double>(d) / ns) / (1.0 - static_cast<double>(d) / ns);
  fit.noise_variance = sse / std::max(1, ns - d);
  if (info && info->gram.rows() == d) {
    fit.covariance = covariance_from_information(*info, fit.noise_variance);
    fit.standard_deviations = fit.covariance.diagonal().cwiseSqrt();
    const double rc = scaled_rcond(info->gram);
    if (rc < 1e-12) {
      r.warnings.push_back(
          "poor excitation: the information matrix is (nearly) singular "
          "(reciprocal condition " +
          number(rc) + "); parameters are not all identifiable from these data");
    }
  }
  r.prediction_fit = Fit{fit_percent(y.tail(ns), yhat1.tail(ns)), 1};
  simulate_into(m, u, ysim);
  r.simulation_fit = {fit_percent(y.tail(ns), ysim.tail(ns)), 0};
  if (residual_tests) {
    ResidualTestOptions o = ro;
    o.max_lag = std::min(o.max_lag, std::max(1, (ns - 10) / 2));
    r.residuals = residual_test(e, u.tail(ns), o);
  }
  add_model_warnings(input_transfer_function(m), r.warnings);
  if (m.nc() > 0 && max_root_modulus(m.c) > 0.999) {
    r.warnings.push_back("noise polynomial C has a root on the unit circle");
  }
  scratch.release_if_large();  // u and y may be the scratch's own copies: not used below
}

/// Indices of the best entries by each criterion.
void pick_best(OrderScan& scan) {
  for (int i = 0; i < static_cast<int>(scan.entries.size()); ++i) {
    const auto& e = scan.entries[i];
    if (scan.best_aic < 0 || e.aic < scan.entries[scan.best_aic].aic) scan.best_aic = i;
    if (scan.best_bic < 0 || e.bic < scan.entries[scan.best_bic].bic) scan.best_bic = i;
    if (scan.best_fpe < 0 || e.fpe < scan.entries[scan.best_fpe].fpe) scan.best_fpe = i;
  }
}

}  // namespace detail

void attach_validation(PolynomialFit& fit, const Eigen::Ref<const VectorXd>& u,
                       const Eigen::Ref<const VectorXd>& y, const ValidationOptions& options) {
  const Validation v = validate(fit.model, u, y, options);
  fit.report.validation_simulation_fit = v.simulation;
  fit.report.validation_prediction_fit = v.prediction;
  fit.report.validation_residuals = v.residuals;
  for (const auto& w : v.warnings) fit.report.warnings.push_back("validation: " + w);
}

}  // namespace flexid::ident
