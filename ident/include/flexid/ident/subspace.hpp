#pragma once
// Subspace identification of a discrete multi-output state-space model (MATLAB's n4sid):
//
//   x(t+1) = A x(t) + B u(t),   y(t) = C x(t) + D u(t),   x(0) = x0
//
// from N samples of m inputs u and p outputs Y (e.g. torque -> tip_m, joint_angle_rad and the
// three gauges of a flexible arm), without iterations or a starting model.
//
// Algorithm: PO-MOESP (past-outputs MOESP, Verhaegen 1994; Verhaegen & Verdult, "Filtering and
// System Identification", 2007, ch. 9.6): the past inputs and outputs are the instruments.
//  1. Each input and output channel is scaled to unit RMS (not detrended: remove offsets first).
//  2. Block Hankel matrices of s block rows (the horizon) of the future inputs Uf, the past data
//     Wp = [Up; Yp] and the future outputs Yf; the LQ factorization of [Uf; Wp; Yf] gives L32,
//     the part of Yf explained by the past once the future inputs are projected out. L32's
//     column space is that of the extended observability matrix Gamma_s = [C; CA; ...;
//     CA^(s-1)] (instrumented: unbiased under output noise that is uncorrelated with the past,
//     unlike plain MOESP). The triangular factor L is the Cholesky factor of the Hankel matrix's
//     Gram matrix, built from lag sums of the data without forming the Hankel matrix
//     (O(N s (m + p)^2)); when that Gram matrix is ill-conditioned (noise-free data of an exactly
//     low order), the Householder QR of the Hankel matrix's transpose (only R kept) instead.
//  3. SVD of L32 (JacobiSVD): the singular values (all of them are reported) show the order as
//     the largest gap on a log scale; Gamma_s = U_n S_n^(1/2).
//  4. C is Gamma_s's first block row; A solves the shift invariance
//     Gamma_s(1:s-1) A = Gamma_s(2:s) by least squares.
//  5. B, D (when estimated) and x0 are linear in the simulated output
//     y(t) = C A^t x0 + sum_k C A^(t-1-k) B u(k) + D u(t): one linear least-squares problem on
//     the simulation error of all outputs (each weighted by 1 / its RMS), solved by an
//     incremental Householder QR of the regressor and a complete orthogonal decomposition of
//     its triangular factor (the minimum-norm solution where the data do not determine x0).
// PO-MOESP rather than N4SID's oblique projection: the same consistency for open-loop data, and
// its state basis comes from the observability matrix alone, so A and C do not depend on the
// state-sequence estimate; B, D, x0 are then fitted to the simulation error, which is what a
// model used for simulation and control design should minimize.
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

struct N4sidOptions {
  /// Model order; 0 chooses it from the largest gap of log10 singular values among orders
  /// 1..max_order.
  int order = 0;
  /// Largest order considered when order == 0 (10: the rigid mode and four flexible modes of an
  /// arm); also what the default horizon is sized for.
  int max_order = 10;
  /// Block rows s of the Hankel matrices (past and future each span s samples); 0 chooses
  /// max(ceil(180 / (m + p)), 2 ceil(n / p) + 2) with n the order (or max_order): a Hankel
  /// matrix of about 360 rows, 60 block rows for one input and two outputs (at 1 kHz the arm's
  /// lightly damped modes need tens of samples of horizon: 12 block rows fit the shipped
  /// joint-loop log's held-out tip 81 % at best, the default 56 fit it 98.2 %); reduced (with a
  /// warning) while the data are too short (fewer than 10 x as many columns as rows), never below
  /// ceil(n / p) + 1. Explicit: needs s >= ceil(n / p) + 1 and N >= 2 s + 2 s (m + p) - 1.
  int horizon = 0;
  /// Estimate the feedthrough D; false (the default) fixes D = 0, a strictly proper model (the
  /// arm's torque -> outputs: no output moves within the sample a torque is applied).
  bool estimate_d = false;
  /// Poles with |z| > 1 are reflected into the unit circle (z -> 1 / conj(z)) and B, D, x0
  /// re-estimated; false (the default) keeps them and reports them in warnings and
  /// N4sidFit::stable.
  bool enforce_stability = false;
};

