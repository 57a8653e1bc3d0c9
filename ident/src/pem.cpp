#include "flexid/ident/pem.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

namespace flexid::ident {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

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

/// Columns sign * x(t - lag - i), i = 0..count-1, of a Jacobian or regressor matrix (the lag
/// basis, in which the coefficients of A, B, C, F are written).
/// One group of regressor columns: count differences of a signal, lagged. Built on a vector's
/// address, the block follows it (iterations refill and resize the filtered signals); built on
/// a view (ARX on the caller's data, not copied), it keeps that view, which must outlive it.
struct Block {
  Block(const VectorXd* signal, int lag_, int count_, double sign_)
      : owner(signal), lag(lag_), count(count_), sign(sign_) {}
  Block(const Eigen::Ref<const VectorXd>& signal, int lag_, int count_, double sign_)
      : data(signal.data()), size(signal.size()), lag(lag_), count(count_), sign(sign_) {}
  Eigen::Map<const VectorXd> x() const {
    return owner ? Eigen::Map<const VectorXd>(owner->data(), owner->size())
                 : Eigen::Map<const VectorXd>(data, size);
  }
  const VectorXd* owner = nullptr;
  const double* data = nullptr;
  Eigen::Index size = 0;
  int lag;
  int count;
  double sign;
};

int total_columns(const std::vector<Block>& blocks) {
  int d = 0;
  for (const auto& b : blocks) d += b.count;
  return d;
}

// Every estimate is computed in the difference basis, never in the lag basis. At 1 kHz every
// pole of a flexible arm sits near z = 1, so the lagged regressors x(t-1), ..., x(t-n) are
// nearly equal: the column-scaled Jacobian of an ARMAX(6,6,6) of the IST joint loop has
// condition ~2e12 (J^T J: ~1e24, numerically singular, and Gauss-Newton crawls to a point 20 %
// above the noise floor). The same space is spanned by the differences (Delta^k x)(t - lag),
// Delta = 1 - q^-1 (the delta operator of fast-sampling identification, Middleton & Goodwin),
// with condition ~2e5. Column k of a block in that basis is the lag-basis J times M, with
// M(j, k) = (-1)^j binom(k, j), so the lag coefficients are theta = M alpha; M is unit upper
// triangular up to signs, hence exactly invertible.

/// Block-diagonal M for blocks of these sizes.
MatrixXd difference_basis(const std::vector<Block>& blocks) {
  const int d = total_columns(blocks);
  MatrixXd m = MatrixXd::Zero(d, d);
  int o = 0;
  for (const auto& b : blocks) {
    for (int k = 0; k < b.count; ++k) {
      double c = 1.0;  // (-1)^j binom(k, j)
      for (int j = 0; j <= k; ++j) {
        m(o + j, o + k) = c;
        c = -c * (k - j) / (j + 1);
      }
    }
    o += b.count;
  }
  return m;
}

/// J (rows t0..N-1) in the difference basis, into `j` (resized only when its shape changes, so
/// iterations reuse it); `work` holds the signal being differenced. Samples before 0 are zero,
/// as in the lag basis; every block needs t0 >= lag + count - 1 (no sample before 0 is read).
void difference_jacobian(const std::vector<Block>& blocks, int t0, MatrixXd& j, VectorXd& work) {
  const Eigen::Index n = blocks.empty() ? 0 : blocks.front().x().size(), rows = n - t0;
  const int d = total_columns(blocks);
  if (j.rows() != rows || j.cols() != d) j.resize(rows, d);
  int c = 0;
  for (const auto& b : blocks) {
    if (b.count == 0) continue;
    work = b.x();
    for (int k = 0; k < b.count; ++k) {
      j.col(c + k) = b.sign * work.segment(t0 - b.lag, rows);
      for (Eigen::Index i = n - 1; i >= 1; --i) work(i) -= work(i - 1);  // Delta, in place
    }
    c += b.count;
  }
}

/// J^T J and J^T r of the difference-basis J (rows t0..N-1; r has N - t0 entries) without
/// forming J: it is built and multiplied out kRows rows at a time in `chunk`, each block's
/// differences taken on a window of its signal in `window`. Both are reused across calls, so an
/// iteration touches no new memory (a whole 64k x 16 J would be 8 MB of fresh pages per fit).
struct NormalEquationsWorkspace {
  /// Rows per chunk. A chunk kept under 96 KiB (below glibc's mmap threshold; 1024 rows at 12
  /// columns) was tried: fit_arx at 64 k samples took 8.9 ms against 3.1 ms at 2048 rows, but
  /// under the default allocator, whose timings swing as much from run to run
  /// (docs/benchmarks.md), so nothing was shown either way; 2048 was kept.
  static constexpr Eigen::Index kRows = 2048;
  MatrixXd chunk;
  VectorXd window;
};

void difference_normal_equations(const std::vector<Block>& blocks, int t0,
                                 const Eigen::Ref<const VectorXd>& r, MatrixXd& gram,
                                 VectorXd& grad, NormalEquationsWorkspace& ws) {
  const Eigen::Index n = blocks.empty() ? 0 : blocks.front().x().size(), rows = n - t0;
  const int d = total_columns(blocks);
  gram.setZero(d, d);
  grad.setZero(d);
  const Eigen::Index chunk_rows = NormalEquationsWorkspace::kRows;
  for (Eigen::Index first = 0; first < rows; first += chunk_rows) {
    const Eigen::Index m = std::min(chunk_rows, rows - first);
    if (ws.chunk.rows() < m || ws.chunk.cols() != d) ws.chunk.resize(chunk_rows, d);
    int c = 0;
    for (const auto& b : blocks) {
      if (b.count == 0) continue;
      // Rows first..first+m-1 are samples t = t0 + first + i; column k is (Delta^k x)(t - lag),
      // which reads x back to t - lag - (count - 1) >= 0.
      const Eigen::Index lead = b.count - 1, start = t0 + first - b.lag - lead;
      ws.window = b.x().segment(start, m + lead);
      for (int k = 0; k < b.count; ++k) {
        ws.chunk.col(c + k).head(m) = b.sign * ws.window.tail(m);
        if (k + 1 < b.count) {
          for (Eigen::Index i = m + lead - 1; i >= 1; --i) ws.window(i) -= ws.window(i - 1);
        }
      }
      c += b.count;
    }
    const auto j = ws.chunk.topRows(m);
    gram.selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
    grad.noalias() += j.transpose() * r.segment(first, m);
  }
  gram.triangularView<Eigen::StrictlyUpper>() = gram.transpose();
}

/// Solves (G + mu diag(G)) x = rhs with Jacobi scaling; false when not positive definite.
bool solve_scaled(const MatrixXd& g, const VectorXd& rhs, double mu, VectorXd& x) {
  const Eigen::Index d = g.rows();
  VectorXd scale(d);
  for (Eigen::Index i = 0; i < d; ++i) scale(i) = g(i, i) > 0.0 ? 1.0 / std::sqrt(g(i, i)) : 1.0;
  MatrixXd h = scale.asDiagonal() * g * scale.asDiagonal();
  h.diagonal().array() += mu;
  Eigen::LLT<MatrixXd> llt(h);
  if (llt.info() != Eigen::Success) return false;
  x = scale.asDiagonal() * llt.solve(scale.asDiagonal() * rhs);
  return x.allFinite();
}

/// Reciprocal condition estimate of the Jacobi-scaled Gram matrix (eigenvalue ratio).
double scaled_rcond(const MatrixXd& g) {
  const Eigen::Index d = g.rows();
  if (d == 0) return 1.0;
  VectorXd scale(d);
  for (Eigen::Index i = 0; i < d; ++i) scale(i) = g(i, i) > 0.0 ? 1.0 / std::sqrt(g(i, i)) : 1.0;
  const MatrixXd h = scale.asDiagonal() * g * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<MatrixXd> es(h, Eigen::EigenvaluesOnly);
  const double mx = es.eigenvalues().maxCoeff();
  return mx > 0.0 ? std::max(0.0, es.eigenvalues().minCoeff()) / mx : 0.0;
}

/// The information an estimate's covariance comes from: the Gram matrix of the difference-basis
/// Jacobian and the basis M (covariance of theta = M alpha: sigma^2 M G^-1 M^T).
struct Information {
  MatrixXd gram, basis;
};

/// sigma^2 M G^-1 M^T (scaled); infinity everywhere when G is singular.
MatrixXd covariance_from_information(const Information& info, double sigma2) {
  const MatrixXd& g = info.gram;
  const Eigen::Index d = g.rows();
  VectorXd scale(d);
  for (Eigen::Index i = 0; i < d; ++i) scale(i) = g(i, i) > 0.0 ? 1.0 / std::sqrt(g(i, i)) : 1.0;
  const MatrixXd h = scale.asDiagonal() * g * scale.asDiagonal();
  Eigen::LDLT<MatrixXd> ldlt(h);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 0.0).all()) {
    return MatrixXd::Constant(d, d, std::numeric_limits<double>::infinity());
  }
  const MatrixXd inv = ldlt.solve(MatrixXd::Identity(d, d));
  const MatrixXd w = info.basis * scale.asDiagonal();
  return sigma2 * w * inv * w.transpose();
}

