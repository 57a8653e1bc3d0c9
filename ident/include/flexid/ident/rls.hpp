#pragma once
// Recursive least squares for multi-output linear regressions y(t) = Theta^T phi(t) + e(t)
// (seed App. B, eq. B.22), with exponential forgetting and Bierman's UD factorization
// P = U D U^T (U unit upper triangular, D > 0) instead of the seed's covariance form B.22.
//
// Why UD: the covariance form P <- P - K phi^T P loses symmetry and positive definiteness in
// floating point after long runs (especially with forgetting); the UD update keeps D > 0 by
// construction (every D_j is multiplied by a ratio of positive numbers), so P stays symmetric
// positive definite for as long as the run lasts (tests/ident/rls_test.cpp, soak: 1e8 updates).
//
// All outputs share one regressor, so they share P: one rank-one UD update per sample serves
// every output, and each output's parameter covariance is sigma_m^2 P.
//
// Anti-windup: with forgetting lambda < 1 and a regressor that stops exciting some direction,
// P grows like lambda^-t in that direction. Forgetting is suspended while trace(P) exceeds
// max_covariance_trace (bounded-trace forgetting), and reset_covariance() re-initializes P.
//
// Rls<N, M> with fixed N (parameters) and M (outputs) performs no allocation at all;
// Rls<> (dynamic) allocates once in the constructor and never in update().
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace flexid::ident {

struct RlsOptions {
  /// lambda in (0, 1]; 1 is ordinary (growing-memory) least squares. Memory ~ 1/(1 - lambda).
  double forgetting_factor = 1.0;
  /// P(0) = initial_covariance * I: large means "know nothing" (the prior weighs little).
  double initial_covariance = 1e4;
  /// Forgetting is suspended while trace(P) > this (anti-windup); infinity disables.
  double max_covariance_trace = 1e8;
  /// When > 0 and trace(P) falls below it, P is reset to initial_covariance * I (covariance
  /// resetting, for tracking with lambda = 1). 0 disables.
  double reset_below_trace = 0.0;
};

template <int N = Eigen::Dynamic, int M = Eigen::Dynamic>
class Rls {
 public:
  using Regressor = Eigen::Matrix<double, N, 1>;
  using Output = Eigen::Matrix<double, M, 1>;
  using Parameters = Eigen::Matrix<double, N, M>;
  using Covariance = Eigen::Matrix<double, N, N>;

  /// Fixed sizes: Rls<7, 3> rls(options).
  explicit Rls(const RlsOptions& options = {}) requires(N != Eigen::Dynamic && M != Eigen::Dynamic)
      : Rls(N, M, options) {}
  /// Dynamic sizes (or fixed, when they agree). Throws std::invalid_argument on bad sizes or
  /// options.
  Rls(int parameters, int outputs, const RlsOptions& options = {}) : options_(options) {
    if (parameters < 1 || outputs < 1 || (N != Eigen::Dynamic && parameters != N) ||
        (M != Eigen::Dynamic && outputs != M)) {
      throw std::invalid_argument("Rls: parameters (" + std::to_string(parameters) +
                                  ") and outputs (" + std::to_string(outputs) +
                                  ") must be >= 1 and match the fixed sizes");
    }
    if (!(options.forgetting_factor > 0.0 && options.forgetting_factor <= 1.0)) {
      throw std::invalid_argument("Rls: forgetting_factor must be in (0, 1], got " +
                                  std::to_string(options.forgetting_factor));
    }
    if (!(options.initial_covariance > 0.0) || !std::isfinite(options.initial_covariance)) {
      throw std::invalid_argument("Rls: initial_covariance must be finite and > 0, got " +
                                  std::to_string(options.initial_covariance));
    }
    if (!(options.max_covariance_trace > 0.0) || !(options.reset_below_trace >= 0.0)) {
      throw std::invalid_argument("Rls: max_covariance_trace must be > 0, reset_below_trace >= 0");
    }
    theta_.setZero(parameters, outputs);
    u_.setIdentity(parameters, parameters);
    d_.setConstant(parameters, options.initial_covariance);
    f_.setZero(parameters);
    v_.setZero(parameters);
    k_.setZero(parameters);
    alpha_.setZero(parameters);
    inv_alpha_.setZero(parameters);
    inv_lambda_ = 1.0 / options.forgetting_factor;
    error_.setZero(outputs);
    loss_.setZero(outputs);
    trace_ = parameters * options.initial_covariance;
  }

  int parameter_count() const { return static_cast<int>(theta_.rows()); }
  int output_count() const { return static_cast<int>(theta_.cols()); }

  /// One sample: phi (parameters) and y (outputs). Returns the a-priori prediction error
  /// y - Theta^T phi (before the update). No allocation. Non-finite data throws
  /// std::invalid_argument and leaves the estimator untouched.
  template <typename Phi, typename Y>
  const Output& update(const Eigen::MatrixBase<Phi>& phi, const Eigen::MatrixBase<Y>& y) {
    const int n = parameter_count();
    if (phi.size() != n || y.size() != output_count()) {
      throw std::invalid_argument("Rls::update: regressor has " + std::to_string(phi.size()) +
                                  " entries and output " + std::to_string(y.size()) +
                                  ", expected " + std::to_string(n) + " and " +
                                  std::to_string(output_count()));
    }
    if (!phi.allFinite() || !y.allFinite()) {
      throw std::invalid_argument("Rls::update: non-finite regressor or output at update " +
                                  std::to_string(updates_));
    }
    // Bounded-trace forgetting: no forgetting while P is already large. trace(P) is carried
    // from update to update (below), recomputed from U and D every kTraceResync updates.
    const double lambda = trace_ > options_.max_covariance_trace ? 1.0 : options_.forgetting_factor;
    if (lambda == 1.0 && options_.forgetting_factor < 1.0) ++frozen_updates_;

    error_.noalias() = y - theta_.transpose() * phi;
    // Bierman's UD measurement update with measurement variance lambda: afterwards
    // U D U^T = P - P phi phi^T P / (lambda + phi^T P phi); dividing D by lambda gives RLS.
    f_.noalias() = u_.transpose() * phi;
    v_ = d_.cwiseProduct(f_);
    // alpha_j = lambda + sum_{i <= j} v_i f_i, all of them first (a chain of additions), then
    // their reciprocals, which do not wait on one another: the update below only multiplies.
    // Its divisions, each on the chain through alpha, were a third of an update at n = 7.
    double alpha = lambda;
    for (int j = 0; j < n; ++j) {
      alpha += v_(j) * f_(j);
      alpha_(j) = alpha;
    }
    inv_alpha_ = alpha_.cwiseInverse();
    d_(0) *= lambda * inv_alpha_(0);
    k_(0) = v_(0);
    for (int j = 1; j < n; ++j) {
      const double p = -f_(j) * inv_alpha_(j - 1);
      d_(j) *= alpha_(j - 1) * inv_alpha_(j);
      for (int i = 0; i < j; ++i) {
        const double uij = u_(i, j);
        u_(i, j) = uij + k_(i) * p;
        k_(i) += v_(j) * uij;
      }
      k_(j) = v_(j);
    }
    const double inv_alpha = inv_alpha_(n - 1);
    // k_ / alpha is the gain K = P phi / (lambda + phi^T P phi).
    theta_.noalias() += (k_ * inv_alpha) * error_.transpose();
    if (lambda < 1.0) d_ *= inv_lambda_;
    // Weighted residual sum: V(t) = lambda V(t-1) + e_prior^2 lambda / alpha (exact for LS).
    loss_ = lambda * loss_ + (lambda * inv_alpha) * error_.cwiseAbs2();
    effective_samples_ = lambda * effective_samples_ + 1.0;
    ++updates_;
    // P+ = (P - k k^T / alpha) / lambda with k = P phi (old P): trace(P+) in O(n) instead of
    // the O(n^2) sum over U and D (a fifth of an update at n = 7). The recursion's rounding
    // is relative to trace(P) and only decides two thresholds; the exact sum every
    // kTraceResync updates keeps it from drifting.
    if (++since_trace_sync_ >= kTraceResync) {
      trace_ = covariance_trace();
      since_trace_sync_ = 0;
    } else {
      trace_ = std::max(0.0, trace_ - k_.squaredNorm() * inv_alpha);
      if (lambda < 1.0) trace_ *= inv_lambda_;
    }
    if (options_.reset_below_trace > 0.0 && trace_ < options_.reset_below_trace) {
      reset_covariance();
    }
    return error_;
  }

  /// Theta (parameters x outputs): column m holds output m's parameters.
  const Parameters& parameters() const { return theta_; }
  /// Sets the parameter estimate (e.g. a prior); P is unchanged.
  template <typename T>
  void set_parameters(const Eigen::MatrixBase<T>& theta) {
    if (theta.rows() != theta_.rows() || theta.cols() != theta_.cols()) {
      throw std::invalid_argument("Rls::set_parameters: wrong size");
    }
    theta_ = theta;
  }
  /// Theta^T phi.
  template <typename Phi>
  Output predict(const Eigen::MatrixBase<Phi>& phi) const {
    return theta_.transpose() * phi;
  }

  /// P = U D U^T (unscaled; symmetric by construction).
  Covariance covariance() const {
    const Covariance p = u_ * d_.asDiagonal() * u_.transpose();
    return 0.5 * (p + p.transpose());  // Bitwise symmetric (the product rounds unevenly).
  }
  double covariance_trace() const {
    double trace = 0.0;
    for (int j = 0; j < parameter_count(); ++j) {
      trace += d_(j) * u_.col(j).head(j + 1).squaredNorm();
    }
    return trace;
  }
  const Covariance& u_factor() const { return u_; }
  const Regressor& d_factor() const { return d_; }
  /// Positive definiteness certificate: every D_j finite and > 0 (U is unit triangular).
  bool covariance_positive_definite() const { return d_.allFinite() && (d_.array() > 0.0).all(); }

  /// Noise variance of each output: weighted residual sum / (effective samples - parameters);
  /// NaN until there are more effective samples than parameters.
  Output noise_variance() const {
    const double dof = effective_samples_ - parameter_count();
    if (dof <= 0.0)
      return Output::Constant(output_count(), std::numeric_limits<double>::quiet_NaN());
    return loss_ / dof;
  }
  /// Covariance of output m's parameters: sigma_m^2 P.
  Covariance parameter_covariance(int output) const {
    return noise_variance()(output) * covariance();
  }
  /// Weighted residual sum of squares per output.
  const Output& loss() const { return loss_; }
  double effective_samples() const { return effective_samples_; }
  long long updates() const { return updates_; }
  /// Updates during which forgetting was suspended because trace(P) was above the bound: a
  /// high share means poor excitation.
  long long frozen_updates() const { return frozen_updates_; }
  const RlsOptions& options() const { return options_; }

  /// P = p0 I (default: initial_covariance), keeping the parameters (covariance reset).
  void reset_covariance(double p0 = 0.0) {
    u_.setIdentity();
    d_.setConstant(p0 > 0.0 ? p0 : options_.initial_covariance);
    trace_ = covariance_trace();
    since_trace_sync_ = 0;
    ++resets_;
  }
  long long resets() const { return resets_; }

 private:
  RlsOptions options_;
  Parameters theta_;
  Covariance u_;
  Regressor d_, f_, v_, k_;
  Regressor alpha_, inv_alpha_;  ///< update()'s alpha_j and 1 / alpha_j
  double inv_lambda_ = 1.0;      ///< 1 / forgetting_factor
  Output error_, loss_;
  double effective_samples_ = 0.0;
  long long updates_ = 0, frozen_updates_ = 0, resets_ = 0;
  static constexpr int kTraceResync = 64;
  double trace_ = 0.0;  ///< trace(P), carried by update() (see there)
  int since_trace_sync_ = 0;
};

using RlsXd = Rls<>;

}  // namespace flexid::ident
