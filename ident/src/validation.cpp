#include "flexid/ident/validation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "flexid/model/lsim.hpp"
#include "flexid/model/polynomial.hpp"

namespace flexid::ident {
namespace {

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

/// "97.50% simulation, x0 estimated; 99.10% 1-step prediction, x0 estimated" (both reports).
std::string fit_line(const Fit& first, const std::optional<Fit>& second) {
  std::string s = fmt("%.2f", first.percent) + "% " + first.label();
  if (second) s += "; " + fmt("%.2f", second->percent) + "% " + second->label();
  return s;
}

/// out[k - k_lo] = sum_t (x(t) - mx) (y(t + k) - my) over the t where both exist, for
/// k = k_lo..k_hi (the unnormalized lagged products of the residual tests). Summed block by block
/// of kBlock samples, every lag of a block while its two windows sit in L1, with the means taken
/// off inside the block: one pass over each signal and no signal-length copy. The lag-by-lag
/// form (one dot product of two centered copies per lag) streamed both signals once per lag and
/// faulted in two fresh copies per call: 1.7 ms of a 4.4 ms ARX fit at 64 k samples.
void centered_lagged_products(const Eigen::Ref<const Eigen::VectorXd>& x, double mx,
                              const Eigen::Ref<const Eigen::VectorXd>& y, double my, int k_lo,
                              int k_hi, double* out) {
  constexpr Eigen::Index kBlock = 512;
  const Eigen::Index n = x.size(), span = k_hi - k_lo;
  std::fill(out, out + span + 1, 0.0);
  Eigen::VectorXd xb(kBlock), yb(kBlock + span);
  for (Eigen::Index b = 0; b < n; b += kBlock) {
    const Eigen::Index len = std::min(kBlock, n - b);
    xb.head(len) = x.segment(b, len).array() - mx;
    // y's window for this block: y(b + k_lo) .. y(b + len - 1 + k_hi), clipped to 0..n-1.
    const Eigen::Index y_first = b + k_lo;
    const Eigen::Index lo = std::max<Eigen::Index>(0, y_first);
    const Eigen::Index hi = std::min<Eigen::Index>(n, b + len + k_hi);
    if (hi > lo) yb.segment(lo - y_first, hi - lo) = y.segment(lo, hi - lo).array() - my;
    for (int k = k_lo; k <= k_hi; ++k) {
      // t in [b, b + len) with 0 <= t + k < n.
      const Eigen::Index t0 = std::max<Eigen::Index>(b, -k);
      const Eigen::Index t1 = std::min<Eigen::Index>(b + len, n - k);
      if (t1 <= t0) continue;
      out[k - k_lo] += xb.segment(t0 - b, t1 - t0).dot(yb.segment(t0 + k - y_first, t1 - t0));
    }
  }
}

}  // namespace

std::string to_string(InitialCondition ic) {
  return ic == InitialCondition::kEstimate ? "estimate" : "zero";
}

std::string Fit::label() const {
  const std::string what =
      horizon == 0 ? std::string("simulation") : std::to_string(horizon) + "-step prediction";
  return initial_condition == InitialCondition::kEstimate ? what + ", x0 estimated" : what;
}

double fit_percent(const Eigen::Ref<const Eigen::VectorXd>& y,
                   const Eigen::Ref<const Eigen::VectorXd>& yhat) {
  if (y.size() != yhat.size()) {
    throw std::invalid_argument("fit_percent: y has " + std::to_string(y.size()) +
                                " samples, yhat " + std::to_string(yhat.size()));
  }
  if (y.size() < 2) throw std::invalid_argument("fit_percent: needs at least 2 samples");
  if (!y.allFinite()) throw std::invalid_argument("fit_percent: y is not finite");
  const double spread = (y.array() - y.mean()).matrix().norm();
  if (!(spread > 0.0)) throw std::invalid_argument("fit_percent: y is constant (fit undefined)");
  if (!yhat.allFinite()) return -std::numeric_limits<double>::infinity();
  return 100.0 * (1.0 - (y - yhat).norm() / spread);
}

double normal_quantile(double p) {
  if (!(p > 0.0 && p < 1.0)) throw std::invalid_argument("normal_quantile: p must be in (0, 1)");
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  const double plow = 0.02425;
  if (p < plow) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - plow) return -normal_quantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

double chi_square_quantile(double p, int dof) {
  if (dof < 1) throw std::invalid_argument("chi_square_quantile: dof must be >= 1");
  const double z = normal_quantile(p), k = dof;
  const double t = 1.0 - 2.0 / (9.0 * k) + z * std::sqrt(2.0 / (9.0 * k));
  return k * t * t * t;
}

ResidualTest residual_test(const Eigen::Ref<const Eigen::VectorXd>& e_all,
                           const Eigen::Ref<const Eigen::VectorXd>& u_all,
                           const ResidualTestOptions& o) {
  if (o.max_lag < 1) throw std::invalid_argument("residual_test: max_lag must be >= 1");
  if (!(o.confidence > 0.0 && o.confidence < 1.0)) {
    throw std::invalid_argument("residual_test: confidence must be in (0, 1)");
  }
  const Eigen::Index skip = std::max(0, o.skip_samples);
  if (u_all.size() != 0 && u_all.size() != e_all.size()) {
    throw std::invalid_argument("residual_test: input and residuals have different lengths");
  }
  const Eigen::Index n = e_all.size() - skip;
  if (n < 2 * o.max_lag + 10) {
    throw std::invalid_argument("residual_test: " + std::to_string(n) +
                                " samples are too few for max_lag " + std::to_string(o.max_lag));
  }
  if (!e_all.allFinite() || !u_all.allFinite()) {
    throw std::invalid_argument("residual_test: non-finite residuals or input");
  }
  ResidualTest r;
  r.samples = static_cast<int>(n);
  r.max_lag = o.max_lag;
  r.confidence = o.confidence;
  const auto e = e_all.tail(n);
  const double me = e.mean();
  const int m = o.max_lag;
  r.bound = normal_quantile(0.5 + o.confidence / 2.0) / std::sqrt(static_cast<double>(n));
  r.autocorrelation.resize(m + 1);
  centered_lagged_products(e, me, e, me, 0, m, r.autocorrelation.data());
  const double ee = r.autocorrelation(0);
  for (int k = 0; k <= m; ++k) {
    r.autocorrelation(k) = ee > 0.0 ? r.autocorrelation(k) / ee : (k == 0 ? 1.0 : 0.0);
  }
  double q = 0.0;
  for (int k = 1; k <= m; ++k) {
    const double rk = r.autocorrelation(k);
    q += rk * rk / static_cast<double>(n - k);
    if (std::abs(rk) > r.bound) ++r.autocorrelation_violations;
  }
  r.ljung_box_statistic = static_cast<double>(n) * (n + 2.0) * q;
  r.ljung_box_threshold = chi_square_quantile(o.confidence, m);
  r.white = r.ljung_box_statistic <= r.ljung_box_threshold;
  if (u_all.size() != 0) {
    const auto u = u_all.tail(n);
    const double mu = u.mean();
    const double uu = (u.array() - mu).matrix().squaredNorm();
    r.cross_correlation.resize(2 * m + 1);
    // r_ue(k) = sum_t u(t) e(t + k), k = -m..m.
    centered_lagged_products(u, mu, e, me, -m, m, r.cross_correlation.data());
    const double scale = std::sqrt(uu * ee);
    double s = 0.0;
    for (int k = -m; k <= m; ++k) {
      const double v = scale > 0.0 ? r.cross_correlation(k + m) / scale : 0.0;
      r.cross_correlation(k + m) = v;
      s += v * v;
      if (std::abs(v) > r.bound) ++r.cross_correlation_violations;
    }
    r.cross_statistic = static_cast<double>(n) * s;
    r.cross_threshold = chi_square_quantile(o.confidence, 2 * m + 1);
    r.independent = r.cross_statistic <= r.cross_threshold;
  }
  return r;
}

std::string ResidualTest::brief() const {
  std::ostringstream os;
  os << "residuals " << (white ? "white" : "NOT white") << " (Ljung-Box "
     << fmt("%.1f", ljung_box_statistic) << " vs " << fmt("%.1f", ljung_box_threshold) << ", "
     << autocorrelation_violations << "/" << max_lag << " lags outside "
     << fmt("%.0f", confidence * 100) << "% bounds)";
  if (cross_correlation.size()) {
    os << ", input-residual " << (independent ? "uncorrelated" : "CORRELATED") << " ("
       << cross_correlation_violations << "/" << cross_correlation.size() << " lags outside)";
  }
  return os.str();
}

std::string to_string(Termination t) {
  switch (t) {
    case Termination::kConverged:
      return "converged";
    case Termination::kMaxIterations:
      return "max iterations";
    case Termination::kNoProgress:
      return "no progress";
    case Termination::kDirect:
      return "direct";
    case Termination::kFailed:
      return "failed";
    case Termination::kInterrupted:
      return "interrupted";
  }
  return "?";
}

std::string FitReport::brief() const {
  std::ostringstream os;
  os << method << " " << structure << ": " << to_string(termination);
  if (termination != Termination::kDirect) os << " after " << iterations << " iterations";
  os << ", cost " << fmt("%.6g", initial_cost) << " -> " << fmt("%.6g", final_cost) << ", fit ";
  if (prediction_fit) {
    os << fmt("%.2f", prediction_fit->percent) << "% (" << prediction_fit->label() << "), ";
  }
  os << fmt("%.2f", simulation_fit.percent) << "% (" << simulation_fit.label() << ")";
  if (validation_simulation_fit) {
    os << ", validation " << fmt("%.2f", validation_simulation_fit->percent) << "% ("
       << validation_simulation_fit->label() << ")";
  }
  if (residuals) os << ", residuals " << (residuals->white ? "white" : "not white");
  if (!warnings.empty()) os << ", " << warnings.size() << " warning(s)";
  return os.str();
}

std::string FitReport::full_report() const {
  std::ostringstream os;
  os << "method       " << method << "\n";
  os << "structure    " << structure << " (" << parameters << " parameters, " << samples
     << " samples)\n";
  os << "termination  " << to_string(termination) << (message.empty() ? "" : ": " + message)
     << "\n";
  os << "iterations   " << iterations << "\n";
  os << "cost         " << fmt("%.9g", initial_cost) << " -> " << fmt("%.9g", final_cost) << "\n";
  os << "loss         " << fmt("%.6g", loss) << "  AIC " << fmt("%.6g", aic) << "  BIC "
     << fmt("%.6g", bic) << "  FPE " << fmt("%.6g", fpe) << "\n";
  os << "fit (estimation data)  ";
  if (prediction_fit) {
    os << fmt("%.2f", prediction_fit->percent) << "% " << prediction_fit->label() << ", ";
  }
  os << fmt("%.2f", simulation_fit.percent) << "% " << simulation_fit.label() << "\n";
  if (residuals) os << "estimation   " << residuals->brief() << "\n";
  if (validation_simulation_fit) {
    os << "fit (validation data)  "
       << fit_line(*validation_simulation_fit, validation_prediction_fit) << "\n";
  }
  if (validation_residuals) os << "validation   " << validation_residuals->brief() << "\n";
  for (const auto& w : warnings) os << "warning: " << w << "\n";
  return os.str();
}

void add_model_warnings(const model::TransferFunction& g, std::vector<std::string>& warnings,
                        double cancel_tolerance) {
  const Eigen::VectorXcd p = g.poles(), z = g.zeros();
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    if (std::abs(p(i)) >= 1.0) {
      warnings.push_back("unstable model: pole at z = " + fmt("%.6g", p(i).real()) +
                         (p(i).imag() != 0.0 ? fmt("%+.6gj", p(i).imag()) : "") +
                         " (|z| = " + fmt("%.6g", std::abs(p(i))) + ")");
    }
  }
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    if (p(i).imag() < 0.0) continue;
    for (Eigen::Index j = 0; j < z.size(); ++j) {
      if (std::abs(p(i) - z(j)) <= cancel_tolerance * std::max(1e-3, std::abs(p(i)))) {
        warnings.push_back("near-cancelling pole/zero pair at z = " + fmt("%.6g", p(i).real()) +
                           (p(i).imag() != 0.0 ? fmt("%+.6gj", p(i).imag()) : "") +
                           ": the order may be too high");
        break;
      }
    }
  }
}

