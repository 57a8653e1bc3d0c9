#pragma once
// Private: the exponential integration path of the nonlinear simulator,
// IntegrationMethod::kExponential. See docs/simulator.md, "Fast path".
//
// y' = A y + c tau_total + N(y): A is the linear model of the current friction mode (viscous
// joint friction included while slipping; the hub clamped while stuck), c = [0; M(0)^-1 e0],
// tau_total = held joint torque - Coulomb level * slip direction, and N the quadratic remainder
// (hub-inertia growth, Coriolis, centrifugal terms: zero while stuck since theta' = 0). The linear
// part is integrated exactly with transitions exp(A tau) and phi-functions precomputed for
// tau = T / 2^j (T the sample period); N by ETDRK4 (Cox & Matthews) with an embedded estimate
// (the FSAL stage) choosing the level j per substep. Friction switches are located by bisection
// on the binary grid down to T / 2^28.
#include <Eigen/Dense>
#include <memory>

namespace flexid::model::detail {

/// Everything the fast path needs from the simulator's model (copied at construction).
struct ExponentialModel {
  Eigen::MatrixXd m, k, c;  ///< M(0), K, C (structural damping only).
  Eigen::MatrixXd g;        ///< G = M_nn - K_g (zero when the model is linear).
  Eigen::MatrixXd m_inv, mee_inv;
  Eigen::VectorXd u, b;  ///< M(0)^-1 e0, M_e0.
  double u0 = 0.0;
  Eigen::RowVectorXd deflection_tip_row;
  bool nonlinear = true;
  double viscous = 0.0, coulomb = 0.0, breakaway = 0.0;
  bool stick_slip = false;
  double sample_period_s = 1e-3;
  double relative_tolerance = 1e-6;
  double absolute_tolerance = 1e-9;
  int max_accuracy_level = 12;  ///< Finest substep for accuracy: T / 2^this.
};

/// What one sample period did.
struct ExponentialStepResult {
  int friction_switches = 0;
  double last_switch_offset_s = -1.0;  ///< From the start of the sample; < 0: none.
  long substeps = 0;
  long nonlinear_evaluations = 0;
  double friction_torque_n_m = 0.0;     ///< At the end (holding reaction if stuck).
  double tip_deflection_m = 0.0;        ///< nu(L) at the end (validity watch).
  double mass_determinant_ratio = 1.0;  ///< det M(q) / det M(0) at the end (validity watch).
};

/// Thrown when more than the allowed number of friction switches occur in one sample period.
struct FrictionChatter {
  double offset_s;
};

class ExponentialIntegrator {
 public:
  virtual ~ExponentialIntegrator() = default;
  /// Advances y = [q; q'] (size 2n, in place) over one sample period with joint torque `input`
  /// held. `stuck` and `direction` (+-1 slipping against Coulomb friction, 0 none) are the
  /// friction mode, updated at switches. Does not allocate. Throws FrictionChatter.
  virtual ExponentialStepResult advance(double* y, double input, bool& stuck, double& direction,
                                        int max_switches) = 0;
  /// Mode decision at rest (theta' = 0 or stuck) with the given input, as the CVODES path does.
  virtual void decide_at_rest(double* y, double input, bool& stuck, double& direction) const = 0;
};

/// Fixed-size kernels for N = 1, 2, 4 elements (n = 3, 5, 9), preallocated dynamic otherwise.
std::unique_ptr<ExponentialIntegrator> make_exponential_integrator(const ExponentialModel& model);

}  // namespace flexid::model::detail