VectorXd fir(const VectorXd& p, const VectorXd& x) { return filter(p, VectorXd::Ones(1), x); }

/// x_k / P for K signals at once, P monic (P(0) = 1), zero initial conditions: the K recursions
/// are independent, so interleaving them fills the pipeline that one recursion leaves waiting on
/// its previous sample (three cost little more than one).
template <std::size_t K>
void all_pole_filter(const VectorXd& p, const std::array<const VectorXd*, K>& in,
                     const std::array<VectorXd*, K>& out) {
  const Eigen::Index n = in[0]->size(), np = p.size();
  for (std::size_t k = 0; k < K; ++k) out[k]->resize(n);
  const double* a = p.data();
  std::array<const double*, K> x;
  std::array<double*, K> y;
  for (std::size_t k = 0; k < K; ++k) {
    x[k] = in[k]->data();
    y[k] = out[k]->data();
  }
  const Eigen::Index warm = std::min<Eigen::Index>(n, np - 1);
  for (Eigen::Index t = 0; t < warm; ++t) {
    for (std::size_t k = 0; k < K; ++k) {
      double acc = x[k][t];
      for (Eigen::Index j = t; j >= 1; --j) acc -= a[j] * y[k][t - j];
      y[k][t] = acc;
    }
  }
  for (Eigen::Index t = warm; t < n; ++t) {
    std::array<double, K> acc;
    for (std::size_t k = 0; k < K; ++k) acc[k] = x[k][t];
    for (Eigen::Index j = np - 1; j >= 1; --j) {
      for (std::size_t k = 0; k < K; ++k) acc[k] -= a[j] * y[k][t - j];
    }
    for (std::size_t k = 0; k < K; ++k) y[k][t] = acc[k];
  }
}

