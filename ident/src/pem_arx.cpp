// ARX: least squares (normal equations, or QR in the difference basis), recursive, order scan.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "flexid/ident/pem.hpp"
#include "pem_internal.hpp"

namespace flexid::ident {
namespace {

using detail::arx_least_squares;
using detail::arx_start;
using detail::ArxCore;
using detail::check_orders;
using detail::check_samples;
using detail::check_signals;
using detail::finish_report;
using detail::make_structure;
using detail::pick_best;
using Eigen::MatrixXd;
using Eigen::VectorXd;

/// Below this Jacobi-scaled reciprocal condition of the difference-basis Gram matrix, ARX goes
/// to the QR: the normal equations lose ~eps / rcond of the solution (1e-6 at the threshold,
/// far below the statistical error of any estimate from data), the QR only ~eps / sqrt(rcond),
/// and it finds the rank of a poorly excited regressor.
constexpr double kArxNormalEquationsMinRcond = 1e-10;

}  // namespace

namespace detail {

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

/// ARX by the normal equations of the difference-basis regressor, streamed in chunks
/// (difference_normal_equations: no N x d copy of the regressor, no copy of the signals), solved
/// by Cholesky with Jacobi scaling; the column-pivoted QR (arx_qr) when they are ill-conditioned.
/// The QR was 56 % of fit_arx at 64 k samples (6.4 ms), the Gram matrix it also formed 14 %.
ArxCore arx_least_squares(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y,
                          int na, int nb, int nk, int t0) {
  const std::vector<Block> blocks = {{y, 1, na, -1.0}, {u, nk, nb, 1.0}};
  ArxCore core;
  VectorXd rhs, alpha;
  NormalEquationsWorkspace& ws = NormalEquationsWorkspace::for_this_thread();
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

}  // namespace detail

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

ArxFit fit_arx(const datasets::Dataset& data, std::string_view input, std::string_view output,
               const ArxOptions& options) {
  return fit_arx(data.column(input), data.column(output), data.sample_period_s(), options);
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

}  // namespace flexid::ident
