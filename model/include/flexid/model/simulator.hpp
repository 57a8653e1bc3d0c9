#pragma once
// Nonlinear simulator of the single flexible link on a rotating hub (seed sec. 2.1, 2.3):
// equations of motion quadratic in the deformation, derived by Lagrange from the same Hermite
// discretization as FlexibleLinkModel, with joint friction (viscous, Coulomb, stiction: exact
// stick/slip switching by root finding), actuator saturation and a validity watch. Integrated
// with SUNDIALS CVODES (private; no SUNDIALS types here), the library default, or with an
// exponential integrator 20-100x faster (IntegrationMethod::kExponential), the commands' default
// (kDefaultIntegrator). Derivation and
// accuracy: docs/simulator.md.
//
// Generalized coordinates q = [theta, w_1, w'_1, ..., w_N, w'_N] as in FlexibleLinkModel.
//   T = 1/2 q'^T M q' + 1/2 theta'^2 w^T G w,   G = M_nn - K_g,   V = 1/2 q^T K q
// (M_nn: elastic mass without the tip's rotary inertia; K_g: geometric stiffness per theta'^2)
//   (I(w)) theta'' + b^T w'' + 2 theta' w^T G w' + (C q')_0 = tau + tau_d + tau_friction
//   b theta'' + M_ee w'' + (K_ee - theta'^2 G) w + (C q')_e = 0,   I(w) = M_00 + w^T G w.
#include <Eigen/Dense>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/params.hpp"

namespace flexid::model {

/// Thrown when the state leaves the domain where the quadratic model is valid (tip deflection
/// beyond the configured fraction of the beam length, or the configuration-dependent mass
/// matrix losing positive definiteness), or when the integrator fails (message names the CVODES
/// flag). The simulator keeps the last valid state; call reset() to continue.
class ValidityError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class IntegrationMethod {
  kAuto,   ///< CVODES: Adams when the discretization is not stiff (N <= 2), BDF otherwise.
  kBdf,    ///< CVODES BDF.
  kAdams,  ///< CVODES Adams.
  /// Fast path (no CVODES; the commands' default, kDefaultIntegrator): the linear model of the
  /// current friction mode integrated exactly over the held input (matrix exponentials precomputed
  /// at construction for substeps T / 2^j), the quadratic remainder (hub-inertia growth, Coriolis,
  /// centrifugal) by the exponential time-differencing RK4 (ETDRK4) with an embedded error estimate
  /// that halves or doubles the substep against exponential_relative/absolute_tolerance; stick/slip
  /// switches located by bisection to T / 2^28. While stuck and for nonlinear = false it is exact.
  /// Accuracy against CVODES at rtol 1e-11 (tests/model/simulator_fast_test.cpp): state error
  /// < 1e-7 of each component's range on step, PRBS and friction spin-up inputs, N = 1, 2, 4
  /// (measured <= 2.5e-8); switch times within 1e-9 s (measured <= 5e-11 s); energy drift
  /// < 1e-6 over 10 s undamped. Not bit-identical to the CVODES methods.
  kExponential,
};

/// The names a user types (`--integrator`, scenario files' plant.integrator): "cvodes"
/// (kAuto: CVODES, Adams or BDF by stiffness) and "exponential" (kExponential). Throws
/// std::invalid_argument naming the known ones.
IntegrationMethod parse_integrator(const std::string& name);
/// "cvodes" for the three CVODES methods, "exponential" for kExponential.
std::string integrator_name(IntegrationMethod method);
/// What the commands simulate with unless told otherwise: the exponential path, more accurate
/// than CVODES at its default tolerances (docs/simulator.md, "Fast path") and 20-100x faster.
inline constexpr IntegrationMethod kDefaultIntegrator = IntegrationMethod::kExponential;

struct SimulatorOptions {
  int elements = 1;               ///< Hermite elements (N).
  double sample_period_s = 1e-3;  ///< Control period: torque held (ZOH) over it.
  double relative_tolerance = 1e-8;
  double absolute_tolerance = 1e-10;
  IntegrationMethod method = IntegrationMethod::kAuto;
  /// false: the linear model of seed eq. (2.12) exactly (M, K, C of FlexibleLinkModel).
  bool nonlinear = true;
  /// Joint viscous + Coulomb + stiction from the parameters. false: no joint friction at all
  /// (the structural damping of the beam stays).
  bool friction = true;
  /// false: the structural (modal / Rayleigh) damping of the beam is dropped.
  bool structural_damping = true;
  /// kExponential only: the substep's local error estimate (velocity components) must stay
  /// below exponential_absolute_tolerance + exponential_relative_tolerance * |q'_i|.
  /// (relative_tolerance / absolute_tolerance above are CVODES's.)
  double exponential_relative_tolerance = 1e-7;
  double exponential_absolute_tolerance = 1e-9;
  /// kExponential only: the finest substep used for accuracy is sample_period_s / 2^this.
  int exponential_max_level = 12;
  /// Validity watch: |nu(L)| <= this * L at every sample instant.
  double max_tip_deflection_fraction = 0.1;
  /// Validity watch: the mass matrix must stay positive definite with margin:
  /// det M(q) / det M(0) >= this.
  double min_mass_determinant_ratio = 1e-3;
};

/// q = [theta, w1, w1', ...]; an empty q / qdot means zero (reset() to rest).
struct SimState {
  Eigen::VectorXd q, qdot;
  double time_s = 0.0;
};

/// What happened during one sample period.
struct SimStep {
  double time_s = 0.0;  ///< Time at the end of the step.
  double commanded_torque_n_m = 0.0;
  double applied_torque_n_m = 0.0;  ///< After saturation at +-torque_limit_n_m.
  double disturbance_torque_n_m = 0.0;
  bool saturated = false;
  /// Joint friction torque acting on the hub at the end of the step (opposes motion; when
  /// stuck, the reaction that holds the hub).
  double friction_torque_n_m = 0.0;
  bool stuck = false;         ///< Hub held by stiction at the end of the step.
  int friction_switches = 0;  ///< Stick/slip/reversal events inside the step.
  /// Time of the last stick/slip/reversal event inside the step; NaN if none.
  double last_friction_switch_time_s = std::numeric_limits<double>::quiet_NaN();
  /// CVODES internal steps (kExponential: substeps) taken in this call.
  long integrator_steps = 0;
};

/// CVODES counters (steps, rhs evaluations and restarts are totals since construction). For
/// kExponential: steps = substeps, rhs_evaluations = evaluations of the quadratic remainder,
/// both totals since construction; the other counters stay 0.
struct IntegratorStatistics {
  long steps = 0, rhs_evaluations = 0, restarts = 0;
  long error_test_failures = 0, nonlinear_convergence_failures = 0, jacobian_evaluations = 0;
  double last_step_s = 0.0;
  int last_order = 0;
  bool adams = false;        ///< Method in use: Adams (true) or BDF.
  bool exponential = false;  ///< Method in use is kExponential.
};

class Simulator {
 public:
  /// Throws std::invalid_argument for invalid parameters or options.
  explicit Simulator(const PhysicalParams& p, const SimulatorOptions& o = {});
  ~Simulator();
  Simulator(Simulator&&) noexcept;
  Simulator& operator=(Simulator&&) noexcept;
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  /// Sets the state (zero state, time 0 by default). Throws std::invalid_argument on wrong
  /// sizes and ValidityError if the state is outside the model's validity.
  void reset(const SimState& s = {});

