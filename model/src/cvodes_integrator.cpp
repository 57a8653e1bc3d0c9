#include "cvodes_integrator.hpp"

#include <cvodes/cvodes.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <cstdlib>
#include <cstring>

namespace flexid::model::detail {

struct CvodesCallbacks {
  static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    auto* self = static_cast<CvodesIntegrator*>(user);
    return self->system_->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
  }
  static int jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix j, void* user, N_Vector,
                 N_Vector, N_Vector) {
    auto* self = static_cast<CvodesIntegrator*>(user);
    return self->system_->jacobian(t, N_VGetArrayPointer(y), N_VGetArrayPointer(fy),
                                   SUNDenseMatrix_Data(j));
  }
  static int roots(sunrealtype t, N_Vector y, sunrealtype* g, void* user) {
    auto* self = static_cast<CvodesIntegrator*>(user);
    return self->system_->roots(t, N_VGetArrayPointer(y), g);
  }
  // CVODES reports errors (and warnings) here instead of printing them; keep the last error's
  // text for the exception message.
  static void error(int code, const char* module, const char* function, char* msg, void* user) {
    if (code == CV_WARNING) return;
    auto* self = static_cast<CvodesIntegrator*>(user);
    self->last_error_ = std::string(module ? module : "CVODES") + "/" +
                        (function ? function : "?") + ": " + (msg ? msg : "");
  }
};

namespace {
std::string flag_name(int flag) {
  char* name = CVodeGetReturnFlagName(flag);  // malloc'ed by CVODES
  std::string s = name ? name : ("flag " + std::to_string(flag));
  std::free(name);
  return s;
}
}  // namespace

void CvodesIntegrator::check(int flag, const char* function) const {
  if (flag >= 0) return;
  std::string msg = std::string(function) + ": " + flag_name(flag);
  if (!last_error_.empty()) msg += " (" + last_error_ + ")";
  throw CvodesError(msg, flag);
}

CvodesIntegrator::CvodesIntegrator(int n, int roots, OdeSystem* system,
                                   const CvodesSettings& settings)
    : n_(n), roots_(roots), system_(system) {
  if (n < 1 || roots < 0 || system == nullptr) {
    throw std::invalid_argument("CvodesIntegrator: expected n >= 1, roots >= 0 and a system");
  }
  try {
    if (SUNContext_Create(nullptr, &context_) != 0 || context_ == nullptr) {
      throw CvodesError("SUNContext_Create failed", -1);
    }
    y_ = N_VNew_Serial(n, context_);
    if (y_ == nullptr) throw CvodesError("N_VNew_Serial failed", -1);
    N_VConst(0.0, y_);
    matrix_ = SUNDenseMatrix(n, n, context_);
    if (matrix_ == nullptr) throw CvodesError("SUNDenseMatrix failed", -1);
    solver_ = SUNLinSol_Dense(y_, matrix_, context_);
    if (solver_ == nullptr) throw CvodesError("SUNLinSol_Dense failed", -1);
    memory_ = CVodeCreate(settings.method == LinearMultistep::kBdf ? CV_BDF : CV_ADAMS, context_);
    if (memory_ == nullptr) throw CvodesError("CVodeCreate failed", -1);
    check(CVodeSetErrHandlerFn(memory_, &CvodesCallbacks::error, this), "CVodeSetErrHandlerFn");
    check(CVodeInit(memory_, &CvodesCallbacks::rhs, 0.0, y_), "CVodeInit");
    check(CVodeSetUserData(memory_, this), "CVodeSetUserData");
    check(CVodeSStolerances(memory_, settings.relative_tolerance, settings.absolute_tolerance),
          "CVodeSStolerances");
    check(CVodeSetLinearSolver(memory_, solver_, matrix_), "CVodeSetLinearSolver");
    check(CVodeSetJacFn(memory_, &CvodesCallbacks::jac), "CVodeSetJacFn");
    check(CVodeSetMaxNumSteps(memory_, settings.max_steps_per_call), "CVodeSetMaxNumSteps");
    if (settings.max_step > 0.0)
      check(CVodeSetMaxStep(memory_, settings.max_step), "CVodeSetMaxStep");
    if (roots_ > 0) {
      check(CVodeRootInit(memory_, roots_, &CvodesCallbacks::roots), "CVodeRootInit");
      check(CVodeSetNoInactiveRootWarn(memory_), "CVodeSetNoInactiveRootWarn");
    }
  } catch (...) {
    release();
    throw;
  }
}