/// Least squares y(t0..N-1) ~ J theta for lag-basis blocks, by the normal equations of the
/// column-scaled difference-basis J (well enough conditioned there; a start needs no more); the
/// lag coefficients into `x`. Used for the starting values of the iterative fits.
bool difference_least_squares(const std::vector<Block>& blocks, const VectorXd& y, int t0,
                              VectorXd& x) {
  MatrixXd gram;
  VectorXd rhs, alpha;
  NormalEquationsWorkspace ws;
  difference_normal_equations(blocks, t0, y.tail(y.size() - t0), gram, rhs, ws);
  if (!solve_scaled(gram, rhs, 0.0, alpha) && !solve_scaled(gram, rhs, 1e-10, alpha)) return false;
  x = difference_basis(blocks) * alpha;
  return x.allFinite();
}

/// Size of a step in the metric of the parameter covariance sigma^2 G^-1: sqrt(d^T G d / sigma^2)
/// with sigma^2 = 2 cost / (N - d). Iterating on once steps are a small fraction of the
/// statistical uncertainty changes nothing that the data can tell apart.
double step_in_standard_deviations(const MatrixXd& gram, const VectorXd& step, double cost,
                                   Eigen::Index samples) {
  const double sigma2 = 2.0 * cost / std::max<Eigen::Index>(1, samples - step.size());
  if (!(sigma2 > 0.0)) return 0.0;
  return std::sqrt(std::max(0.0, step.dot(gram * step)) / sigma2);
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
  const VectorXd yhat1 = predict(m, u, y, 1);
  const VectorXd e = (y - yhat1).tail(ns);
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
  const VectorXd ysim = simulate(m, u);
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
}

struct LmTolerances {
  int max_iterations;
  double function_tolerance, parameter_tolerance, step_tolerance_sd;
};

/// Levenberg-Marquardt on 1/2 sum e^2 over `samples` equations with Gauss-Newton Gram matrix
/// and gradient, shared by ARMAX and OE, which differ only in how they evaluate and linearize:
///   project(theta&)          keeps a trial admissible (stable C or F);
///   trial(theta) -> cost     evaluates a trial point into the problem's trial buffers;
///   accept()                 makes the last trial the current point;
///   linearize(theta)         J^T J and J^T e at the current point into gram and grad.
/// On return theta, cost, gram are those of the final point; the outcome goes into the report.
template <class Project, class Trial, class Accept, class Linearize>
void levenberg_marquardt(VectorXd& theta, double& cost, const MatrixXd& gram, const VectorXd& grad,
                         const LmTolerances& o, Eigen::Index samples, FitReport& report,
                         Project project, Trial trial, Accept accept, Linearize linearize) {
  linearize(theta);
  double mu = 1e-4;
  Termination term = Termination::kMaxIterations;
  std::string message;
  int it = 0;
  VectorXd step;
  for (; it < o.max_iterations; ++it) {
    bool accepted = false;
    while (!accepted) {
      if (!solve_scaled(gram, -grad, mu, step)) {
        mu *= 10.0;
        if (mu > 1e12) break;
        continue;
      }
      VectorXd candidate = theta + step;
      project(candidate);
      const double c_trial = trial(candidate);
      if (!(c_trial < cost)) {
        mu *= 10.0;
        if (mu > 1e12) break;
        continue;
      }
      const double decrease = cost - c_trial, old = cost;
      const VectorXd applied = candidate - theta;
      theta = candidate;
      accept();
      cost = c_trial;
      mu = std::max(mu * 0.3, 1e-12);
      accepted = true;
      linearize(theta);
      if (decrease <= o.function_tolerance * old) {
        term = Termination::kConverged;
        message = "relative cost decrease " + number(decrease / old) + " <= function_tolerance";
      } else if (applied.norm() <= o.parameter_tolerance * (theta.norm() + o.parameter_tolerance)) {
        term = Termination::kConverged;
        message = "step below parameter_tolerance";
      } else if (const double sd = step_in_standard_deviations(gram, applied, cost, samples);
                 sd <= o.step_tolerance_sd) {
        term = Termination::kConverged;
        message = "step of " + number(sd) + " parameter standard deviations";
      }
    }
    if (!accepted) {
      // Damping saturated without a decrease: at (numerical) convergence this is normal, and
      // then the undamped Gauss-Newton step is a negligible fraction of the parameters'
      // standard deviations (what remains is rounding in the cost).
      VectorXd gn;
      const double sd = solve_scaled(gram, -grad, 1e-12, gn)
                            ? step_in_standard_deviations(gram, gn, cost, samples)
                            : std::numeric_limits<double>::infinity();
      term = sd <= 10.0 * o.step_tolerance_sd ? Termination::kConverged : Termination::kNoProgress;
      message = term == Termination::kConverged
                    ? "no further decrease at a stationary point (Gauss-Newton step " + number(sd) +
                          " parameter standard deviations)"
                    : "no step reduced the cost (Gauss-Newton step " + number(sd) +
                          " parameter standard deviations)";
      ++it;
      break;
    }
    if (term == Termination::kConverged) {
      ++it;
      break;
    }
  }
  if (term == Termination::kMaxIterations) message = "stopped at max_iterations";
  report.iterations = it;
  report.termination = term;
  report.message = message;
}