namespace {

/// zero + basis x0 with x0 = argmin ||y - zero - basis x0|| (column-scaled complete orthogonal
/// decomposition: the minimum-norm x0 when columns are dependent).
InitialStateFit fit_free_response(const Eigen::VectorXd& zero, Eigen::MatrixXd basis,
                                  const Eigen::Ref<const Eigen::VectorXd>& y) {
  InitialStateFit f;
  f.x0 = Eigen::VectorXd::Zero(basis.cols());
  f.response = zero;
  if (basis.cols() == 0) return f;
  if (!basis.allFinite() || !zero.allFinite()) return f;  // unstable model: free response overflows
  Eigen::VectorXd scale = basis.colwise().norm().transpose();
  for (Eigen::Index j = 0; j < scale.size(); ++j) scale(j) = scale(j) > 0.0 ? 1.0 / scale(j) : 0.0;
  basis *= scale.asDiagonal();
  // Relative to the largest |R_ii| of unit columns: directions below this move the response
  // by less than rounding of the data would; leaving them out keeps x0 from blowing up. Set
  // before the decomposition: the complete orthogonal factor is built for the rank the threshold
  // gives at compute() (set after, rank() and solve() disagree and solve() reads past the part
  // it built).
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(basis.rows(), basis.cols());
  cod.setThreshold(1e-10);
  cod.compute(basis);
  f.rank = static_cast<int>(cod.rank());
  const Eigen::VectorXd xs = cod.solve(y - zero);
  f.response = zero + basis * xs;
  f.x0 = scale.asDiagonal() * xs;
  return f;
}

void check_lengths(Eigen::Index u_rows, const Eigen::Ref<const Eigen::VectorXd>& y,
                   const char* who) {
  if (u_rows != y.size()) {
    throw std::invalid_argument(std::string(who) + ": input has " + std::to_string(u_rows) +
                                " samples, output " + std::to_string(y.size()));
  }
}

/// Checks of validation data shared by both validate() overloads; returns the residual-test
/// options with max_lag reduced for short data (and a warning saying so).
ResidualTestOptions check_validation_data(const Eigen::Ref<const Eigen::MatrixXd>& u,
                                          const Eigen::Ref<const Eigen::VectorXd>& y,
                                          int free_parameters, ResidualTestOptions ro,
                                          std::vector<std::string>& warnings) {
  check_lengths(u.rows(), y, "validate");
  const Eigen::Index n = y.size();
  for (Eigen::Index t = 0; t < n; ++t) {
    if (!std::isfinite(y(t)) || !u.row(t).allFinite()) {
      throw std::invalid_argument(std::string("validate: non-finite ") +
                                  (std::isfinite(y(t)) ? "input" : "output") + " at sample " +
                                  std::to_string(t));
    }
  }
  if (n > 0 && (y.array() == y(0)).all()) {
    throw std::invalid_argument("validate: the output is constant: the fit % is undefined");
  }
  // Enough samples that the residual tests have a few lags and an estimated start cannot
  // reproduce the data by itself.
  const Eigen::Index need = std::max<Eigen::Index>(ro.skip_samples + 12, 2 * free_parameters + 10);
  if (n < need) {
    throw std::invalid_argument("validate: " + std::to_string(n) +
                                " samples are too few to validate this model (need at least " +
                                std::to_string(need) + ")");
  }
  const int lags =
      static_cast<int>(std::min<Eigen::Index>(ro.max_lag, (n - ro.skip_samples - 10) / 2));
  if (lags < ro.max_lag) {
    warnings.push_back("short validation data: residual tests over " + std::to_string(lags) +
                       " lags instead of " + std::to_string(ro.max_lag));
    ro.max_lag = lags;
  }
  for (Eigen::Index j = 0; j < u.cols(); ++j) {
    if (n > 0 && (u.col(j).array() == u(0, j)).all()) {
      warnings.push_back(
          "the validation input is constant: the fit scores only the free "
          "response");
      break;
    }
  }
  return ro;
}

void note_rank(const InitialStateFit& f, std::vector<std::string>& warnings) {
  if (f.rank < f.x0.size()) {
    warnings.push_back("the data determine " + std::to_string(f.rank) + " of the " +
                       std::to_string(f.x0.size()) +
                       " initial states (minimum-norm estimate for the rest)");
  }
}

}  // namespace

