#pragma once
// Model validation: normalized fit, residual whiteness and input-residual independence
// (MATLAB's compare and resid), and the fit report every estimator returns.
#include <Eigen/Dense>
#include <optional>
#include <string>
#include <vector>

#include "flexid/ident/polynomial_model.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

/// How a simulation or predictor starts on validation data (MATLAB compare's InitialCondition).
enum class InitialCondition {
  /// Zero state: every sample before the first is taken as zero ('z'). Right only for data
  /// that start at rest.
  kZero,
  /// The initial state that fits the data best ('e'): the response is linear in x0, so x0 is
  /// a linear least-squares estimate on the same data (minimum norm where the data cannot tell
  /// states apart).
  kEstimate,
};
/// "zero" or "estimate".
std::string to_string(InitialCondition ic);

/// Which yhat a fit % refers to: pure simulation (horizon 0, no measured outputs used) or the
/// k-step-ahead prediction (horizon k >= 1), and how it was started.
struct Fit {
  double percent = 0.0;
  int horizon = 0;
  InitialCondition initial_condition = InitialCondition::kZero;
  /// "simulation" or "k-step prediction", followed by ", x0 estimated" when the initial
  /// condition was estimated.
  std::string label() const;
};

/// 100 (1 - ||y - yhat|| / ||y - mean(y)||) (NRMSE fit, MATLAB's compare). Can be negative.
/// Throws std::invalid_argument on a length mismatch, fewer than 2 samples, non-finite data
/// or a constant y (the fit is undefined).
double fit_percent(const Eigen::Ref<const Eigen::VectorXd>& y,
                   const Eigen::Ref<const Eigen::VectorXd>& yhat);

struct ResidualTestOptions {
  int max_lag = 25;
  double confidence = 0.99;
  /// Samples at the start skipped (initial-condition transient of the predictor).
  int skip_samples = 0;
};

struct ResidualTest {
  int samples = 0;
  int max_lag = 0;
  double confidence = 0.99;
  /// Normalized residual autocorrelation r_ee(k), k = 0..max_lag (r_ee(0) = 1).
  Eigen::VectorXd autocorrelation;
  /// Normalized input-residual cross-correlation r_ue(k) = E[u(t) e(t+k)]/(s_u s_e) for
  /// k = -max_lag..max_lag (index k + max_lag). Empty when no input was given.
  Eigen::VectorXd cross_correlation;
  /// The +- bound for a single lag at `confidence` (z / sqrt(N); 2.58/sqrt(N) for 99 %).
  double bound = 0.0;
  int autocorrelation_violations = 0;    ///< Lags 1..max_lag outside +-bound.
  int cross_correlation_violations = 0;  ///< Lags outside +-bound.
  /// Ljung-Box portmanteau N(N+2) sum r_ee(k)^2/(N-k) over k = 1..max_lag, and the chi-square
  /// quantile it is compared with.
  double ljung_box_statistic = 0.0, ljung_box_threshold = 0.0;
  /// N sum r_ue(k)^2 over all lags, against chi-square(2 max_lag + 1).
  double cross_statistic = 0.0, cross_threshold = 0.0;
  bool white = false;       ///< Ljung-Box test passes.
  bool independent = true;  ///< Cross-correlation test passes (true without input).
  std::string brief() const;
};

/// Residual tests; u may be empty (autocorrelation only). Throws std::invalid_argument when
/// there are fewer than 2 max_lag + 10 samples or data are not finite.
ResidualTest residual_test(const Eigen::Ref<const Eigen::VectorXd>& residuals,
                           const Eigen::Ref<const Eigen::VectorXd>& u,
                           const ResidualTestOptions& options = {});

enum class Termination {
  kConverged,      ///< A convergence tolerance was met.
  kMaxIterations,  ///< Stopped at max_iterations; the estimate may be improvable.
  kNoProgress,     ///< No step reduced the cost (LM damping saturated).
  kDirect,         ///< Non-iterative estimate (least squares, RLS).
  kFailed,         ///< Numerical failure; the model is the best one found before it.
  kInterrupted,    ///< Stopped on request (SIGINT); the model is the best one found so far.
};
std::string to_string(Termination t);

/// What every fit returns besides the model (modelled on Ceres' Solver::Summary).
struct FitReport {
  std::string method;     ///< "arx (QR)", "armax (PEM, LM)", ...
  std::string structure;  ///< "ARMAX(6,6,4,1)".
  Termination termination = Termination::kDirect;
  std::string message;
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;  ///< 1/2 sum e^2 over the estimation data.
  int samples = 0, parameters = 0;
  /// On the estimation data: one-step prediction (absent for models without a noise model,
  /// e.g. grey-box state space) and simulation.
  std::optional<Fit> prediction_fit;
  Fit simulation_fit{0.0, 0};
  /// Loss V = mean e^2 and the information criteria on the estimation data
  /// (AIC = N ln V + 2d, BIC = N ln V + d ln N, FPE = V (1 + d/N) / (1 - d/N)).
  double loss = 0.0, aic = 0.0, bic = 0.0, fpe = 0.0;
  std::optional<ResidualTest> residuals;
  /// Validation data (when given): simulation and one-step prediction fit, residual tests.
  /// The fits' labels say how they were started (Fit::initial_condition).
  std::optional<Fit> validation_simulation_fit, validation_prediction_fit;
  std::optional<ResidualTest> validation_residuals;
  /// Poor excitation, near-cancelling pole/zero pairs, unstable model, ...
  std::vector<std::string> warnings;