void warn_if_not_converged(FitReport& r) {
  if (r.termination != Termination::kConverged) {
    r.warnings.push_back("not converged (" + to_string(r.termination) + "): " + r.message);
  }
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

struct ArxCore {
  VectorXd theta;
  Information info;  ///< For the covariance.
  double rank_ratio = 1.0;
  int rank = 0;
  bool qr = true;  ///< Solved by the QR (else the normal equations, arx_least_squares).
};

/// ARX by column-pivoted Householder QR of the column-scaled regressor matrix (rows t0..N-1) in
/// the difference basis.
ArxCore arx_qr(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y, int na,
               int nb, int nk, int t0) {
  const std::vector<Block> blocks = {{y, 1, na, -1.0}, {u, nk, nb, 1.0}};
  const int d = na + nb;
  const Eigen::Index rows = y.size() - t0;
  MatrixXd phi;
  VectorXd work;
  difference_jacobian(blocks, t0, phi, work);
  ArxCore core;
  core.info.basis = difference_basis(blocks);
  core.info.gram = MatrixXd::Zero(d, d);
  core.info.gram.selfadjointView<Eigen::Lower>().rankUpdate(phi.transpose());
  core.info.gram = core.info.gram.selfadjointView<Eigen::Lower>();
  VectorXd scale = phi.colwise().norm().transpose();
  for (int j = 0; j < d; ++j) scale(j) = scale(j) > 0.0 ? 1.0 / scale(j) : 1.0;
  phi = phi * scale.asDiagonal();
  Eigen::ColPivHouseholderQR<Eigen::Ref<MatrixXd>> qr(phi);
  qr.setThreshold(1e-13);
  core.rank = static_cast<int>(qr.rank());
  core.theta = core.info.basis * (scale.asDiagonal() * qr.solve(y.tail(rows)));
  const VectorXd rdiag = qr.matrixR().diagonal().cwiseAbs();
  core.rank_ratio = rdiag.size() ? rdiag.minCoeff() / std::max(1e-300, rdiag.maxCoeff()) : 1.0;
  return core;
}

int arx_start(int na, int nb, int nk) { return std::max(na, nk + nb - 1); }

/// Below this Jacobi-scaled reciprocal condition of the difference-basis Gram matrix, ARX goes
/// to the QR: the normal equations lose ~eps / rcond of the solution (1e-6 at the threshold,
/// far below the statistical error of any estimate from data), the QR only ~eps / sqrt(rcond),
/// and it finds the rank of a poorly excited regressor.
constexpr double kArxNormalEquationsMinRcond = 1e-10;

/// ARX by the normal equations of the difference-basis regressor, streamed in chunks
/// (difference_normal_equations: no N x d copy of the regressor, no copy of the signals), solved
/// by Cholesky with Jacobi scaling; the column-pivoted QR (arx_qr) when they are ill-conditioned.
/// The QR was 56 % of fit_arx at 64 k samples (6.4 ms), the Gram matrix it also formed 14 %.
ArxCore arx_least_squares(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y,
                          int na, int nb, int nk, int t0) {
  const std::vector<Block> blocks = {{y, 1, na, -1.0}, {u, nk, nb, 1.0}};
  ArxCore core;
  VectorXd rhs, alpha;
  NormalEquationsWorkspace ws;
  difference_normal_equations(blocks, t0, y.tail(y.size() - t0), core.info.gram, rhs, ws);
  const double rcond = scaled_rcond(core.info.gram);
  if (!(rcond >= kArxNormalEquationsMinRcond) || !solve_scaled(core.info.gram, rhs, 0.0, alpha)) {
    return arx_qr(u, y, na, nb, nk, t0);
  }
  core.info.basis = difference_basis(blocks);
  core.theta = core.info.basis * alpha;
  core.rank = na + nb;
  core.rank_ratio = std::sqrt(rcond);  // what the QR's |R| diagonal ratio estimates
  core.qr = false;
  return core;
}

}  // namespace

ArxFit fit_arx(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y, double ts,
               const ArxOptions& o) {
  check_signals(u, y, ts, "fit_arx");
  check_orders(o.na, o.nb, 0, 0, o.nk, "fit_arx");
  const int t0 = arx_start(o.na, o.nb, o.nk), d = o.na + o.nb;
  check_samples(y.size(), t0, d, "fit_arx");
  const ArxCore core = arx_least_squares(u, y, o.na, o.nb, o.nk, t0);
  ArxFit fit;
  fit.model = with_parameters(make_structure(o.na, o.nb, 0, 0, o.nk, ts), core.theta);
  fit.report.method = core.qr ? "arx (least squares, QR)" : "arx (least squares, normal equations)";
  fit.report.termination = Termination::kDirect;
  if (core.rank < d) {
    fit.report.message = "rank-deficient regressor (rank " + std::to_string(core.rank) + " of " +
                         std::to_string(d) + "): minimum-norm-like basic solution";
    fit.report.warnings.push_back("poor excitation: regressor rank " + std::to_string(core.rank) +
                                  " < " + std::to_string(d) + " parameters");
  }
  finish_report(fit, u, y, t0, &core.info, o.residual_tests, o.residual_options);
  fit.report.initial_cost = fit.report.final_cost;
  return fit;
}

