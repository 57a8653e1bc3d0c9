#pragma once
// Private RAII wrapper around one SUNDIALS CVODES integrator with a dense direct linear solver,
// an analytic Jacobian and optional root functions. Every return code is checked; failures
// become exceptions naming the CVODES function and flag (e.g. "CVode: CV_TOO_MUCH_WORK").
// Nothing here allocates after construction except on the error path.
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>

#include <stdexcept>
#include <string>

namespace flexid::model::detail {

/// The ODE y' = f(t, y) seen through raw column-major arrays (sizes fixed at construction).
class OdeSystem {
 public:
  virtual ~OdeSystem() = default;
  /// Return 0 on success, > 0 for a recoverable failure (CVODES retries with a smaller step),
  /// < 0 to stop the integration.
  virtual int rhs(double t, const double* y, double* ydot) = 0;
  /// Dense Jacobian df/dy, column-major with leading dimension n.
  virtual int jacobian(double t, const double* y, const double* fy, double* jac) = 0;
  /// Root functions g(t, y) (only called if roots > 0).
  virtual int roots(double t, const double* y, double* g) {
    (void)t;
    (void)y;
    (void)g;
    return 0;
  }
};

/// CVODES failed; what() names the function and flag; flag() is the raw return code.
class CvodesError : public std::runtime_error {
 public:
  CvodesError(const std::string& what, int flag) : std::runtime_error(what), flag_(flag) {}
  int flag() const { return flag_; }

 private:
  int flag_;
};

/// Counters since the last restart unless noted.
struct CvodesStatistics {
  long steps = 0, rhs_evaluations = 0, restarts = 0;  // running totals
  long error_test_failures = 0, nonlinear_convergence_failures = 0, jacobian_evaluations = 0;
  double last_step_s = 0.0;
  int last_order = 0;
};

enum class LinearMultistep { kBdf, kAdams };

struct CvodesSettings {
  LinearMultistep method = LinearMultistep::kBdf;
  double relative_tolerance = 1e-8;
  double absolute_tolerance = 1e-10;
  long max_steps_per_call = 100000;
  double max_step = 0.0;  ///< 0: unlimited.
};

class CvodesIntegrator {
 public:
  enum class Result { kReachedTime, kFoundRoot };

  /// n states, `roots` root functions. `system` must outlive the integrator.
  CvodesIntegrator(int n, int roots, OdeSystem* system, const CvodesSettings& settings);
  ~CvodesIntegrator();
  CvodesIntegrator(const CvodesIntegrator&) = delete;
  CvodesIntegrator& operator=(const CvodesIntegrator&) = delete;

  /// (Re)starts the integration at t0 from y0 (n values): order 1, fresh step-size estimate.
  void restart(double t0, const double* y0);
  /// Integrates towards tout (CV_NORMAL: the internal time may pass tout, the result is
  /// interpolated). Writes y(t_return) into y and the reached time into t_return; stops early
  /// at a root of the root functions.
  Result advance(double tout, double* y, double* t_return);
  /// After kFoundRoot: which root functions crossed (n_roots ints; +1 rising, -1 falling).
  void root_info(int* directions) const;
  /// Internal time of the integrator (>= the last returned time).
  double internal_time() const;
  /// Running totals since construction (across restarts).
  long total_steps() const;
  long total_rhs_evaluations() const;
  long restarts() const { return restarts_; }
  CvodesStatistics statistics() const;
  int size() const { return n_; }

 private:
  void check(int flag, const char* function) const;
  void release() noexcept;

  int n_, roots_;
  OdeSystem* system_;
  SUNContext context_ = nullptr;
  N_Vector y_ = nullptr;
  SUNMatrix matrix_ = nullptr;
  SUNLinearSolver solver_ = nullptr;
  void* memory_ = nullptr;  // CVODES memory
  bool initialized_ = false;
  long steps_before_restart_ = 0, rhs_before_restart_ = 0, restarts_ = 0;
  mutable std::string last_error_;

  friend struct CvodesCallbacks;
};

}  // namespace flexid::model::detail