  bool converged() const {
    return termination == Termination::kConverged || termination == Termination::kDirect;
  }
  /// One line: method, structure, termination, iterations, cost, fits, whiteness, warnings.
  std::string brief() const;
  /// Several lines for people.
  std::string full_report() const;
};

/// Adds warnings about a discrete input-output model: unstable poles, pole/zero pairs closer
/// than cancel_tolerance (relative, in z), poles on the negative real axis (no ZOH inverse).
void add_model_warnings(const model::TransferFunction& g, std::vector<std::string>& warnings,
                        double cancel_tolerance = 1e-3);

struct ValidationOptions {
  /// Estimated by default, as in MATLAB's compare: held-out data (a later time range of the
  /// same log, or another log) usually start in motion, and a zero initial state is then wrong
  /// by a whole transient that has nothing to do with the model's quality.
  InitialCondition initial_condition = InitialCondition::kEstimate;
  /// Horizon k >= 1 of the prediction fit (1: the one-step predictor whose errors are the PEM
  /// residuals). The residual tests always use the one-step predictor.
  int horizon = 1;
  ResidualTestOptions residual_options{};
};

/// Fits (simulation and k-step prediction) and residual tests of a model on data.
struct Validation {
  Fit simulation, prediction;
  ResidualTest residuals;
  Eigen::VectorXd simulated, predicted;  ///< predicted: at the prediction fit's horizon.
  InitialCondition initial_condition = InitialCondition::kZero;
  /// kEstimate: the estimated initial state of the simulation, in the coordinates of the
  /// state-space model validated, or of to_linear_model(m) for a polynomial model. Empty for
  /// kZero.
  Eigen::VectorXd x0;
  /// Constant input (the fit then scores only the free response), an initial state the data
  /// do not determine fully, residual tests on fewer lags than asked for short data.
  std::vector<std::string> warnings;
  /// Lines for people: the fits, their labels, the initial condition, the residual tests and
  /// the warnings.
  std::string report() const;
};
/// Validates a polynomial model on data. Throws std::invalid_argument for a length mismatch,
/// non-finite data (naming the sample), horizon < 1, a constant y (fit % undefined), or fewer
/// samples than validating the model needs (the message says how many). Short data get the
/// residual tests on fewer lags (a warning), not an error.
Validation validate(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                    const Eigen::Ref<const Eigen::VectorXd>& y,
                    const ValidationOptions& options = {});
/// A state-space model has no noise model here: simulation only (the prediction fit is the
/// simulation fit, horizon 0). u is samples x inputs, y samples x 1 (the model's first output
/// is compared).
Validation validate(const model::LinearModel& m, const Eigen::Ref<const Eigen::MatrixXd>& u,
                    const Eigen::Ref<const Eigen::VectorXd>& y,
                    const ValidationOptions& options = {});
/// k-step-ahead prediction fit (k >= 1) or simulation fit (k = 0).
Fit fit_at_horizon(const PolynomialModel& m, const Eigen::Ref<const Eigen::VectorXd>& u,
                   const Eigen::Ref<const Eigen::VectorXd>& y, int k,
                   InitialCondition initial_condition = InitialCondition::kEstimate);

/// A response started from a least-squares initial condition.
struct InitialStateFit {
  Eigen::VectorXd response;  ///< yhat with the estimated initial condition.
  /// The initial state (simulation) or the coefficients of the predictor's initial-condition
  /// polynomial (prediction, see predict_from_estimated_state).
  Eigen::VectorXd x0;
  int rank = 0;  ///< Numerical rank of the least-squares problem (< x0.size(): not all of x0 is
                 ///< identifiable from these data; the minimum-norm x0 is returned).
};
/// Output of a discrete model (first output) from the initial state x0 that minimizes
/// ||y - yhat||: yhat = lsim(m, u, 0) + O x0 with O the free-response matrix (rows C A^t).
/// u: samples x inputs.
InitialStateFit simulate_from_estimated_state(const model::LinearModel& m,
                                              const Eigen::Ref<const Eigen::MatrixXd>& u,
                                              const Eigen::Ref<const Eigen::VectorXd>& y);
/// B/(A F) u from an estimated initial state; x0 in the coordinates of to_linear_model(m).
InitialStateFit simulate_from_estimated_state(const PolynomialModel& m,
                                              const Eigen::Ref<const Eigen::VectorXd>& u,
                                              const Eigen::Ref<const Eigen::VectorXd>& y);
/// k-step prediction (k >= 1) with the predictor's initial condition estimated: the unknown
/// samples before the first one add P(q^-1)/(C F) delta(t) to the zero-initial prediction, with
/// deg P below the predictor's order, so P's coefficients (returned as x0) are a linear
/// least-squares fit of the k-step prediction errors.
InitialStateFit predict_from_estimated_state(const PolynomialModel& m,
                                             const Eigen::Ref<const Eigen::VectorXd>& u,
                                             const Eigen::Ref<const Eigen::VectorXd>& y, int k);

/// Standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9).
double normal_quantile(double p);
/// Chi-square quantile by Wilson-Hilferty (relative error < 1 % for dof >= 3).
double chi_square_quantile(double p, int dof);

}  // namespace flexid::ident