ArxFit fit_arx_rls(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y,
                   double ts, const ArxOptions& o, const RlsOptions& ropt) {
  check_signals(u, y, ts, "fit_arx_rls");
  check_orders(o.na, o.nb, 0, 0, o.nk, "fit_arx_rls");
  const int t0 = arx_start(o.na, o.nb, o.nk), d = o.na + o.nb;
  check_samples(y.size(), t0, d, "fit_arx_rls");
  RlsXd rls(d, 1, ropt);
  VectorXd phi(d), yt(1);
  for (Eigen::Index t = t0; t < y.size(); ++t) {
    for (int i = 0; i < o.na; ++i) phi(i) = -y(t - 1 - i);
    for (int i = 0; i < o.nb; ++i) phi(o.na + i) = t - o.nk - i >= 0 ? u(t - o.nk - i) : 0.0;
    yt(0) = y(t);
    rls.update(phi, yt);
  }
  ArxFit fit;
  fit.model = with_parameters(make_structure(o.na, o.nb, 0, 0, o.nk, ts), rls.parameters().col(0));
  fit.report.method = "arx (recursive least squares, UD)";
  fit.report.termination = Termination::kDirect;
  if (rls.frozen_updates() > (y.size() - t0) / 2) {
    fit.report.warnings.push_back(
        "poor excitation: forgetting was suspended (covariance bound) in " +
        std::to_string(rls.frozen_updates()) + " of " + std::to_string(y.size() - t0) + " updates");
  }
  finish_report(fit, u, y, t0, nullptr, o.residual_tests, o.residual_options);
  fit.covariance = rls.parameter_covariance(0);
  fit.standard_deviations = fit.covariance.diagonal().cwiseSqrt();
  fit.report.initial_cost = fit.report.final_cost;
  return fit;
}

