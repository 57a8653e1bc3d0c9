// Output-error refinement of the physical parameters (refine.hpp, docs/refine.md): the solve.
#include "flexid/ident/refine.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "ceres_support.hpp"
#include "refine_internal.hpp"

namespace flexid::ident {
namespace {

using detail::apply;
using detail::kInf;
using detail::make_spec;
using detail::metadata_number;
using detail::prepare;
using detail::PreparedLog;
using detail::simulate_prepared;
using detail::Spec;
using detail::with_default;

// Runs fn(i) for i in [0, count) on up to `threads` threads; rethrows the first exception.
void parallel_for(int count, int threads, const std::function<void(int)>& fn) {
  const int t = std::max(1, std::min(threads, count));
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex m;
  auto worker = [&] {
    for (int i = next++; i < count; i = next++) {
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(m);
        if (!error) error = std::current_exception();
        next = count;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < t; ++i) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace

// --- Problem -----------------------------------------------------------------------------------

struct RefineProblem::Impl {
  model::PhysicalParams start;
  RefineCalibration calibration0;
  std::vector<Spec> specs;
  std::vector<PreparedLog> logs;
  model::SimulatorOptions sim_options;
  int threads = 1;
  int residual_count = 0;
  mutable std::atomic<long> simulations{0};

  void assign(const Eigen::VectorXd& z, model::PhysicalParams& p, RefineCalibration& c) const {
    p = start;
    c = calibration0;
    apply(specs, z, p, c);
  }

  void residual_of(const Eigen::VectorXd& z, int log, Eigen::Ref<Eigen::VectorXd> r) const {
    model::PhysicalParams p;
    RefineCalibration c;
    assign(z, p, c);
    const PreparedLog& L = logs[log];
    Eigen::MatrixXd y;
    simulate_prepared(p, c, L, sim_options, y);
    ++simulations;
    for (Eigen::Index ch = 0; ch < y.cols(); ++ch) {
      r.segment(ch * L.n, L.n) = L.weight(ch) * (y.col(ch) - L.measured.col(ch));
    }
  }

  // Residuals at z (if r) and the central-difference Jacobian (if j): all simulations of all
  // logs and both step signs in one parallel batch.
  void evaluate(const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* j, double h) const {
    const int n = static_cast<int>(specs.size());
    const int points = (r ? 1 : 0) + (j ? 2 * n : 0);
    const int nl = static_cast<int>(logs.size());
    std::vector<Eigen::VectorXd> res(points, Eigen::VectorXd(residual_count));
    parallel_for(points * nl, threads, [&](int task) {
      const int point = task / nl, log = task % nl;
      Eigen::VectorXd zp = z;
      const int d = point - (r ? 1 : 0);
      if (d >= 0) zp(d / 2) += (d % 2 == 0 ? h : -h);
      const PreparedLog& L = logs[log];
      residual_of(zp, log, res[point].segment(L.offset, L.n * static_cast<int>(L.channels.size())));
    });
    if (r) *r = res[0];
    if (j) {
      j->resize(residual_count, n);
      const int b = r ? 1 : 0;
      for (int i = 0; i < n; ++i) j->col(i) = (res[b + 2 * i] - res[b + 2 * i + 1]) / (2.0 * h);
    }
  }
};

namespace {

std::unique_ptr<RefineProblem::Impl> make_impl(const model::PhysicalParams& start,
                                               const std::vector<RefineLog>& logs,
                                               const RefineOptions& o) {
  model::validate(start);
  if (logs.empty()) throw std::invalid_argument("refine: no logs given");
  auto impl = std::make_unique<RefineProblem::Impl>();
  impl->start = start;
  int elements = o.elements;
  if (elements <= 0) {
    elements = static_cast<int>(metadata_number(logs.front().data, "elements", 1.0));
    if (elements <= 0) elements = 1;
  }
  const int gauges = static_cast<int>(start.gauge_positions_m.size());
  const int modes = 2 * elements;
  impl->calibration0.torque_gain = o.torque_gain;
  impl->calibration0.gauge_gain = with_default(o.gauge_gain, gauges, 1.0);
  impl->calibration0.gauge_offset_per_m = with_default(o.gauge_offset_per_m, gauges, 0.0);
  if (!(o.torque_gain > 0.0)) throw std::invalid_argument("refine: torque_gain must be > 0");
  std::map<std::string, bool> seen;
  for (const auto& name : o.free) {
    Spec s = make_spec(name, start, o, gauges, modes);
    if (seen[s.name]) throw std::invalid_argument("refine: parameter '" + s.name + "' given twice");
    seen[s.name] = true;
    impl->specs.push_back(std::move(s));
  }
  if (impl->specs.empty()) throw std::invalid_argument("refine: no free parameters");
  int offset = 0;
  for (std::size_t i = 0; i < logs.size(); ++i) {
    if (logs[i].exact_encoder) {
      throw std::invalid_argument("refine: log '" + logs[i].name +
                                  "': exact_encoder is for simulate_log() only (the quantized "
                                  "prediction is piecewise constant in the parameters)");
    }
    PreparedLog L = prepare(logs[i], start, static_cast<int>(i));
    L.offset = offset;
    offset += L.n * static_cast<int>(L.channels.size());
    impl->logs.push_back(std::move(L));
  }
  impl->residual_count = offset;
  impl->sim_options.elements = elements;
  impl->sim_options.relative_tolerance = o.relative_tolerance;
  impl->sim_options.absolute_tolerance = o.absolute_tolerance;
  impl->sim_options.method = o.method;
  impl->threads = o.threads > 0 ? o.threads : std::max(1u, std::thread::hardware_concurrency());
  return impl;
}

// Caches the residuals and Jacobian at the last point, so that Ceres' per-residual blocks
// (needed for a per-sample robust loss) share one batch of simulations.
class Evaluator {
 public:
  Evaluator(const RefineProblem::Impl& p, double h) : p_(p), h_(h) {}

  bool ensure(const double* x, bool jacobian) {
    const int n = static_cast<int>(p_.specs.size());
    Eigen::Map<const Eigen::VectorXd> xv(x, n);
    if (!valid_ || xv != x_) {
      x_ = xv;
      valid_ = true;
      has_r_ = has_j_ = false;
      failed_ = false;
    }
    if (failed_) return false;
    try {
      const Eigen::VectorXd z = x_.array() - 1.0;
      if (!has_r_ && jacobian) {
        p_.evaluate(z, &r_, &j_, h_);
        has_r_ = has_j_ = true;
      } else if (!has_r_) {
        p_.evaluate(z, &r_, nullptr, h_);
        has_r_ = true;
      } else if (jacobian && !has_j_) {
        p_.evaluate(z, nullptr, &j_, h_);
        has_j_ = true;
      }
    } catch (const model::ValidityError& e) {
      failed_ = true;
      last_failure_ = e.what();
      return false;
    }
    return true;
  }
  double r(int i) const { return r_(i); }
  double j(int i, int k) const { return j_(i, k); }
  const std::string& last_failure() const { return last_failure_; }

 private:
  const RefineProblem::Impl& p_;
  double h_;
  Eigen::VectorXd x_, r_;
  Eigen::MatrixXd j_;
  bool valid_ = false, has_r_ = false, has_j_ = false, failed_ = false;
  std::string last_failure_;
};

class ResidualCost : public ceres::CostFunction {
 public:
  ResidualCost(Evaluator* e, int i, int n) : e_(e), i_(i), n_(n) {
    set_num_residuals(1);
    mutable_parameter_block_sizes()->push_back(n);
  }
  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const bool jac = jacobians != nullptr && jacobians[0] != nullptr;
    if (!e_->ensure(x[0], jac)) return false;
    residuals[0] = e_->r(i_);
    if (jac) {
      for (int k = 0; k < n_; ++k) jacobians[0][k] = e_->j(i_, k);
    }
    return true;
  }

 private:
  Evaluator* e_;
  int i_, n_;
};

class ProgressCallback : public ceres::IterationCallback {
 public:
  ProgressCallback(const RefineOptions& o, int pass, std::chrono::steady_clock::time_point t0)
      : o_(o), pass_(pass), t0_(t0) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (o_.progress) {
      RefineProgress p;
      p.pass = pass_;
      p.iteration = s.iteration;
      p.cost = s.cost;
      p.gradient_max_norm = s.gradient_max_norm;
      p.step_norm = s.step_norm;
      p.trust_region_radius = s.trust_region_radius;
      p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
      o_.progress(p);
    }
    // SOLVER_TERMINATE_SUCCESSFULLY, not SOLVER_ABORT: Ceres copies back the parameters only
    // for a usable solution, and the last accepted step is one (the best cost so far).
    if (o_.stop_requested && o_.stop_requested()) {
      stopped = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool stopped = false;

 private:
  const RefineOptions& o_;
  int pass_;
  std::chrono::steady_clock::time_point t0_;
};

std::string format(double v, int precision = 6) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", precision, v);
  return b;
}

}  // namespace

RefineProblem::RefineProblem(const model::PhysicalParams& start, std::vector<RefineLog> logs,
                             const RefineOptions& options)
    : impl_(make_impl(start, logs, options)) {}
RefineProblem::~RefineProblem() = default;
RefineProblem::RefineProblem(RefineProblem&&) noexcept = default;
RefineProblem& RefineProblem::operator=(RefineProblem&&) noexcept = default;

int RefineProblem::parameters() const { return static_cast<int>(impl_->specs.size()); }
int RefineProblem::residuals() const { return impl_->residual_count; }
Eigen::VectorXd RefineProblem::physical(const Eigen::VectorXd& z) const {
  Eigen::VectorXd v(parameters());
  for (int i = 0; i < parameters(); ++i) v(i) = impl_->specs[i].value(z(i));
  return v;
}
Eigen::VectorXd RefineProblem::residual(const Eigen::VectorXd& z) const {
  Eigen::VectorXd r;
  impl_->evaluate(z, &r, nullptr, 0.0);
  return r;
}
Eigen::MatrixXd RefineProblem::jacobian(const Eigen::VectorXd& z, double h) const {
  Eigen::MatrixXd j;
  impl_->evaluate(z, nullptr, &j, h);
  return j;
}
void RefineProblem::evaluate(const Eigen::VectorXd& z, Eigen::VectorXd& r, Eigen::MatrixXd* j,
                             double h) const {
  impl_->evaluate(z, &r, j, h);
}

std::pair<double, double> RefinedParameter::confidence_interval(double level) const {
  const double z = normal_quantile(1.0 - (1.0 - level) / 2.0);
  return {value - z * standard_deviation, value + z * standard_deviation};
}

const RefinedParameter& RefineResult::parameter(const std::string& name) const {
  for (const auto& p : parameters) {
    if (p.name == name) return p;
  }
  throw std::invalid_argument("refine result: no free parameter '" + name + "'");
}

RefineResult refine(const model::PhysicalParams& start, const std::vector<RefineLog>& logs,
                    const RefineOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  auto impl_owner = make_impl(start, logs, o);
  RefineProblem::Impl& P = *impl_owner;
  const int n = static_cast<int>(P.specs.size());
  const int m = P.residual_count;
  if (m <= n) {
    throw std::invalid_argument("refine: " + std::to_string(m) + " residuals for " +
                                std::to_string(n) + " free parameters");
  }
  RefineResult out;
  out.report.method = "output error (nonlinear simulator, Ceres LM, central differences)";
  for (const auto& s : P.specs)
    out.report.structure += (out.report.structure.empty() ? "" : ",") + s.name;
  Eigen::VectorXd x = Eigen::VectorXd::Ones(n);  // x = 1 + z: relative parameter tolerance
  double initial_cost = -1.0;
  int iterations = 0;
  bool interrupted = false;
  ceres::Solver::Summary summary;
  const int passes = o.reweight_channels ? 2 : 1;
  for (int pass = 1; pass <= passes; ++pass) {
    Evaluator ev(P, o.difference_step);
    ceres::Problem::Options po;
    ceres::Problem problem(po);
    problem.AddParameterBlock(x.data(), n);
    for (int i = 0; i < m; ++i) {
      ceres::LossFunction* loss = nullptr;
      if (o.loss == RobustLoss::kHuber) loss = new ceres::HuberLoss(o.loss_scale);
      if (o.loss == RobustLoss::kCauchy) loss = new ceres::CauchyLoss(o.loss_scale);
      problem.AddResidualBlock(new ResidualCost(&ev, i, n), loss, x.data());
    }
    for (int i = 0; i < n; ++i) {
      if (std::isfinite(P.specs[i].z_lower))
        problem.SetParameterLowerBound(x.data(), i, 1.0 + P.specs[i].z_lower);
      if (std::isfinite(P.specs[i].z_upper))
        problem.SetParameterUpperBound(x.data(), i, 1.0 + P.specs[i].z_upper);
    }
    ceres::Solver::Options so = detail::dense_lm_options(
        o.max_iterations, o.function_tolerance, o.parameter_tolerance, o.gradient_tolerance);
    ProgressCallback cb(o, pass, t0);
    so.callbacks.push_back(&cb);
    so.update_state_every_iteration = false;
    ceres::Solve(so, &problem, &summary);
    if (initial_cost < 0.0) initial_cost = summary.initial_cost;
    iterations += static_cast<int>(summary.iterations.size()) - 1;
    interrupted = cb.stopped;
    if (pass == passes || interrupted) break;
    // Re-estimate each channel's noise level from its residual at this optimum.
    Eigen::VectorXd r;
    try {
      P.evaluate(x.array() - 1.0, &r, nullptr, 0.0);
    } catch (const model::ValidityError&) {
      break;
    }
    bool changed = false;
    for (auto& L : P.logs) {
      for (Eigen::Index c = 0; c < L.weight.size(); ++c) {
        const Eigen::VectorXd e = r.segment(L.offset + c * L.n, L.n) / L.weight(c);
        const double rms = std::sqrt(e.squaredNorm() / L.n);
        const double floor = 1e-9 * std::max(L.signal_std(c), 1e-300) + 1e-300;
        const double w = 1.0 / std::max(rms, floor);
        if (std::abs(w / L.weight(c) - 1.0) > 0.05) changed = true;
        L.weight(c) = w;
      }
    }
    if (!changed) break;
  }
  const Eigen::VectorXd z = x.array() - 1.0;

  // Covariance from the Jacobian at the optimum, scaled by the residual variance.
  Eigen::VectorXd r;
  Eigen::MatrixXd j;
  bool have_j = true;
  try {
    P.evaluate(z, &r, &j, o.difference_step);
  } catch (const model::ValidityError& e) {
    have_j = false;
    out.warnings.push_back(
        std::string("no covariance: the optimum is outside the model's validity: ") + e.what());
  }
  {
    model::PhysicalParams p;
    RefineCalibration c;
    P.assign(z, p, c);
    out.params = p;
    out.torque_gain = c.torque_gain;
    out.gauge_gain = c.gauge_gain;
    out.gauge_offset_per_m = c.gauge_offset_per_m;
  }
  out.residuals = m;
  out.residual_variance = have_j ? r.squaredNorm() / (m - n) : 0.0;
  out.covariance = Eigen::MatrixXd::Constant(n, n, std::numeric_limits<double>::quiet_NaN());
  out.correlation = out.covariance;
  out.weakest_direction = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd deriv(n);
  for (int i = 0; i < n; ++i) deriv(i) = P.specs[i].derivative(z(i));
  if (have_j) {
    out.information = j.transpose() * j;
    // Column-normalized information: its condition number measures collinearity only.
    Eigen::VectorXd d = out.information.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd normalized = d.asDiagonal() * out.information * d.asDiagonal();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(normalized);
    const Eigen::VectorXd lam = es.eigenvalues();
    const double lmax = std::max(lam.maxCoeff(), 1e-300);
    const double lmin = lam.minCoeff();
    out.condition_number = lmin > 0.0 ? lmax / lmin : kInf;
    Eigen::VectorXd w = d.asDiagonal() * es.eigenvectors().col(0);
    out.weakest_direction = w / w.norm();
    // Inverse with eigenvalues floored at 1e-14 lmax: an undetermined direction gets a huge
    // (not infinite) variance, so the correlations still show which parameters it couples.
    Eigen::VectorXd inv = lam.unaryExpr([&](double l) { return 1.0 / std::max(l, 1e-14 * lmax); });
    const Eigen::MatrixXd cov_z =
        out.residual_variance * d.asDiagonal() *
        (es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose()) * d.asDiagonal();
    out.covariance = deriv.asDiagonal() * cov_z * deriv.asDiagonal();
    const Eigen::VectorXd sd = cov_z.diagonal().cwiseMax(0.0).cwiseSqrt();
    for (int a = 0; a < n; ++a) {
      for (int b = 0; b < n; ++b) out.correlation(a, b) = cov_z(a, b) / (sd(a) * sd(b));
    }
  }
  for (int i = 0; i < n; ++i) {
    const Spec& s = P.specs[i];
    RefinedParameter rp;
    rp.name = s.name;
    rp.unit = s.unit;
    rp.start = s.start;
    rp.value = s.value(z(i));
    rp.standard_deviation = have_j ? std::sqrt(std::max(out.covariance(i, i), 0.0)) : kInf;
    rp.lower = s.lower;
    rp.upper = s.upper;
    rp.at_bound = (std::isfinite(s.z_lower) && z(i) - s.z_lower < 1e-6) ||
                  (std::isfinite(s.z_upper) && s.z_upper - z(i) < 1e-6);
    out.parameters.push_back(rp);
  }

  // Identifiability report.
  if (have_j) {
    if (out.condition_number > o.condition_warning) {
      std::ostringstream w;
      w << "not identifiable: the information matrix is near-singular (condition number "
        << format(out.condition_number, 3) << "); the data do not determine the combination";
      for (int i = 0; i < n; ++i) {
        if (std::abs(out.weakest_direction(i)) > 0.05) {
          w << " " << (out.weakest_direction(i) >= 0 ? "+" : "-")
            << format(std::abs(out.weakest_direction(i)), 2)
            << (P.specs[i].log_scale ? " log " : " ") << P.specs[i].name;
        }
      }
      w << " (fix one of them, or add an experiment that separates them)";
      out.warnings.push_back(w.str());
      out.identifiable = false;
    }
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        if (std::abs(out.correlation(a, b)) > o.correlation_warning) {
          out.warnings.push_back("strongly correlated: " + P.specs[a].name + " and " +
                                 P.specs[b].name + " (correlation " +
                                 format(out.correlation(a, b), 4) + ")");
          out.identifiable = false;
        }
      }
    }
    for (const auto& p : out.parameters) {
      if (p.standard_deviation > std::abs(p.value)) {
        out.warnings.push_back("poorly determined: " + p.name + " = " + format(p.value) + " +- " +
                               format(p.standard_deviation, 3) +
                               " (standard deviation larger than the value)");
        out.identifiable = false;
      }
    }
  }
  for (const auto& p : out.parameters) {
    if (p.at_bound)
      out.warnings.push_back("at its bound: " + p.name + " = " + format(p.value) +
                             " (the standard deviation assumes an interior optimum)");
  }

