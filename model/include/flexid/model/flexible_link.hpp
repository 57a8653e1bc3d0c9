#pragma once
// Euler-Bernoulli beam clamped to a rotating hub (hub radius included), discretized with N
// Hermite-cubic finite elements. N = 1 is the seed's two-mode model (seed eqs. 2.5-2.11), in
// nodal coordinates (tip displacement, tip slope); see to_seed_coordinates() for the seed's.
//
// Generalized coordinates q = [theta, w_1, w'_1, ..., w_N, w'_N]: the joint angle and the
// displacement and slope of the beam (relative to the rotating hub frame) at each element's
// far node. Linear equations: M q'' + C q' + K q = [tau, 0, ..., 0]^T (seed eq. 2.5/4.39).
#include <Eigen/Dense>
#include <string>
#include <string_view>

#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"

namespace flexid::model {

enum class OutputChannel { kTip, kHub, kGauge1, kGauge2, kGauge3 };
/// "tip", "hub", "gauge1"..."gauge3"; throws std::invalid_argument otherwise.
OutputChannel parse_output_channel(std::string_view name);
std::string to_string(OutputChannel c);

/// Seed eq. (2.12) projected on the undamped modes: M phi = w^2 K phi, phi mass-normalized,
/// so M -> I, K -> diag(w^2), damping -> Phi^T C Phi (joint friction makes it non-diagonal; it
/// is kept whole), torque input -> Phi^T e_theta, outputs -> rows Phi. States
/// [eta_0, w_1 eta_1, ..., w_K eta_K, eta_0', ..., eta_K'] (eta_0 the rigid mode): the
/// position states scaled by their frequency make A = [0 W; -W -D] with entries no larger than
/// the highest kept frequency, where the nodal state_space() has M^-1 K (1e9 at 6 elements):
/// Markov parameters and zeros are well posed here. Keeping the K lowest flexible modes
/// (modal truncation) gives a design model of 2 (K + 1) states; what the dropped modes held is
/// reported.
struct ModalModel {
  LinearModel model;
  Eigen::VectorXd kept_frequencies_rad_s, dropped_frequencies_rad_s;  ///< Flexible modes.
  /// Per output (rows) and dropped mode (columns): the residue r = (c phi)(phi^T e_theta) of the
  /// mode's term r / (s^2 + 2 zeta w s + w^2) in the transfer function.
  Eigen::MatrixXd dropped_residues;
  /// Per output: the dropped modes' static gain sum r / w^2 (the low-frequency error of the
  /// truncation), and sum |r| / (2 zeta w^2 sqrt(1 - zeta^2)) (|r| / w^2 for zeta >= 1/sqrt 2),
  /// the sum of the dropped terms' peak gains: an H-infinity bound of the error when the damping
  /// of the dropped modes is modal (infinite for an undamped dropped mode).
  Eigen::VectorXd static_error, hinf_error_bound;
};

/// The most Hermite elements any model, simulation or file may have: 128 states, beyond which
/// the first modes have long converged (docs/simulator.md) and the eigenproblems only cost.
inline constexpr int kMaxElements = 64;

class FlexibleLinkModel {
 public:
  /// Throws std::invalid_argument for invalid parameters or elements outside 1..kMaxElements.
  FlexibleLinkModel(const PhysicalParams& params, int elements = 1);

  const PhysicalParams& params() const { return params_; }
  int elements() const { return elements_; }
  int dofs() const { return 1 + 2 * elements_; }

  const Eigen::MatrixXd& mass() const { return m_; }
  const Eigen::MatrixXd& stiffness() const { return k_; }
  /// Structural damping (modal or Rayleigh) plus joint viscous friction on theta.
  const Eigen::MatrixXd& damping() const { return c_; }
  /// Beam-only mass matrix of the elastic coordinates, int rho A N N^T (+ tip mass terms):
  /// the kinetic energy of deformation is 1/2 w'^T M_ee w'; the nonlinear model's hub inertia
  /// grows by w^T M_ee w.
  Eigen::MatrixXd elastic_mass() const { return m_.bottomRightCorner(dofs() - 1, dofs() - 1); }
  /// Geometric stiffness per unit theta'^2 from the axial force of rotation
  /// P(s) = rho A ((r+L)^2 - (r+s)^2)/2 (+ m_tip (r+L)): K_g = int P N' N'^T ds.
  const Eigen::MatrixXd& geometric_stiffness_per_rate2() const { return kg_; }

  /// Natural frequencies of the flexible modes (rad/s, ascending; the rigid mode is omitted).
  Eigen::VectorXd natural_frequencies_rad_s() const;

  /// Row maps from q to physical outputs.
  Eigen::RowVectorXd tip_displacement_row() const;      ///< (r+L) theta + nu(L)  [m]
  Eigen::RowVectorXd hub_angle_row() const;             ///< theta [rad]
  Eigen::RowVectorXd deflection_row(double s_m) const;  ///< nu(s), s from the beam root [m]
  Eigen::RowVectorXd slope_row(double s_m) const;       ///< nu'(s)
  Eigen::RowVectorXd curvature_row(double s_m) const;   ///< nu''(s) [1/m]
  /// curvature_row(s_m) . q without forming the row (no allocation: the rig samples its gauges
  /// with it every tick).
  double curvature_at(double s_m, const Eigen::Ref<const Eigen::VectorXd>& q) const;
  Eigen::RowVectorXd output_row(OutputChannel c) const;

  /// State space of seed eq. (2.12) with x = [q; q'] and input tau [N m]; outputs in the
  /// order given (default: tip).
  LinearModel state_space(const std::vector<OutputChannel>& outputs = {OutputChannel::kTip}) const;
  /// The same model in modal coordinates, optionally truncated (see ModalModel).
  /// flexible_modes < 0 keeps every mode (the transfer functions equal state_space()'s);
  /// 0..dofs()-1 keeps the rigid mode and that many of the lowest flexible modes. Throws
  /// std::invalid_argument for more modes than the model has.
  ModalModel modal_state_space(const std::vector<OutputChannel>& outputs = {OutputChannel::kTip},
                               int flexible_modes = -1) const;

 private:
  PhysicalParams params_;
  int elements_;
  Eigen::MatrixXd m_, k_, c_, kg_;
};

/// For N = 1 only: the state transformation to the seed's coordinates (seed eq. 4.23/4.24):
/// eta_1 = w(L), eta_2 = -L w'(L) (shape phi_2 = xi^2 - xi^3) and state order
/// [theta', eta_1', eta_2', theta, eta_1, eta_2]. Returns the model in those coordinates.
LinearModel to_seed_coordinates(const LinearModel& n1_model, double beam_length_m);

}  // namespace flexid::model