namespace {

/// Keeps the monic polynomial whose other coefficients are the last nc entries of theta (C of
/// ARMAX, F of OE) strictly stable by reflecting roots, so the filter by its inverse is.
void stabilize_tail(VectorXd& theta, int nc) {
  if (nc == 0) return;
  VectorXd c(nc + 1);
  c(0) = 1.0;
  c.tail(nc) = theta.tail(nc);
  if (max_root_modulus(c) > 1.0 - 1e-4) theta.tail(nc) = stabilize(c, 1e-4).tail(nc);
}

/// The coordinates Levenberg-Marquardt runs in: difference-basis coefficients alpha of the lag
/// coefficients theta = M alpha (see difference_basis).
struct DifferenceCoordinates {
  MatrixXd basis;
  VectorXd to_lag(const VectorXd& alpha) const { return basis * alpha; }
  VectorXd to_difference(const VectorXd& theta) const {
    return basis.triangularView<Eigen::Upper>().solve(theta);
  }
  /// Keeps the monic polynomial of the last `count` lag coefficients (C, F) stable, in alpha.
  void stabilize(VectorXd& alpha, int count) const {
    VectorXd th = to_lag(alpha);
    const VectorXd before = th;
    stabilize_tail(th, count);
    if (th != before) alpha = to_difference(th);
  }
};

/// OE starting values [b, f]: ARX(nf, nb, nk), then up to five Steiglitz-McBride passes (ARX on
/// data prefiltered by 1/F), keeping the lowest output-error cost.
VectorXd steiglitz_mcbride(const VectorXd& u, const VectorXd& y, int nb, int nf, int nk, int t0) {
  const int d = nb + nf;
  const Eigen::Index n = y.size();
  const VectorXd one = VectorXd::Ones(1);
  const auto cost_of = [&](const VectorXd& th) {
    VectorXd f(nf + 1), b = VectorXd::Zero(nk + nb);
    f << 1.0, th.tail(nf);
    b.tail(nb) = th.head(nb);
    const double c = 0.5 * (y - filter(b, f, u)).tail(n - t0).squaredNorm();
    return std::isfinite(c) ? c : std::numeric_limits<double>::infinity();
  };
  VectorXd theta(d), x;
  if (!difference_least_squares({{&y, 1, nf, -1.0}, {&u, nk, nb, 1.0}}, y, t0, x)) {
    x = arx_qr(u, y, nf, nb, nk, t0).theta;
  }
  theta << x.tail(nb), x.head(nf);
  stabilize_tail(theta, nf);
  double cost = cost_of(theta);
  for (int pass = 0; pass < 5 && nf > 0; ++pass) {
    VectorXd f(nf + 1);
    f << 1.0, theta.tail(nf);
    VectorXd yfl, ufl;
    all_pole_filter<2>(f, {&y, &u}, {&yfl, &ufl});
    if (!difference_least_squares({{&yfl, 1, nf, -1.0}, {&ufl, nk, nb, 1.0}}, yfl, t0, x)) break;
    VectorXd cand(d);
    cand << x.tail(nb), x.head(nf);
    stabilize_tail(cand, nf);
    const double c = cost_of(cand);
    if (!(c < cost)) break;
    theta = cand;
    cost = c;
  }
  return theta;
}

/// ARMAX Levenberg-Marquardt from `theta` (lag basis) on its own: theta, report's iteration
/// fields and costs are updated; the Information of the final point is returned for the
/// covariance.
Information iterate_armax(const VectorXd& u, const VectorXd& y, const PolynomialModel& structure,
                          int t0, const ArmaxOptions& o, VectorXd& theta, FitReport& report) {
  const Eigen::Index n = y.size();
  const int na = o.na, nb = o.nb, nc = o.nc, nk = o.nk;
  stabilize_tail(theta, nc);

  // One-step prediction error e = (A y - B u)/C: the equation error first, then 1/C. (Not
  // A (y/C) - B (u/C): at 1 kHz, with C's roots near z = 1 like A's, y/C is ~1e6 times y and
  // the difference cancels nearly every digit, so LM stalls on rounding in the cost.)
  VectorXd yf, uf, e, ef, e_t;
  const VectorXd one = VectorXd::Ones(1);
  const auto evaluate = [&](const VectorXd& th, VectorXd& e_out) {
    const PolynomialModel m = with_parameters(structure, th);
    e_out = fir(m.a, y) - fir(m.b, u);
    if (nc) e_out = filter(one, m.c, e_out);
    const double cost = 0.5 * e_out.tail(n - t0).squaredNorm();
    return std::isfinite(cost) ? cost : std::numeric_limits<double>::infinity();
  };
  // The iteration runs on the difference-basis coefficients alpha (theta = M alpha).
  const std::vector<Block> jacobian_blocks = {
      {&yf, 1, na, 1.0}, {&uf, nk, nb, -1.0}, {&ef, 1, nc, -1.0}};
  const DifferenceCoordinates coords{difference_basis(jacobian_blocks)};
  const auto to_lag = [&](const VectorXd& alpha) { return coords.to_lag(alpha); };
  Information info;
  info.basis = coords.basis;
  NormalEquationsWorkspace ws;
  VectorXd grad;
  const auto linearize = [&](const VectorXd& alpha) {
    const PolynomialModel m = with_parameters(structure, to_lag(alpha));
    if (nc) {
      all_pole_filter<3>(m.c, {&y, &u, &e}, {&yf, &uf, &ef});
    } else {
      yf = y;
      uf = u;
      ef = e;
    }
    difference_normal_equations(jacobian_blocks, t0, e.tail(n - t0), info.gram, grad, ws);
  };
  const auto project = [&](VectorXd& alpha) { coords.stabilize(alpha, nc); };

  VectorXd alpha = coords.to_difference(theta);
  double cost = evaluate(theta, e);
  report.initial_cost = cost;
  levenberg_marquardt(
      alpha, cost, info.gram, grad,
      {o.max_iterations, o.function_tolerance, o.parameter_tolerance, o.step_tolerance_sd}, n - t0,
      report, project, [&](const VectorXd& a) { return evaluate(to_lag(a), e_t); },
      [&] { std::swap(e, e_t); }, linearize);
  theta = to_lag(alpha);
  report.final_cost = cost;
  return info;
}

/// Hannan-Rissanen: a high-order ARX gives innovation estimates e_hat; then
/// y = -A y + B u + (C - 1) e_hat is linear in [a b c]. False when the data are too short or
/// the regression fails (then ARX with C = 1 is the start).
bool hannan_rissanen_start(const VectorXd& u, const VectorXd& y, double ts, const ArmaxOptions& o,
                           VectorXd& theta) {
  const Eigen::Index n = y.size();
  const int na = o.na, nb = o.nb, nc = o.nc, nk = o.nk;
  int nh = o.initial_arx_order > 0
               ? o.initial_arx_order
               : std::min<int>(std::max(20, 2 * (na + nc)), static_cast<int>(n / 20));
  nh = std::max({nh, na, nb, 1});
  const int th = std::max(nh, nk + nh - 1);
  VectorXd x;
  if (!(n - th > 2 * (2 * nh) + 10) ||
      !difference_least_squares({{&y, 1, nh, -1.0}, {&u, nk, nh, 1.0}}, y, th, x)) {
    return false;
  }
  const PolynomialModel high = with_parameters(make_structure(nh, nh, 0, 0, nk, ts), x);
  const VectorXd ehat = fir(high.a, y) - fir(high.b, u);
  return difference_least_squares({{&y, 1, na, -1.0}, {&u, nk, nb, 1.0}, {&ehat, 1, nc, 1.0}}, y,
                                  th + nc, theta);
}

/// The output-error start: A = F and B of OE(nb, na, nk) by Steiglitz-McBride, input dynamics
/// found without a noise model to bias them; then C. With nc >= na, C = F (zero-padded) makes the
/// ARMAX predictor the OE one exactly (white output noise is ARMAX with C = A); else C is the MA
/// part of the equation error v = A y - B u by Hannan-Rissanen on v.
bool output_error_start(const VectorXd& u, const VectorXd& y, const ArmaxOptions& o,
                        VectorXd& theta) {
  const VectorXd bf = steiglitz_mcbride(u, y, o.nb, o.na, o.nk, arx_start(o.na, o.nb, o.nk));
  PolynomialModel oe;
  oe.f = VectorXd(o.na + 1);
  oe.f << 1.0, bf.tail(o.na);
  oe.b = VectorXd::Zero(o.nk + o.nb);
  oe.b.tail(o.nb) = bf.head(o.nb);
  const int na = o.na, nb = o.nb, nc = o.nc;
  theta.resize(na + nb + nc);
  theta.head(na) = oe.f.tail(na);
  theta.segment(na, nb) = oe.b.tail(nb);
  if (nc >= na) {
    theta.tail(nc).setZero();
    theta.segment(na + nb, na) = oe.f.tail(na);
    return theta.allFinite();
  }
  const VectorXd v = fir(oe.f, y) - fir(oe.b, u);
  const Eigen::Index n = v.size();
  const int nh = std::min<int>(std::max(20, 4 * nc), static_cast<int>(n / 20));
  const int t0 = std::max(arx_start(na, nb, o.nk), nh);
  if (n - t0 < 2 * nh + 10) return false;
  VectorXd ar;
  if (!difference_least_squares({{&v, 1, nh, -1.0}}, v, t0, ar)) return false;
  VectorXd a_high(nh + 1);
  a_high << 1.0, ar;
  const VectorXd ehat = fir(a_high, v);
  const VectorXd rest = v - ehat;
  VectorXd c;
  if (!difference_least_squares({{&ehat, 1, nc, 1.0}}, rest, t0 + nc, c)) return false;
  theta.tail(nc) = c;
  return theta.allFinite();
}

}  // namespace