InitialStateFit simulate_from_estimated_state(const model::LinearModel& m,
                                              const Eigen::Ref<const Eigen::MatrixXd>& u,
                                              const Eigen::Ref<const Eigen::VectorXd>& y) {
  if (m.is_continuous()) {
    throw std::invalid_argument("simulate_from_estimated_state: model must be discrete");
  }
  check_lengths(u.rows(), y, "simulate_from_estimated_state");
  if (u.cols() != m.inputs()) {
    throw std::invalid_argument("simulate_from_estimated_state: u has " + std::to_string(u.cols()) +
                                " columns for a model with " + std::to_string(m.inputs()) +
                                " inputs");
  }
  const Eigen::Index n = y.size();
  const int nx = m.states();
  // Free responses C A^t e_i, all states at once.
  Eigen::MatrixXd basis(n, nx);
  Eigen::MatrixXd x = Eigen::MatrixXd::Identity(nx, nx), next(nx, nx);
  const Eigen::RowVectorXd c = m.c().row(0);
  for (Eigen::Index t = 0; t < n; ++t) {
    basis.row(t).noalias() = c * x;
    next.noalias() = m.a() * x;
    x.swap(next);
  }
  return fit_free_response(model::lsim(m, u).y.col(0), std::move(basis), y);
}

