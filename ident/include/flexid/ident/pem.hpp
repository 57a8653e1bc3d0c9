#pragma once
// Black-box polynomial identification (MATLAB's arx / armax / oe):
//  - ARX by batch least squares (Householder QR of the regressor matrix, never the normal
//    equations) or by recursive least squares;
//  - ARMAX and OE by the prediction-error method: Levenberg-Marquardt on the one-step
//    prediction error. ARMAX is iterated from the lower-cost of two starts, a two-stage
//    (Hannan-Rissanen) high-order-ARX estimate and the OE estimate; OE starts from ARX
//    and Steiglitz-McBride passes. C (ARMAX) and F (OE) are kept stable by reflecting roots.
//  - Every regression and Gauss-Newton system is solved in the difference basis
//    (1 - q^-1)^k x(t - lag), not on the lagged signals: at 1 kHz, where every pole of a flexible
//    arm sits near z = 1, the lagged regressors are nearly collinear (condition ~1e12, J^T J
//    numerically singular); the results are returned as ordinary q^-1 coefficients.
// Parameter covariance sigma^2 (J^T J)^-1 and standard deviations; an order scan with
// AIC/BIC/FPE. Seed ch. 5 uses ARMAX(6,6,4,1) at 1 ms from joint angle to tip.
#include <Eigen/Dense>
#include <functional>
#include <optional>
#include <string_view>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/ident/polynomial_model.hpp"
#include "flexid/ident/rls.hpp"
#include "flexid/ident/validation.hpp"