ArmaxFit fit_armax(const Eigen::Ref<const VectorXd>& u_in, const Eigen::Ref<const VectorXd>& y_in,
                   double ts, const ArmaxOptions& o) {
  check_signals(u_in, y_in, ts, "fit_armax");
  check_orders(o.na, o.nb, o.nc, 0, o.nk, "fit_armax");
  if (o.max_iterations < 0) throw std::invalid_argument("fit_armax: max_iterations must be >= 0");
  const VectorXd u = u_in, y = y_in;
  const Eigen::Index n = y.size();
  const int na = o.na, nb = o.nb, nc = o.nc, nk = o.nk, d = na + nb + nc;
  const int t0 = std::max(arx_start(na, nb, nk), nc);
  check_samples(n, t0, d, "fit_armax");
  PolynomialModel structure = make_structure(na, nb, nc, 0, nk, ts);

  ArmaxFit fit;
  fit.report.method = "armax (prediction error, Levenberg-Marquardt)";
  // Two starts: Hannan-Rissanen (the classical one) and output error (OE for A and B); LM runs
  // from the one of lower cost. At 1 kHz the first is poor: its high-order ARX cannot follow a
  // noise model whose roots, like A's, sit near z = 1, and PEM from there converged to a point
  // 20 % above the noise floor.
  std::vector<std::pair<std::string, VectorXd>> starts;
  if (o.initial_model) {
    const PolynomialModel& m = *o.initial_model;
    if (m.na() != na || m.nb() != nb || m.nc() != nc || m.nk != nk || m.nf() != 0) {
      throw std::invalid_argument("fit_armax: initial_model is " + m.structure() +
                                  ", expected the structure being fitted, " +
                                  structure.structure());
    }
    if (!m.parameters().allFinite()) {
      throw std::invalid_argument("fit_armax: initial_model has non-finite coefficients");
    }
    starts.emplace_back("the given initial model", m.parameters());
  } else {
    VectorXd th;
    if (nc > 0 && hannan_rissanen_start(u, y, ts, o, th)) {
      starts.emplace_back("Hannan-Rissanen", th);
    } else {
      const ArxCore core = arx_least_squares(u, y, na, nb, nk, arx_start(na, nb, nk));
      th = VectorXd::Zero(d);
      th.head(na + nb) = core.theta;
      starts.emplace_back("ARX", th);
    }
    if (nc > 0 && na > 0 && output_error_start(u, y, o, th)) starts.emplace_back("OE", th);
  }
  VectorXd theta;
  Information info;
  std::string start_name;
  // Iterated from the start of lower cost (as MATLAB keeps the best initial estimate).
  std::size_t best = 0;
  if (starts.size() > 1) {
    double best_cost = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < starts.size(); ++k) {
      stabilize_tail(starts[k].second, nc);
      const VectorXd e = prediction_errors(with_parameters(structure, starts[k].second), u, y);
      const double c = 0.5 * e.tail(n - t0).squaredNorm();
      if (c < best_cost) {
        best_cost = c;
        best = k;
      }
    }
  }
  theta = starts[best].second;
  start_name = starts[best].first;
  fit.report.method = "armax (prediction error, Levenberg-Marquardt)";
  info = iterate_armax(u, y, structure, t0, o, theta, fit.report);
  fit.report.message += " (started from " + start_name + ")";
  fit.model = with_parameters(structure, theta);
  finish_report(fit, u, y, t0, &info, o.residual_tests, o.residual_options);
  warn_if_not_converged(fit.report);
  return fit;
}

OeFit fit_oe(const Eigen::Ref<const VectorXd>& u_in, const Eigen::Ref<const VectorXd>& y_in,
             double ts, const OeOptions& o) {
  check_signals(u_in, y_in, ts, "fit_oe");
  check_orders(0, o.nb, 0, o.nf, o.nk, "fit_oe");
  if (o.max_iterations < 0) throw std::invalid_argument("fit_oe: max_iterations must be >= 0");
  const VectorXd u = u_in, y = y_in;
  const Eigen::Index n = y.size();
  const int nb = o.nb, nf = o.nf, nk = o.nk, d = nb + nf;
  const int t0 = arx_start(nf, nb, nk);
  check_samples(n, t0, d, "fit_oe");
  const PolynomialModel structure = make_structure(0, nb, 0, nf, nk, ts);
  OeFit fit;
  fit.report.method = "oe (prediction error, Levenberg-Marquardt)";

  VectorXd yhat, e, uf, yhf;
  const auto evaluate = [&](const VectorXd& th, VectorXd& yhat_out, VectorXd& e_out) {
    const PolynomialModel m = with_parameters(structure, th);
    yhat_out = filter(m.b, m.f, u);
    e_out = y - yhat_out;
    const double cost = 0.5 * e_out.tail(n - t0).squaredNorm();
    return std::isfinite(cost) ? cost : std::numeric_limits<double>::infinity();
  };

  VectorXd theta = steiglitz_mcbride(u, y, nb, nf, nk, t0);
  double cost = 0.0;
  cost = evaluate(theta, yhat, e);
  fit.report.initial_cost = cost;

  // As in fit_armax, the iteration runs on difference-basis coefficients.
  const std::vector<Block> jacobian_blocks = {{&uf, nk, nb, -1.0}, {&yhf, 1, nf, 1.0}};
  const DifferenceCoordinates coords{difference_basis(jacobian_blocks)};
  const auto to_lag = [&](const VectorXd& alpha) { return coords.to_lag(alpha); };
  Information info;
  info.basis = coords.basis;
  NormalEquationsWorkspace ws;
  VectorXd grad;
  const auto linearize = [&](const VectorXd& alpha) {
    const PolynomialModel m = with_parameters(structure, to_lag(alpha));
    if (nf) {
      all_pole_filter<2>(m.f, {&u, &yhat}, {&uf, &yhf});
    } else {
      uf = u;
      yhf = yhat;
    }
    difference_normal_equations(jacobian_blocks, t0, e.tail(n - t0), info.gram, grad, ws);
  };
  const auto project = [&](VectorXd& alpha) { coords.stabilize(alpha, nf); };
  VectorXd alpha = coords.to_difference(theta);
  VectorXd yhat_t, e_t;
  levenberg_marquardt(
      alpha, cost, info.gram, grad,
      {o.max_iterations, o.function_tolerance, o.parameter_tolerance, o.step_tolerance_sd}, n - t0,
      fit.report, project, [&](const VectorXd& a) { return evaluate(to_lag(a), yhat_t, e_t); },
      [&] {
        std::swap(yhat, yhat_t);
        std::swap(e, e_t);
      },
      linearize);
  theta = to_lag(alpha);
  fit.model = with_parameters(structure, theta);
  finish_report(fit, u, y, t0, &info, o.residual_tests, o.residual_options);
  warn_if_not_converged(fit.report);
  return fit;
}