  /// Advances one sample period with the torque command held; applies saturation and friction;
  /// throws ValidityError if the deflection leaves the model's validity or M loses
  /// definiteness, or if CVODES fails. Does not allocate (kExponential: checked by a test with
  /// a counting operator new; CVODES itself may allocate on restarts).
  SimStep step(double torque_command_n_m, double disturbance_torque_n_m = 0.0);

  const SimState& state() const;
  /// q'' at the current sample instant (from the equations of motion with the last input).
  const Eigen::VectorXd& acceleration() const;
  double time_s() const;
  double hub_angle_rad() const;
  double hub_rate_rad_s() const;
  /// Inertial tip displacement (r + L) theta + nu(L) [m] (the 'truth' tip channel).
  double tip_displacement_m() const;
  /// Elastic tip deflection nu(L) relative to the hub frame [m].
  double tip_deflection_m() const;
  /// nu''(s), s from the beam root [1/m].
  double curvature_per_m(double s_from_root_m) const;
  /// Kinetic + elastic energy of the quadratic model [J].
  double energy_j() const;
  /// Whether the hub is currently held by stiction.
  bool stuck() const;

  IntegratorStatistics integrator_statistics() const;

  const FlexibleLinkModel& link() const;
  const SimulatorOptions& options() const;
  const PhysicalParams& params() const;

  /// The right-hand side y' = f(t, y) with y = [q; q'] for a held input and the current
  /// friction mode, and its analytic Jacobian (for tests and linearization).
  Eigen::VectorXd rhs(const Eigen::VectorXd& y, double input_torque_n_m) const;
  Eigen::MatrixXd jacobian(const Eigen::VectorXd& y, double input_torque_n_m) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flexid::model
