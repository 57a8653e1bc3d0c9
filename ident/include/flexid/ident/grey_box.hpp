#pragma once
// Structured grey-box regression of seed eqs. (4.39)-(4.51). From M q'' + C q' + K q = e1 tau
// (q = [theta, two elastic coordinates], K with zero first row and column: the rigid joint has
// no spring, seed eq. 4.42):
//   q'' = -M^-1 K q - M^-1 C q' + M^-1 e1 tau,
// and since K's first column is zero, theta does not enter. Each row i of q'' is therefore a
// linear regression on the shared regressor
//   phi = [q2, q3, q1', q2', q3', tau, sign(q1')]
// whose coefficients are [H_i2, H_i3, J_i1, J_i2, J_i3, G_i1, -G_i1 f_c]: H = -M^-1 K,
// J = -M^-1 C, G = M^-1, f_c the joint Coulomb friction (7th regressor; optional). This
// corrects the seed's eq. (4.49) (see docs/seed-deviations.md): the seed's printed products
// mix indices, and the zero pattern of C (eq. 4.41) gives no zeros in M^-1 C, so all three J's
// of every row are estimated.
//
// One Rls<7, 3> (shared P, 3 outputs) estimates all rows sample by sample in well under 200 ns.
#include <Eigen/Dense>

#include "flexid/datasets/dataset.hpp"
#include "flexid/ident/rls.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

inline constexpr int kGreyBoxParameters = 7;
inline constexpr int kGreyBoxOutputs = 3;
using GreyBoxRls = Rls<kGreyBoxParameters, kGreyBoxOutputs>;
using GreyBoxRegressor = Eigen::Matrix<double, kGreyBoxParameters, 1>;

struct GreyBoxOptions {
  /// Estimate the Coulomb friction column (regressor sign(theta')). When false the 7th
  /// regressor is 0 and its parameters stay 0.
  bool coulomb_friction = true;
  /// |theta'| below this gives sign 0 (stiction region; avoids chattering regressors).
  double velocity_deadband_rad_s = 1e-3;
  RlsOptions rls{.forgetting_factor = 1.0, .initial_covariance = 1e8};
};

/// phi for one sample; no allocation.
inline GreyBoxRegressor grey_box_regressor(const Eigen::Ref<const Eigen::Vector3d>& q,
                                           const Eigen::Ref<const Eigen::Vector3d>& qd, double tau,
                                           const GreyBoxOptions& o = {}) {
  GreyBoxRegressor phi;
  const double s = !o.coulomb_friction || std::abs(qd(0)) < o.velocity_deadband_rad_s
                       ? 0.0
                       : (qd(0) > 0.0 ? 1.0 : -1.0);
  phi << q(1), q(2), qd(0), qd(1), qd(2), tau, s;
  return phi;
}

/// The identified continuous dynamics q'' = H q + J q' + g tau + h sign(theta').
struct GreyBoxModel {
  Eigen::Matrix3d stiffness_part = Eigen::Matrix3d::Zero();  ///< H = -M^-1 K (column 0 = 0).
  Eigen::Matrix3d damping_part = Eigen::Matrix3d::Zero();    ///< J = -M^-1 C.
  Eigen::Vector3d input_part = Eigen::Vector3d::Zero();      ///< g = M^-1 e1.
  Eigen::Vector3d friction_part = Eigen::Vector3d::Zero();   ///< h = -g f_c.
  /// f_c = -(g . h) / |g|^2 (least-squares combination of the rows); 0 without the column.
  double coulomb_friction_n_m() const;

  /// From Theta (7 x 3, column i = row i of q''), as estimated by GreyBoxRls.
  static GreyBoxModel from_parameters(const Eigen::Ref<const Eigen::MatrixXd>& theta);
  Eigen::Matrix<double, kGreyBoxParameters, kGreyBoxOutputs> parameters() const;

  /// x = [q; q'], input tau, y = output_rows q (rows of 3 entries, e.g. the tip row
  /// [r + L, 1, 0] in nodal coordinates); friction is not part of the linear model.
  model::LinearModel continuous(const Eigen::Ref<const Eigen::MatrixXd>& output_rows) const;
  /// Exact ZOH discretization of continuous() at ts (model::c2d).
  model::LinearModel discrete(double ts,
                              const Eigen::Ref<const Eigen::MatrixXd>& output_rows) const;
};

/// Report warnings every grey-box fit gives: those of add_model_warnings on the discrete tip
/// model (except the rigid mode's pole at z = 1, which is physics) and one per continuous pole
/// in the right half plane.
void add_grey_box_model_warnings(const model::LinearModel& continuous,
                                 const model::LinearModel& discrete,
                                 std::vector<std::string>& warnings);

struct GreyBoxFit {
  GreyBoxModel model;
  /// Theta (7 x 3) and its standard deviations (sigma_i sqrt(P_jj)).
  Eigen::Matrix<double, kGreyBoxParameters, kGreyBoxOutputs> parameters, standard_deviations;
  model::LinearModel continuous, discrete_0_5ms, discrete_1ms;
  /// Equation-error fit % of each q'' row.
  Eigen::Vector3d acceleration_fit_percent = Eigen::Vector3d::Zero();
  FitReport report;
};

/// q, qd, qdd: samples x 3; tau: samples. output_rows: p x 3 (default: none -> output q1).
/// The report's simulation fit compares output_rows.row(0) q with the discrete model (at ts)
/// driven by tau from the first sample's state. Throws std::invalid_argument on size
/// mismatches, non-finite data or fewer than 30 samples.
GreyBoxFit fit_grey_box(const Eigen::Ref<const Eigen::MatrixXd>& q,
                        const Eigen::Ref<const Eigen::MatrixXd>& qd,
                        const Eigen::Ref<const Eigen::MatrixXd>& qdd,
                        const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                        const Eigen::Ref<const Eigen::MatrixXd>& output_rows,
                        const GreyBoxOptions& options = {});

// q' and q'' for offline logs: model::savitzky_golay (flexid/model/reconstruction.hpp). The
// ZOH-exact regression that needs neither: flexid/ident/grey_box_zoh.hpp.

}  // namespace flexid::ident
