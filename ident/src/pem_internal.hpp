#pragma once
// Internals shared by the pem*.cpp sources (not installed): regressors, checks, reports, ARX.
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "flexid/ident/pem.hpp"

namespace flexid::ident::detail {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// --- Regressors in the difference basis (pem_regressors.cpp) -----------------------------------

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

MatrixXd difference_basis(const std::vector<Block>& blocks);
void difference_jacobian(const std::vector<Block>& blocks, int t0, MatrixXd& j, VectorXd& work);

/// Buffers of difference_normal_equations, reused across calls.
struct NormalEquationsWorkspace {
  /// Rows per chunk. A chunk kept under 96 KiB (below glibc's mmap threshold; 1024 rows at 12
  /// columns) was tried: fit_arx at 64 k samples took 8.9 ms against 3.1 ms at 2048 rows, but
  /// under the default allocator, whose timings swing as much from run to run
  /// (docs/benchmarks.md), so nothing was shown either way; 2048 was kept.
  static constexpr Eigen::Index kRows = 2048;
  VectorXd chunk_storage;  ///< kRows x d, column-major, for any d up to its size / kRows
  VectorXd window;
  /// This thread's buffers, kept between fits: a fit forms normal equations ten times or more
  /// (starts, iterations), and fresh buffers of 0.2-0.7 MB each came from the kernel every time
  /// under glibc's default thresholds (~12 us per 4 KiB page). Bounded by kRows times the
  /// largest column count the thread has used.
  static NormalEquationsWorkspace& for_this_thread();
};

/// The signal-length buffers of the prediction-error fits (pem.cpp) and of their report
/// (finish_report), this thread's, kept between fits like Pinocchio's Data: a 64 k-sample
/// ARMAX fit touched ~2 100 fresh pages (~12 us each) when each iteration and the report made
/// their own. finish_report, the end of every fit, releases them all when together they hold
/// more than kKeepBytes, so one long record does not pin its memory for the thread's life.
/// Each member has one user at a time (the comments say whose).
struct SignalScratch {
  static constexpr Eigen::Index kKeepBytes = Eigen::Index{64} << 20;
  VectorXd yf, uf, ef, e, e_t;                 // iterate_armax
  VectorXd work;                               // prediction_errors_into's B/F u (also the report's)
  VectorXd sm_y, sm_u, sm_sim;                 // steiglitz_mcbride
  VectorXd ehat, start_e;                      // hannan_rissanen_start; the comparison of starts
  VectorXd u, y;                               // fit_armax's copies of its signals
  VectorXd report_e, report_yhat, report_sim;  // finish_report
  static SignalScratch& for_this_thread();
  void release_if_large();
};

/// gram (d x d; its lower triangle) += J^T J: the blocked kernel of gram_kernel.cpp.
void gram_update(const Eigen::Ref<const MatrixXd, 0, Eigen::OuterStride<>>& j, MatrixXd& gram);

void difference_normal_equations(const std::vector<Block>& blocks, int t0,
                                 const Eigen::Ref<const VectorXd>& r, MatrixXd& gram,
                                 VectorXd& grad, NormalEquationsWorkspace& ws);
bool solve_scaled(const MatrixXd& g, const VectorXd& rhs, double mu, VectorXd& x);
double scaled_rcond(const MatrixXd& g);

/// The information an estimate's covariance comes from: the Gram matrix of the difference-basis
/// Jacobian and the basis M (covariance of theta = M alpha: sigma^2 M G^-1 M^T).
struct Information {
  MatrixXd gram, basis;
};

MatrixXd covariance_from_information(const Information& info, double sigma2);

// --- Argument checks and reports (pem_report.cpp) ----------------------------------------------

std::string number(double v);
void check_signals(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y,
                   double ts, const char* who);
void check_orders(int na, int nb, int nc, int nf, int nk, const char* who);
void check_samples(Eigen::Index n, int t0, int d, const char* who);
PolynomialModel make_structure(int na, int nb, int nc, int nf, int nk, double ts);
void finish_report(PolynomialFit& fit, const Eigen::Ref<const VectorXd>& u,
                   const Eigen::Ref<const VectorXd>& y, int t0, const Information* info,
                   bool residual_tests, const ResidualTestOptions& ro);
void pick_best(OrderScan& scan);

// --- ARX (pem_arx.cpp) --------------------------------------------------------------------------

struct ArxCore {
  VectorXd theta;
  Information info;  ///< For the covariance.
  double rank_ratio = 1.0;
  int rank = 0;
  bool qr = true;  ///< Solved by the QR (else the normal equations, arx_least_squares).
};

ArxCore arx_qr(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y, int na,
               int nb, int nk, int t0);
int arx_start(int na, int nb, int nk);
ArxCore arx_least_squares(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const VectorXd>& y,
                          int na, int nb, int nk, int t0);

}  // namespace flexid::ident::detail
