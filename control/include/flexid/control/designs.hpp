#pragma once
// Controller designs from a LinearModel (physical or identified) and the runtime controllers
// they produce (see controller.hpp):
//   - "inversion": stable-inversion plan (stable_inversion.hpp) run open loop plus the joint PD of
//     seed eq. (3.10) on the planned theta_d (sec. 3.3.1), or the joint-angle-input variant of
//     sec. 3.3.2 (PD inner loop by pole placement, plan for theta_r on the theta_r -> tip
//     transfer function).
//   - "pf-imc": path following with internal model control (seed sec. 4.1): exosystem, regulator
//     equations scheduled over the path speed, LQR, backstepping timing law.
// The observer (observer.hpp) and the special coordinate basis (special_coordinates.hpp) that the
// designs share are included here too. Sources: designs.cpp (inversion, joint PD, closed-loop
// runs), pf_imc.cpp, observer.cpp, special_coordinates.cpp, controller_file.cpp (the registry).
// Model outputs are found by name: "tip" (controlled output; output 0 when unnamed), "hub" (joint
// angle) and "gauge1".."gauge3" (curvatures) for the observer.
#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "flexid/control/controller.hpp"
#include "flexid/control/observer.hpp"
#include "flexid/control/special_coordinates.hpp"
#include "flexid/control/stable_inversion.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::control {

/// Index of the output with that name; -1 if absent. "tip" falls back to 0 for unnamed models.
int find_output(const model::LinearModel& m, const std::string& name);

/// Rigid inertia seen by the joint: 1 / lim_{s->0} s^2 G_theta_tau(s) (needs the "hub" output
/// and a double integrator). Seed eq. (3.24) uses J_hub + m (L/2)^2 instead (see
/// docs/seed-deviations.md C2).
double rigid_inertia_from_model(const model::LinearModel& m);

/// Gains of tau = kp (theta_r - theta) - kv theta' (seed eq. 3.22) placing the rigid closed
/// loop J s^2 + kv s + kp at a double pole p < 0 (seed eqs. 3.25-3.28): kv = -2 J p, kp = J p^2.
/// (The velocity filter is left at 0 Hz: the caller's, model/joint_loop.hpp.)
model::JointPdGains joint_pd_by_pole_placement(double rigid_inertia_kg_m2, double pole_rad_s);

/// theta_r -> outputs of the plant closed by tau = kp (theta_r - theta) - kv theta'
/// (seed eq. 3.23 kind). Needs the "hub" output and C_hub B = 0.
model::LinearModel joint_closed_loop(const model::LinearModel& plant,
                                     const model::JointPdGains& gains);

// ---------------------------------------------------------------- inversion
struct InversionDesignOptions {
  InversionTask task;
  double sample_period_s = 1e-3;
  /// Seed sec. 3.3.1: torque = u_ol + kp (theta_d - theta) + kv (theta_d' - theta').
  double kp = 4.0, kv = 0.03;
  /// Seed sec. 3.3.2 instead: plan theta_r for the PD-closed joint loop.
  bool joint_input = false;
  /// Joint-input variant: gains from the double pole (rad/s) unless joint_kp > 0.
  double joint_pole_rad_s = -50.0;
  double joint_kp = 0.0, joint_kv = 0.0;
  /// Joint-input variant on a model whose input already is the joint reference: a model of the
  /// PD-closed joint loop identified on the rig (seed ch. 5: ARMAX + Tustin of joint reference ->
  /// tip). The plan is made on it as it is (no hub output needed) and runs under joint_kp,
  /// joint_kv (required > 0): the gains it was identified with.
  bool model_is_joint_loop = false;
  /// A torque model without a hub output (an identified tip-only model): when > 0, the joint PD
  /// follows the rigid-body angle theta_d = y_d / rigid_radius_m (tip radius r + L of the rig),
  /// exact wherever the beam is at rest (t = 0, after tf) and within the deflection in between;
  /// 0: such a model needs kp = kv = 0.
  double rigid_radius_m = 0.0;
  /// Encoder-rate filter time constant tau: the joint loop's velocity filter at the corner
  /// model::velocity_filter_hz_for_time_constant(tau, Ts) (model/joint_loop.hpp).
  double rate_filter_s = 0.002;
  /// Tables run to max(settle time, tf) + this.
  double tail_s = 0.5;
};