InitialStateFit simulate_from_estimated_state(const PolynomialModel& m,
                                              const Eigen::Ref<const Eigen::VectorXd>& u,
                                              const Eigen::Ref<const Eigen::VectorXd>& y) {
  m.validate();
  check_lengths(u.size(), y, "simulate_from_estimated_state");
  return simulate_from_estimated_state(to_linear_model(m), u, y);
}

InitialStateFit predict_from_estimated_state(const PolynomialModel& m,
                                             const Eigen::Ref<const Eigen::VectorXd>& u,
                                             const Eigen::Ref<const Eigen::VectorXd>& y, int k) {
  m.validate();
  check_lengths(u.size(), y, "predict_from_estimated_state");
  const PredictorFilters p = predictor_filters(m, k);
  const Eigen::VectorXd zero = filter(p.num_u, p.den_u, u) + filter(p.num_y, p.den_y, y);
  // Unknown samples before t = 0 change the first max(deg num, deg den) outputs of a filter
  // num/den, so they add P/den delta with deg P below that. Over the common denominator
  // den_u = C F, the y branch's P_y/C is P_y F/(C F).
  const auto deg = [](const Eigen::VectorXd& v) { return static_cast<int>(v.size()) - 1; };
  const int count =
      std::max(std::max(deg(p.num_u), deg(p.den_u)), std::max(deg(p.num_y), deg(p.den_y)) + m.nf());
  const Eigen::Index n = y.size();
  Eigen::VectorXd impulse = Eigen::VectorXd::Zero(n);
  if (n > 0) impulse(0) = 1.0;
  const Eigen::VectorXd h = filter(Eigen::VectorXd::Ones(1), p.den_u, impulse);
  const int cols = static_cast<int>(std::min<Eigen::Index>(std::max(count, 0), n));
  Eigen::MatrixXd basis = Eigen::MatrixXd::Zero(n, cols);
  for (int j = 0; j < cols; ++j) basis.col(j).tail(n - j) = h.head(n - j);
  return fit_free_response(zero, std::move(basis), y);
}