ArxFit fit_arx(const datasets::Dataset& data, std::string_view input, std::string_view output,
               const ArxOptions& options) {
  return fit_arx(data.column(input), data.column(output), data.sample_period_s(), options);
}
ArmaxFit fit_armax(const datasets::Dataset& data, std::string_view input, std::string_view output,
                   const ArmaxOptions& options) {
  return fit_armax(data.column(input), data.column(output), data.sample_period_s(), options);
}
OeFit fit_oe(const datasets::Dataset& data, std::string_view input, std::string_view output,
             const OeOptions& options) {
  return fit_oe(data.column(input), data.column(output), data.sample_period_s(), options);
}

void attach_validation(PolynomialFit& fit, const Eigen::Ref<const VectorXd>& u,
                       const Eigen::Ref<const VectorXd>& y, const ValidationOptions& options) {
  const Validation v = validate(fit.model, u, y, options);
  fit.report.validation_simulation_fit = v.simulation;
  fit.report.validation_prediction_fit = v.prediction;
  fit.report.validation_residuals = v.residuals;
  for (const auto& w : v.warnings) fit.report.warnings.push_back("validation: " + w);
}

OrderScan scan_arx_orders(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y,
                          double ts, int na_min, int na_max, int nb_min, int nb_max, int nk) {
  check_signals(u, y, ts, "scan_arx_orders");
  if (na_min > na_max || nb_min > nb_max) {
    throw std::invalid_argument("scan_arx_orders: empty order range");
  }
  check_orders(na_min, nb_min, 0, 0, nk, "scan_arx_orders");
  const int t0 = arx_start(na_max, nb_max, nk);
  check_samples(y.size(), t0, na_max + nb_max, "scan_arx_orders");
  OrderScan scan;
  const int ns = static_cast<int>(y.size()) - t0;
  for (int na = na_min; na <= na_max; ++na) {
    for (int nb = nb_min; nb <= nb_max; ++nb) {
      const ArxCore core = arx_least_squares(u, y, na, nb, nk, t0);
      const PolynomialModel m = with_parameters(make_structure(na, nb, 0, 0, nk, ts), core.theta);
      OrderScanEntry e;
      e.structure = m.structure();
      e.na = na;
      e.nb = nb;
      e.nk = nk;
      e.parameters = na + nb;
      const VectorXd r = (y - predict(m, u, y, 1)).tail(ns);
      e.loss = r.squaredNorm() / ns;
      const double lv = std::log(std::max(e.loss, std::numeric_limits<double>::min()));
      e.aic = ns * lv + 2.0 * e.parameters;
      e.bic = ns * lv + e.parameters * std::log(static_cast<double>(ns));
      e.fpe = e.loss * (1.0 + double(e.parameters) / ns) / (1.0 - double(e.parameters) / ns);
      e.fit_percent = fit_percent(y.tail(ns), simulate(m, u).tail(ns));
      scan.entries.push_back(e);
    }
  }
  pick_best(scan);
  return scan;
}

OrderScan scan_armax_orders(const Eigen::Ref<const VectorXd>& u,
                            const Eigen::Ref<const VectorXd>& y, double ts,
                            const std::vector<ArmaxOptions>& candidates) {
  if (candidates.empty()) throw std::invalid_argument("scan_armax_orders: no candidates");
  OrderScan scan;
  for (const auto& c : candidates) {
    ArmaxOptions o = c;
    o.residual_tests = false;
    const ArmaxFit f = fit_armax(u, y, ts, o);
    OrderScanEntry e;
    e.structure = f.model.structure();
    e.na = c.na;
    e.nb = c.nb;
    e.nc = c.nc;
    e.nk = c.nk;
    e.parameters = f.report.parameters;
    e.loss = f.report.loss;
    e.aic = f.report.aic;
    e.bic = f.report.bic;
    e.fpe = f.report.fpe;
    e.fit_percent = f.report.simulation_fit.percent;
    e.termination = f.report.termination;
    scan.entries.push_back(e);
  }
  pick_best(scan);
  return scan;
}

}  // namespace flexid::ident