struct InversionDesign {
  InversionPlan plan;
  model::LinearModel model;          ///< The design model (tip output first).
  model::LinearModel planned_model;  ///< What was inverted: plant or joint closed loop.
  model::JointPdGains joint_gains;   ///< Joint-input variant only.
  Eigen::VectorXd u_table, theta_table, theta_rate_table, y_table;
  std::shared_ptr<const Controller> controller;
};
/// Throws std::invalid_argument / std::domain_error (plan impossible, no hub output, ...).
InversionDesign design_inversion(const model::LinearModel& plant, const InversionDesignOptions& o);

// ---------------------------------------------------------------- paths
/// Seed sec. 4.1.3: kSmoothStep is eq. (4.21), y_d = (1 - e^{-wd g}(1 + wd g)) yf with a constant
/// desired path speed; kArc is eq. (4.22), y_d = yf sin(pi g / 2), g in [0, 1], with the speed
/// profile of a1, a2, ms.
enum class PathKind { kSmoothStep, kArc };
struct PathSpec {
  PathKind kind = PathKind::kSmoothStep;
  double yf = M_PI / 8;
  double wd = 20.0;                     ///< kSmoothStep.
  double speed = 1.0;                   ///< kSmoothStep: desired gamma' [1/s].
  double a1 = 0.1, a2 = 0.1, ms = 0.1;  ///< kArc.
};
/// Exosystem of the path: dw/dgamma = S w, y_d = Q w, w(0) = w0.
struct Exosystem {
  Eigen::MatrixXd s, q;
  Eigen::VectorXd w0;
};
Exosystem path_exosystem(const PathSpec& p);
/// w(gamma) (closed form, no allocation with a preallocated out of the right size).
void path_state(const PathSpec& p, double gamma, Eigen::Ref<Eigen::VectorXd> w);
/// y_d and its first two gamma-derivatives.
void path_output(const PathSpec& p, double gamma, double out[3]);
/// Desired path speed gamma'_d(gamma) and d(gamma'_d)/d gamma.
void path_speed(const PathSpec& p, double gamma, double out[2]);
bool path_limited(const PathSpec& p);  ///< gamma limited to [0, 1].

// ---------------------------------------------------------------- pf-imc
struct ImcDesignOptions {
  PathSpec path;
  double sample_period_s = 1e-3;
  double q_weight = 100.0;  ///< Q = q C^T C (seed eq. 4.25).
  double r_weight = 1e-3;   ///< R (seed eq. 4.25).
  double max_speed = 5.0;   ///< Schedule L(v) over [0, max_speed] (seed: 0-5).
  int speed_points = 51;
  double k1 = 5.0, k2 = 5.0;  ///< Timing-law gains (seed eqs. 4.14, 4.19).
  ObserverOptions observer;
};
struct ImcDesign {
  Eigen::MatrixXd k;        ///< LQR gain, u = -K x (MATLAB sign; seed eq. 4.26 prints -K).
  Eigen::VectorXd speeds;   ///< Schedule grid.
  Eigen::MatrixXd l_table;  ///< Row i: L(speeds(i)) = Gamma + K Pi (our sign, u = -Kx + L w).
  double care_residual = 0, max_regulator_residual = 0;
  Exosystem exo;
  model::LinearModel model;
  std::shared_ptr<const Controller> controller;
};
ImcDesign design_pf_imc(const model::LinearModel& plant, const ImcDesignOptions& o);

}  // namespace flexid::control