struct N4sidFit {
  Eigen::MatrixXd A, B, C, D;  ///< D is p x m (zero unless estimate_d).
  Eigen::VectorXd x0;          ///< Initial state of the estimation data (least squares).
  double ts = 0.0;
  int order = 0;
  int horizon = 0;  ///< Block rows s used.
  /// Singular values of L32 (p s of them), largest first: the order shows as their largest gap.
  Eigen::VectorXd singular_values;
  /// log10(sigma_n / sigma_(n+1)) at the chosen order (decades).
  double order_gap_decades = 0.0;
  /// Per output, simulation from x0 on the estimation data: 100 (1 - ||y - yhat|| /
  /// ||y - mean y||) (MATLAB's compare).
  Eigen::VectorXd fit_percent;
  /// Per output on held-out data (attach_validation; x0 estimated there); empty without.
  Eigen::VectorXd validation_fit_percent;
  Eigen::VectorXcd poles;  ///< Eigenvalues of A.
  bool stable = false;     ///< Every pole strictly inside the unit circle.
  int samples = 0;
  /// Unstable poles, an order at the max_order bound, a horizon reduced for short data, ...
  std::vector<std::string> warnings;

  /// The discrete LinearModel (A, B, C, D) at ts.
  model::LinearModel model() const;
};

/// Fits u (N x m) -> Y (N x p) at sample period ts. Throws std::invalid_argument naming the
/// parameter and what was expected: sizes that disagree, no columns, non-finite samples, a zero
/// input or constant output column, ts <= 0, order / max_order / horizon out of range, or N too
/// small for the horizon.
N4sidFit fit_n4sid(const Eigen::Ref<const Eigen::MatrixXd>& u,
                   const Eigen::Ref<const Eigen::MatrixXd>& Y, double ts,
                   const N4sidOptions& options = {});

/// Per-output simulation fit % of a discrete model on data, from the initial state that fits
/// all outputs best (linear least squares, each output weighted by 1 / its RMS); the state is
/// returned in x0 when given. Throws std::invalid_argument as fit_n4sid does for bad data.
Eigen::VectorXd simulation_fit_percent(const model::LinearModel& m,
                                       const Eigen::Ref<const Eigen::MatrixXd>& u,
                                       const Eigen::Ref<const Eigen::MatrixXd>& Y,
                                       Eigen::VectorXd* x0 = nullptr);

/// Stores the per-output validation fit (x0 estimated) of fit on held-out data.
void attach_validation(N4sidFit& fit, const Eigen::Ref<const Eigen::MatrixXd>& u,
                       const Eigen::Ref<const Eigen::MatrixXd>& Y);

/// The fit in the shape every estimator reports (method, structure, samples, parameters, the
/// first output's simulation fits, the warnings), for code that prints or binds FitReport.
FitReport n4sid_report(const N4sidFit& fit);

/// The model file (docs/model-format.md, kind state_space, discrete): inputs and outputs as the
/// log columns (one per column of B / row of C), method "n4sid (PO-MOESP)", fit.percent the
/// first output's (validation when attached), and under details the order, horizon, singular
/// values, the gap, the per-output fits, the poles and x0. Provenance is the caller's to add.
/// Throws std::invalid_argument when the names do not match the matrices.
datasets::ModelFile n4sid_model_file(const N4sidFit& fit, const std::vector<std::string>& inputs,
                                     const std::vector<std::string>& outputs);

/// An identification run as `flexid identify n4sid` and Python's identify_n4sid make it (one
/// owner, so both give the same model number for number): the fit, the validation on held-out
/// data when given (both or neither), and the model file (provenance is the caller's to add).
struct N4sidIdentification {
  N4sidFit fit;
  datasets::ModelFile file;
};
N4sidIdentification identify_n4sid(const Eigen::Ref<const Eigen::MatrixXd>& u,
                                   const Eigen::Ref<const Eigen::MatrixXd>& Y, double ts,
                                   const N4sidOptions& options,
                                   const std::vector<std::string>& inputs,
                                   const std::vector<std::string>& outputs,
                                   const Eigen::MatrixXd* u_validation = nullptr,
                                   const Eigen::MatrixXd* y_validation = nullptr);

}  // namespace flexid::ident