CvodesIntegrator::~CvodesIntegrator() { release(); }

void CvodesIntegrator::release() noexcept {
  if (memory_ != nullptr) CVodeFree(&memory_);
  if (solver_ != nullptr) SUNLinSolFree(solver_);
  if (matrix_ != nullptr) SUNMatDestroy(matrix_);
  if (y_ != nullptr) N_VDestroy(y_);
  if (context_ != nullptr) SUNContext_Free(&context_);
  memory_ = nullptr;
  solver_ = nullptr;
  matrix_ = nullptr;
  y_ = nullptr;
  context_ = nullptr;
}

void CvodesIntegrator::restart(double t0, const double* y0) {
  std::memcpy(N_VGetArrayPointer(y_), y0, sizeof(double) * n_);
  last_error_.clear();
  if (initialized_) {  // CVodeReInit zeroes the counters: keep the running totals
    long steps = 0, rhs = 0;
    check(CVodeGetNumSteps(memory_, &steps), "CVodeGetNumSteps");
    check(CVodeGetNumRhsEvals(memory_, &rhs), "CVodeGetNumRhsEvals");
    steps_before_restart_ += steps;
    rhs_before_restart_ += rhs;
  }
  check(CVodeReInit(memory_, t0, y_), "CVodeReInit");
  ++restarts_;
  initialized_ = true;
}

CvodesIntegrator::Result CvodesIntegrator::advance(double tout, double* y, double* t_return) {
  if (!initialized_) throw CvodesError("CvodesIntegrator::advance before restart", CV_ILL_INPUT);
  sunrealtype tret = 0.0;
  const int flag = CVode(memory_, tout, y_, &tret, CV_NORMAL);
  check(flag, "CVode");
  std::memcpy(y, N_VGetArrayPointer(y_), sizeof(double) * n_);
  *t_return = tret;
  return flag == CV_ROOT_RETURN ? Result::kFoundRoot : Result::kReachedTime;
}

void CvodesIntegrator::root_info(int* directions) const {
  check(CVodeGetRootInfo(memory_, directions), "CVodeGetRootInfo");
}

double CvodesIntegrator::internal_time() const {
  sunrealtype t = 0.0;
  check(CVodeGetCurrentTime(memory_, &t), "CVodeGetCurrentTime");
  return t;
}

long CvodesIntegrator::total_steps() const {
  long n = 0;
  check(CVodeGetNumSteps(memory_, &n), "CVodeGetNumSteps");
  return steps_before_restart_ + n;
}

long CvodesIntegrator::total_rhs_evaluations() const {
  long n = 0;
  check(CVodeGetNumRhsEvals(memory_, &n), "CVodeGetNumRhsEvals");
  return rhs_before_restart_ + n;
}

}  // namespace flexid::model::detail

namespace flexid::model::detail {

CvodesStatistics CvodesIntegrator::statistics() const {
  CvodesStatistics st;
  st.steps = total_steps();
  st.rhs_evaluations = total_rhs_evaluations();
  st.restarts = restarts_;
  long v = 0;
  check(CVodeGetNumErrTestFails(memory_, &v), "CVodeGetNumErrTestFails");
  st.error_test_failures = v;
  check(CVodeGetNumNonlinSolvConvFails(memory_, &v), "CVodeGetNumNonlinSolvConvFails");
  st.nonlinear_convergence_failures = v;
  check(CVodeGetNumJacEvals(memory_, &v), "CVodeGetNumJacEvals");
  st.jacobian_evaluations = v;
  sunrealtype h = 0.0;
  check(CVodeGetLastStep(memory_, &h), "CVodeGetLastStep");
  st.last_step_s = h;
  int q = 0;
  check(CVodeGetLastOrder(memory_, &q), "CVodeGetLastOrder");
  st.last_order = q;
  return st;
}

}  // namespace flexid::model::detail