namespace flexid::ident {

struct ArxOptions {
  int na = 2, nb = 2, nk = 1;
  /// Residual tests (whiteness, input correlation) in the report.
  bool residual_tests = true;
  ResidualTestOptions residual_options{};
};

/// Levenberg-Marquardt iteration limit of ARMAX and OE: high enough that the shipped joint-loop
/// PRBS log converges (ARMAX(6,6,4,1) needs 122 iterations there, 0.13 s); a fit that reaches it
/// is reported as not converged.
inline constexpr int kDefaultMaxIterations = 1000;

struct ArmaxOptions {
  int na = 2, nb = 2, nc = 2, nk = 1;
  int max_iterations = kDefaultMaxIterations;
  /// Converged when the relative cost decrease of an accepted step is below this...
  double function_tolerance = 1e-10;
  /// ... or the step is below parameter_tolerance * (|theta| + parameter_tolerance).
  double parameter_tolerance = 1e-9;
  /// ... or the step, measured in parameter standard deviations (sqrt(d^T J^T J d) / sigma),
  /// is below this: further iterations move the estimate by a negligible fraction of its own
  /// uncertainty (MATLAB stops far earlier, at a 0.01 % expected improvement). When no damped
  /// step lowers the cost any more, the fit counts as converged if the undamped Gauss-Newton
  /// step is under max(10 step_tolerance_sd, 0.1) standard deviations (the cost's rounding at
  /// 1 kHz; else termination is kNoProgress).
  double step_tolerance_sd = 1e-3;
  /// Order of each polynomial of the high-order ARX used to start; 0 chooses
  /// min(max(20, 2 (na + nc)), N / 20).
  int initial_arx_order = 0;
  /// Iterate from this model only (MATLAB's armax(data, init_sys)), e.g. to refine an earlier
  /// estimate on new data; its orders must be na, nb, nc, nk. Unset: the better (lower cost) of
  /// two starts, Hannan-Rissanen and output error.
  std::optional<PolynomialModel> initial_model;
  /// Start from a subspace model instead (fit_n4sid of order na, ident/subspace.hpp): B/A of
  /// its transfer function, C = A (white output noise) when nc >= na, else the MA part of the
  /// equation error (as the OE start); the default starts when n4sid fails. Costs an n4sid fit
  /// of the data (about 0.3 s at 20 k samples).
  bool subspace_start = false;
  bool residual_tests = true;
  ResidualTestOptions residual_options{};
  /// Polled once per iteration; true stops at the current (best so far) estimate, reported as
  /// Termination::kInterrupted (flexid identify on SIGINT).
  std::function<bool()> stop_requested{};
};

struct OeOptions {
  int nb = 2, nf = 2, nk = 1;
  int max_iterations = kDefaultMaxIterations;
  double function_tolerance = 1e-10;
  double parameter_tolerance = 1e-9;
  double step_tolerance_sd = 1e-3;  ///< As in ArmaxOptions.
  /// As ArmaxOptions::subspace_start (order nf), instead of Steiglitz-McBride.
  bool subspace_start = false;
  bool residual_tests = true;
  ResidualTestOptions residual_options{};
  std::function<bool()> stop_requested{};  ///< As in ArmaxOptions.
};

/// A fitted polynomial model with its uncertainty and report.
struct PolynomialFit {
  PolynomialModel model;
  /// Covariance of model.parameters() (order [a, b, c, f]) and its square-root diagonal.
  Eigen::MatrixXd covariance;
  Eigen::VectorXd standard_deviations;
  /// Innovation variance estimate: sum e^2 / (N - d).
  double noise_variance = 0.0;
  FitReport report;
};
using ArxFit = PolynomialFit;
using ArmaxFit = PolynomialFit;
using OeFit = PolynomialFit;

/// Throws std::invalid_argument for bad input: lengths differ, non-finite samples, orders out
/// of range (na >= 0, nb >= 1, nk >= 0), fewer samples than the orders need, constant input.
ArxFit fit_arx(const Eigen::Ref<const Eigen::VectorXd>& u,
               const Eigen::Ref<const Eigen::VectorXd>& y, double ts,
               const ArxOptions& options = {});
/// The same regression by RLS (one pass over the log); with forgetting_factor = 1 and a large
/// initial covariance it agrees with fit_arx up to the prior.
ArxFit fit_arx_rls(const Eigen::Ref<const Eigen::VectorXd>& u,
                   const Eigen::Ref<const Eigen::VectorXd>& y, double ts,
                   const ArxOptions& options = {}, const RlsOptions& rls = {});
ArmaxFit fit_armax(const Eigen::Ref<const Eigen::VectorXd>& u,
                   const Eigen::Ref<const Eigen::VectorXd>& y, double ts,
                   const ArmaxOptions& options = {});
OeFit fit_oe(const Eigen::Ref<const Eigen::VectorXd>& u, const Eigen::Ref<const Eigen::VectorXd>& y,
             double ts, const OeOptions& options = {});

/// Dataset overloads: columns by name (std::out_of_range names a missing column), Ts from the
/// dataset.
ArxFit fit_arx(const datasets::Dataset& data, std::string_view input, std::string_view output,
               const ArxOptions& options = {});
ArmaxFit fit_armax(const datasets::Dataset& data, std::string_view input, std::string_view output,
                   const ArmaxOptions& options = {});
OeFit fit_oe(const datasets::Dataset& data, std::string_view input, std::string_view output,
             const OeOptions& options = {});

/// Validates fit.model on held-out data and stores the result in fit.report.validation_*. The
/// initial condition is estimated by default (ValidationOptions): held-out data start in
/// motion. Throws std::invalid_argument as validate() does; its warnings join the report's,
/// prefixed "validation: ".
void attach_validation(PolynomialFit& fit, const Eigen::Ref<const Eigen::VectorXd>& u,
                       const Eigen::Ref<const Eigen::VectorXd>& y,
                       const ValidationOptions& options = {});

struct OrderScanEntry {
  std::string structure;
  int na = 0, nb = 0, nc = 0, nf = 0, nk = 0, parameters = 0;
  double loss = 0.0, aic = 0.0, bic = 0.0, fpe = 0.0;
  /// Simulation fit on the validation data when given, else on the estimation data.
  double fit_percent = 0.0;
  Termination termination = Termination::kDirect;
};
struct OrderScan {
  std::vector<OrderScanEntry> entries;
  int best_aic = -1, best_bic = -1, best_fpe = -1;  ///< Indices into entries.
};
/// ARX over na in [na_min, na_max], nb in [nb_min, nb_max], fixed nk; one common sample range
/// (from the largest orders) so the criteria compare like with like.
OrderScan scan_arx_orders(const Eigen::Ref<const Eigen::VectorXd>& u,
                          const Eigen::Ref<const Eigen::VectorXd>& y, double ts, int na_min,
                          int na_max, int nb_min, int nb_max, int nk = 1);
/// ARMAX for each candidate structure.
OrderScan scan_armax_orders(const Eigen::Ref<const Eigen::VectorXd>& u,
                            const Eigen::Ref<const Eigen::VectorXd>& y, double ts,
                            const std::vector<ArmaxOptions>& candidates);

}  // namespace flexid::ident
