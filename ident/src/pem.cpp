// ARMAX and OE by prediction error: Levenberg-Marquardt in the difference basis and its starts.
#include "flexid/ident/pem.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "flexid/ident/subspace.hpp"
#include "pem_internal.hpp"

namespace flexid::ident {
namespace {

using detail::arx_least_squares;
using detail::arx_qr;
using detail::arx_start;
using detail::ArxCore;
using detail::Block;
using detail::check_orders;
using detail::check_samples;
using detail::check_signals;
using detail::difference_basis;
using detail::difference_normal_equations;
using detail::finish_report;
using detail::Information;
using detail::make_structure;
using detail::NormalEquationsWorkspace;
using detail::number;
using detail::pick_best;
using detail::SignalScratch;
using detail::solve_scaled;
using Eigen::MatrixXd;
using Eigen::VectorXd;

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
  NormalEquationsWorkspace& ws = NormalEquationsWorkspace::for_this_thread();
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

/// When no damped step lowers the cost, the point is a minimum to the cost's own rounding if the
/// undamped Gauss-Newton step is below this many parameter standard deviations. At 1 kHz the
/// Jacobi-scaled J^T J has condition ~1e10, so rounding at the cost's last digits moves the
/// computed step by a few hundredths of a standard deviation: the ARMAX(6,6,6) of a fast-sampled
/// loop (tests/ident/pem_test.cpp) ended at 0.046 after one change of summation order in J^T J,
/// at a point where a step of that size would lower the cost by 1.3e-7 of itself in theory and
/// lowered it not at all. A tenth of a standard deviation is a change no test on the data can
/// see (and an expected improvement far below MATLAB's default 0.01 %).
constexpr double kSaturatedStepSd = 0.1;

struct LmTolerances {
  int max_iterations;
  double function_tolerance, parameter_tolerance, step_tolerance_sd;
  const std::function<bool()>* stop_requested = nullptr;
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
    if (o.stop_requested && *o.stop_requested && (*o.stop_requested)()) {
      term = Termination::kInterrupted;
      message = "interrupted at iteration " + std::to_string(it) + ": the best estimate so far";
      break;
    }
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
      term = sd <= std::max(10.0 * o.step_tolerance_sd, kSaturatedStepSd)
                 ? Termination::kConverged
                 : Termination::kNoProgress;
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
  SignalScratch& scratch = SignalScratch::for_this_thread();
  VectorXd& ysim = scratch.sm_sim;
  const auto cost_of = [&](const VectorXd& th) {
    VectorXd f(nf + 1), b = VectorXd::Zero(nk + nb);
    f << 1.0, th.tail(nf);
    b.tail(nb) = th.head(nb);
    filter_into(b, f, u, ysim);
    const double c = 0.5 * (y - ysim).tail(n - t0).squaredNorm();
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
    VectorXd& yfl = scratch.sm_y;
    VectorXd& ufl = scratch.sm_u;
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
  // Every buffer is this thread's, reused by every trial and linearization and the next fit.
  SignalScratch& scratch = SignalScratch::for_this_thread();
  VectorXd &yf = scratch.yf, &uf = scratch.uf, &e = scratch.e, &ef = scratch.ef, &e_t = scratch.e_t,
           &unused = scratch.work;
  const auto evaluate = [&](const VectorXd& th, VectorXd& e_out) {
    prediction_errors_into(with_parameters(structure, th), u, y, e_out, unused);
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
  NormalEquationsWorkspace& ws = NormalEquationsWorkspace::for_this_thread();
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
      {o.max_iterations, o.function_tolerance, o.parameter_tolerance, o.step_tolerance_sd,
       &o.stop_requested},
      n - t0, report, project, [&](const VectorXd& a) { return evaluate(to_lag(a), e_t); },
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
  SignalScratch& scratch = SignalScratch::for_this_thread();
  VectorXd& ehat = scratch.ehat;  // A y - B u of the high-order ARX (its C is 1)
  prediction_errors_into(high, u, y, ehat, scratch.work);
  return difference_least_squares({{&y, 1, na, -1.0}, {&u, nk, nb, 1.0}, {&ehat, 1, nc, 1.0}}, y,
                                  th + nc, theta);
}

/// The subspace start: n4sid's model of order `den` (no feedthrough) as B/F in powers of q^-1:
/// F its characteristic polynomial, B its numerator shifted by nk and cut or padded to nb
/// coefficients. False when n4sid fails (too few samples for its Hankel matrices).
bool subspace_start(const VectorXd& u, const VectorXd& y, double ts, int den, int nb, int nk,
                    VectorXd& f_tail, VectorXd& b) {
  if (den < 1) return false;
  N4sidOptions no;
  no.order = den;
  no.max_order = std::max(den, 10);
  N4sidFit fit;
  try {
    fit = fit_n4sid(u, y, ts, no);
  } catch (const std::invalid_argument&) {
    return false;
  }
  const model::TransferFunction g = fit.model().transfer_function();
  const double lead = g.den(0);
  if (!(std::abs(lead) > 0.0) || g.den.size() != den + 1) return false;
  f_tail = g.den.tail(den) / lead;
  // num in descending powers of z, degree <= den: as q^-1 coefficients from q^0 it is
  // right-aligned in a vector of den + 1.
  VectorXd full = VectorXd::Zero(den + 1);
  full.tail(g.num.size()) = g.num / lead;
  b = VectorXd::Zero(nb);
  for (int i = 0; i < nb; ++i) {
    if (nk + i <= den) b(i) = full(nk + i);
  }
  return f_tail.allFinite() && b.allFinite();
}

/// The output-error start: A = F and B of OE(nb, na, nk) by Steiglitz-McBride, input dynamics
/// found without a noise model to bias them; then C. With nc >= na, C = F (zero-padded) makes the
/// ARMAX predictor the OE one exactly (white output noise is ARMAX with C = A); else C is the MA
/// part of the equation error v = A y - B u by Hannan-Rissanen on v.
// An ARMAX start from an input model B / F (F monic, its tail f_tail; b the nb coefficients
// after the nk delays): A = F; with nc >= na, C = F (zero-padded) makes the ARMAX predictor the
// OE one exactly (white output noise is ARMAX with C = A); else C is the MA part of the
// equation error v = A y - B u by Hannan-Rissanen on v.
bool armax_start_from_input_model(const VectorXd& u, const VectorXd& y, const ArmaxOptions& o,
                                  const VectorXd& f_tail, const VectorXd& b, VectorXd& theta) {
  const int na = o.na, nb = o.nb, nc = o.nc;
  theta.resize(na + nb + nc);
  theta.head(na) = f_tail;
  theta.segment(na, nb) = b;
  if (nc >= na) {
    theta.tail(nc).setZero();
    theta.segment(na + nb, na) = f_tail;
    return theta.allFinite();
  }
  VectorXd f(na + 1), bq = VectorXd::Zero(o.nk + nb);
  f << 1.0, f_tail;
  bq.tail(nb) = b;
  const VectorXd v = fir(f, y) - fir(bq, u);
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

bool output_error_start(const VectorXd& u, const VectorXd& y, const ArmaxOptions& o,
                        VectorXd& theta) {
  const VectorXd bf = steiglitz_mcbride(u, y, o.nb, o.na, o.nk, arx_start(o.na, o.nb, o.nk));
  return armax_start_from_input_model(u, y, o, bf.tail(o.na), bf.head(o.nb), theta);
}

}  // namespace

ArmaxFit fit_armax(const Eigen::Ref<const VectorXd>& u_in, const Eigen::Ref<const VectorXd>& y_in,
                   double ts, const ArmaxOptions& o) {
  check_signals(u_in, y_in, ts, "fit_armax");
  check_orders(o.na, o.nb, o.nc, 0, o.nk, "fit_armax");
  if (o.max_iterations < 0) throw std::invalid_argument("fit_armax: max_iterations must be >= 0");
  SignalScratch& scratch = SignalScratch::for_this_thread();
  scratch.u = u_in;
  scratch.y = y_in;
  const VectorXd &u = scratch.u, &y = scratch.y;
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
  } else if (VectorXd f_tail, b, sub; o.subspace_start &&
                                      subspace_start(u, y, ts, na, nb, nk, f_tail, b) &&
                                      armax_start_from_input_model(u, y, o, f_tail, b, sub)) {
    starts.emplace_back("n4sid", sub);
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
    VectorXd &e = scratch.start_e, &unused = scratch.work;
    for (std::size_t k = 0; k < starts.size(); ++k) {
      stabilize_tail(starts[k].second, nc);
      prediction_errors_into(with_parameters(structure, starts[k].second), u, y, e, unused);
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
    filter_into(m.b, m.f, u, yhat_out);
    e_out.resize(n);
    e_out = y - yhat_out;
    const double cost = 0.5 * e_out.tail(n - t0).squaredNorm();
    return std::isfinite(cost) ? cost : std::numeric_limits<double>::infinity();
  };

  VectorXd theta = steiglitz_mcbride(u, y, nb, nf, nk, t0);
  double cost = 0.0;
  cost = evaluate(theta, yhat, e);
  std::string start_name = "Steiglitz-McBride";
  VectorXd f_tail, b;
  if (o.subspace_start && subspace_start(u, y, ts, nf, nb, nk, f_tail, b)) {
    VectorXd th(d);
    th.head(nb) = b;
    th.tail(nf) = f_tail;
    VectorXd yhat_s, e_s;
    const double c = evaluate(th, yhat_s, e_s);
    if (std::isfinite(c)) {
      theta = th;
      cost = c;
      std::swap(yhat, yhat_s);
      std::swap(e, e_s);
      start_name = "n4sid";
    }
  }
  fit.report.initial_cost = cost;

  // As in fit_armax, the iteration runs on difference-basis coefficients.
  const std::vector<Block> jacobian_blocks = {{&uf, nk, nb, -1.0}, {&yhf, 1, nf, 1.0}};
  const DifferenceCoordinates coords{difference_basis(jacobian_blocks)};
  const auto to_lag = [&](const VectorXd& alpha) { return coords.to_lag(alpha); };
  Information info;
  info.basis = coords.basis;
  NormalEquationsWorkspace& ws = NormalEquationsWorkspace::for_this_thread();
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
      {o.max_iterations, o.function_tolerance, o.parameter_tolerance, o.step_tolerance_sd,
       &o.stop_requested},
      n - t0, fit.report, project,
      [&](const VectorXd& a) { return evaluate(to_lag(a), yhat_t, e_t); },
      [&] {
        std::swap(yhat, yhat_t);
        std::swap(e, e_t);
      },
      linearize);
  theta = to_lag(alpha);
  fit.model = with_parameters(structure, theta);
  if (o.subspace_start) fit.report.message += " (started from " + start_name + ")";
  finish_report(fit, u, y, t0, &info, o.residual_tests, o.residual_options);
  warn_if_not_converged(fit.report);
  return fit;
}

ArmaxFit fit_armax(const datasets::Dataset& data, std::string_view input, std::string_view output,
                   const ArmaxOptions& options) {
  return fit_armax(data.column(input), data.column(output), data.sample_period_s(), options);
}
OeFit fit_oe(const datasets::Dataset& data, std::string_view input, std::string_view output,
             const OeOptions& options) {
  return fit_oe(data.column(input), data.column(output), data.sample_period_s(), options);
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