Fit fit_at_horizon(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                   const Eigen::Ref<const Eigen::VectorXd>& y, int k, InitialCondition ic) {
  if (k < 0) throw std::invalid_argument("fit_at_horizon: horizon must be >= 0");
  Fit f;
  f.horizon = k;
  f.initial_condition = ic;
  if (ic == InitialCondition::kEstimate) {
    f.percent = fit_percent(y, k == 0 ? simulate_from_estimated_state(m, u, y).response
                                      : predict_from_estimated_state(m, u, y, k).response);
  } else {
    f.percent = fit_percent(y, k == 0 ? simulate(m, u) : predict(m, u, y, k));
  }
  return f;
}

Validation validate(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                    const Eigen::Ref<const Eigen::VectorXd>& y, const ValidationOptions& o) {
  m.validate();
  if (o.horizon < 1) {
    throw std::invalid_argument("validate: prediction horizon must be >= 1, got " +
                                std::to_string(o.horizon));
  }
  if (o.horizon >= y.size()) {
    // k steps ahead of data that end before k: every "prediction" is the start-up, and the fit
    // read 100 %.
    throw std::invalid_argument("validate: prediction horizon k = " + std::to_string(o.horizon) +
                                " must be below the " + std::to_string(y.size()) +
                                " samples validated");
  }
  Validation v;
  v.initial_condition = o.initial_condition;
  ResidualTestOptions ro = o.residual_options;
  // A zero-started predictor has a start-up transient: skip the regressor start-up and the
  // transient of its filters 1/(C F) (decayed to 1e-3). Kept with an estimated start too,
  // whose first samples are fitted by the initial condition.
  const double rho = std::max(max_root_modulus(m.c), max_root_modulus(m.f));
  int transient =
      rho > 0.0 ? static_cast<int>(std::ceil(std::log(1e-3) / std::log(std::min(rho, 0.9999)))) : 0;
  transient = std::min<int>(transient, static_cast<int>(y.size() / 10));
  ro.skip_samples = std::max({ro.skip_samples, m.na(), m.nb() + m.nk, m.nc(), m.nf()}) + transient;
  const int states = std::max(m.na() + m.nf(), m.nk + m.nb() - 1);
  ro = check_validation_data(u, y, states, ro, v.warnings);
  Eigen::VectorXd one_step;
  if (o.initial_condition == InitialCondition::kEstimate) {
    InitialStateFit s = simulate_from_estimated_state(m, u, y);
    note_rank(s, v.warnings);
    v.simulated = std::move(s.response);
    v.x0 = std::move(s.x0);
    v.predicted = predict_from_estimated_state(m, u, y, o.horizon).response;
    one_step = o.horizon == 1 ? v.predicted : predict_from_estimated_state(m, u, y, 1).response;
  } else {
    v.simulated = simulate(m, u);
    v.predicted = predict(m, u, y, o.horizon);
    one_step = o.horizon == 1 ? v.predicted : predict(m, u, y, 1);
  }
  v.simulation = {fit_percent(y, v.simulated), 0, o.initial_condition};
  v.prediction = {fit_percent(y, v.predicted), o.horizon, o.initial_condition};
  v.residuals = residual_test(y - one_step, u, ro);
  return v;
}