  // Fit per channel (unweighted, measured units).
  if (have_j) {
    for (const auto& L : P.logs) {
      for (Eigen::Index c = 0; c < L.weight.size(); ++c) {
        ChannelFit f;
        f.log = L.name;
        f.channel = L.channels[c];
        f.samples = L.n;
        f.weight = L.weight(c);
        const Eigen::VectorXd e = r.segment(L.offset + c * L.n, L.n) / L.weight(c);
        f.residual_rms = std::sqrt(e.squaredNorm() / L.n);
        const Eigen::VectorXd y = L.measured.col(c);
        const double denom = (y.array() - y.mean()).matrix().norm();
        f.fit_percent = denom > 0.0 ? 100.0 * (1.0 - e.norm() / denom) : 0.0;
        out.fits.push_back(f);
      }
    }
  }

  out.ceres_brief = summary.BriefReport();
  out.ceres_full = summary.FullReport();
  out.report.termination =
      interrupted ? Termination::kInterrupted
                  : detail::termination_from_ceres(summary.termination_type, summary.message);
  out.report.message = interrupted ? "interrupted at iteration " + std::to_string(iterations) +
                                         ": the best estimate so far"
                                   : summary.message;
  out.report.iterations = iterations;
  out.report.initial_cost = initial_cost;
  out.report.final_cost = summary.final_cost;
  out.report.samples = m;
  out.report.parameters = n;
  if (!out.fits.empty()) out.report.simulation_fit = Fit{out.fits.front().fit_percent, 0};
  out.report.loss = have_j ? r.squaredNorm() / m : 0.0;
  if (!out.report.converged()) {
    out.warnings.push_back("did not converge: " + out.report.message);
  }
  out.report.warnings = out.warnings;
  out.simulations = static_cast<int>(P.simulations.load());
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::string RefineResult::brief() const {
  std::ostringstream s;
  s << "refine: " << to_string(report.termination) << " after " << report.iterations
    << " iterations, cost " << format(report.initial_cost, 4) << " -> "
    << format(report.final_cost, 4) << ", " << simulations << " simulations, " << format(seconds, 3)
    << " s";
  for (const auto& f : fits)
    s << "; " << f.log << ":" << f.channel << " fit " << format(f.fit_percent, 4) << " %";
  if (!warnings.empty()) s << "; " << warnings.size() << " warning(s)";
  return s.str();
}

std::string RefineResult::table() const {
  std::ostringstream s;
  char line[256];
  std::snprintf(line, sizeof line, "%-18s %14s %14s %12s %8s  %-27s %s\n", "parameter", "start",
                "refined", "std", "std %", "99 % interval", "unit");
  s << line;
  for (const auto& p : parameters) {
    const auto ci = p.confidence_interval(0.99);
    std::snprintf(line, sizeof line, "%-18s %14.6g %14.6g %12.3g %8.3g  [%12.6g, %12.6g] %s%s\n",
                  p.name.c_str(), p.start, p.value, p.standard_deviation,
                  p.value != 0.0 ? 100.0 * p.standard_deviation / std::abs(p.value) : kInf,
                  ci.first, ci.second, p.unit.c_str(), p.at_bound ? " (at bound)" : "");
    s << line;
  }
  if (parameters.size() > 1 && correlation.size() > 0) {
    s << "correlation:\n";
    for (std::size_t a = 0; a < parameters.size(); ++a) {
      std::snprintf(line, sizeof line, "  %-18s", parameters[a].name.c_str());
      s << line;
      for (std::size_t b = 0; b <= a; ++b) {
        std::snprintf(line, sizeof line, " %7.3f",
                      correlation(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)));
        s << line;
      }
      s << "\n";
    }
  }
  s << "fit per channel:\n";
  for (const auto& f : fits) {
    std::snprintf(line, sizeof line, "  %-24s %-16s %8.3f %%   residual rms %.3g\n", f.log.c_str(),
                  f.channel.c_str(), f.fit_percent, f.residual_rms);
    s << line;
  }
  s << "termination: " << to_string(report.termination) << " (" << report.message << "), "
    << report.iterations << " iterations, cost " << format(report.initial_cost, 4) << " -> "
    << format(report.final_cost, 4) << ", condition " << format(condition_number, 3) << ", "
    << simulations << " simulations, " << format(seconds, 3) << " s\n";
  for (const auto& w : warnings) s << "warning: " << w << "\n";
  return s.str();
}

}  // namespace flexid::ident