Validation validate(const model::LinearModel& m, const Eigen::Ref<const Eigen::MatrixXd>& u,
                    const Eigen::Ref<const Eigen::VectorXd>& y, const ValidationOptions& o) {
  if (m.is_continuous()) throw std::invalid_argument("validate: model must be discrete");
  if (u.cols() != m.inputs()) {
    throw std::invalid_argument("validate: u must be samples x " + std::to_string(m.inputs()));
  }
  Validation v;
  v.initial_condition = o.initial_condition;
  const ResidualTestOptions ro =
      check_validation_data(u, y, m.states(), o.residual_options, v.warnings);
  if (o.initial_condition == InitialCondition::kEstimate) {
    InitialStateFit s = simulate_from_estimated_state(m, u, y);
    note_rank(s, v.warnings);
    v.simulated = std::move(s.response);
    v.x0 = std::move(s.x0);
  } else {
    v.simulated = model::lsim(m, u).y.col(0);
  }
  v.predicted = v.simulated;
  v.simulation = {fit_percent(y, v.simulated), 0, o.initial_condition};
  v.prediction = v.simulation;
  v.residuals = residual_test(y - v.simulated, u.col(0), ro);
  return v;
}

std::string Validation::report() const {
  std::ostringstream os;
  const std::optional<Fit> second =
      prediction.horizon != simulation.horizon ? std::optional<Fit>(prediction) : std::nullopt;
  os << "fit          " << fit_line(simulation, second) << "\n";
  os << "initial      " << to_string(initial_condition);
  if (x0.size()) {
    os << " (x0 =";
    for (Eigen::Index i = 0; i < x0.size(); ++i) os << " " << fmt("%.6g", x0(i));
    os << ")";
  }
  os << "\n";
  os << "residuals    " << residuals.brief() << "\n";
  for (const auto& w : warnings) os << "warning: " << w << "\n";
  return os.str();
}

}  // namespace flexid::ident
