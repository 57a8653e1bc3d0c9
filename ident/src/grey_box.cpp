#include "flexid/ident/grey_box.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "flexid/model/lsim.hpp"

namespace flexid::ident {

double GreyBoxModel::coulomb_friction_n_m() const {
  const double gg = input_part.squaredNorm();
  return gg > 0.0 ? -input_part.dot(friction_part) / gg : 0.0;
}

GreyBoxModel GreyBoxModel::from_parameters(const Eigen::Ref<const Eigen::MatrixXd>& theta) {
  if (theta.rows() != kGreyBoxParameters || theta.cols() != kGreyBoxOutputs) {
    throw std::invalid_argument("GreyBoxModel::from_parameters: expected a 7 x 3 matrix, got " +
                                std::to_string(theta.rows()) + " x " +
                                std::to_string(theta.cols()));
  }
  GreyBoxModel m;
  for (int i = 0; i < 3; ++i) {
    m.stiffness_part(i, 1) = theta(0, i);
    m.stiffness_part(i, 2) = theta(1, i);
    m.damping_part.row(i) = theta.col(i).segment<3>(2).transpose();
    m.input_part(i) = theta(5, i);
    m.friction_part(i) = theta(6, i);
  }
  return m;
}

Eigen::Matrix<double, kGreyBoxParameters, kGreyBoxOutputs> GreyBoxModel::parameters() const {
  Eigen::Matrix<double, kGreyBoxParameters, kGreyBoxOutputs> t;
  for (int i = 0; i < 3; ++i) {
    t.col(i) << stiffness_part(i, 1), stiffness_part(i, 2), damping_part.row(i).transpose(),
        input_part(i), friction_part(i);
  }
  return t;
}

model::LinearModel GreyBoxModel::continuous(const Eigen::Ref<const Eigen::MatrixXd>& rows) const {
  if (rows.cols() != 3 || rows.rows() < 1) {
    throw std::invalid_argument("GreyBoxModel: output_rows must be p x 3 (p >= 1)");
  }
  // Seed eq. (4.45): A = [0 I; H J], B = [0; g].
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(6, 6), b = Eigen::MatrixXd::Zero(6, 1);
  a.topRightCorner(3, 3).setIdentity();
  a.bottomLeftCorner(3, 3) = stiffness_part;
  a.bottomRightCorner(3, 3) = damping_part;
  b.bottomRows(3) = input_part;
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(rows.rows(), 6);
  c.leftCols(3) = rows;
  model::LinearModel m(a, b, c, Eigen::MatrixXd::Zero(rows.rows(), 1));
  m.state_names = {"q1", "q2", "q3", "q1_dot", "q2_dot", "q3_dot"};
  m.input_names = {"torque_Nm"};
  return m;
}

model::LinearModel GreyBoxModel::discrete(double ts,
                                          const Eigen::Ref<const Eigen::MatrixXd>& rows) const {
  return model::c2d(continuous(rows), ts);
}

GreyBoxFit fit_grey_box(const Eigen::Ref<const Eigen::MatrixXd>& q,
                        const Eigen::Ref<const Eigen::MatrixXd>& qd,
                        const Eigen::Ref<const Eigen::MatrixXd>& qdd,
                        const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                        const Eigen::Ref<const Eigen::MatrixXd>& output_rows,
                        const GreyBoxOptions& o) {
  const Eigen::Index n = tau.size();
  if (q.rows() != n || qd.rows() != n || qdd.rows() != n || q.cols() != 3 || qd.cols() != 3 ||
      qdd.cols() != 3) {
    throw std::invalid_argument("fit_grey_box: q, q', q'' must be " + std::to_string(n) +
                                " x 3 (one row per torque sample)");
  }
  if (n < 30)
    throw std::invalid_argument("fit_grey_box: needs at least 30 samples, got " +
                                std::to_string(n));
  if (!(ts > 0.0)) throw std::invalid_argument("fit_grey_box: sample period must be > 0 s");
  if (!q.allFinite() || !qd.allFinite() || !qdd.allFinite() || !tau.allFinite()) {
    throw std::invalid_argument("fit_grey_box: non-finite samples in q, q', q'' or tau");
  }
  if ((tau.array() == tau(0)).all()) {
    throw std::invalid_argument("fit_grey_box: the torque is constant: no excitation");
  }
  GreyBoxRls rls(o.rls);
  for (Eigen::Index t = 0; t < n; ++t) {
    const Eigen::Vector3d qt = q.row(t).transpose(), qdt = qd.row(t).transpose();
    rls.update(grey_box_regressor(qt, qdt, tau(t), o), qdd.row(t).transpose());
  }
  GreyBoxFit fit;
  fit.parameters = rls.parameters();
  const auto var = rls.noise_variance();
  const Eigen::Matrix<double, 7, 7> p = rls.covariance();
  for (int i = 0; i < 3; ++i) {
    fit.standard_deviations.col(i) = (var(i) * p.diagonal()).cwiseSqrt();
  }
  if (!o.coulomb_friction) fit.standard_deviations.row(6).setZero();
  fit.model = GreyBoxModel::from_parameters(fit.parameters);
  Eigen::MatrixXd rows = output_rows;
  if (rows.size() == 0) rows = Eigen::RowVector3d(1.0, 0.0, 0.0);
  fit.continuous = fit.model.continuous(rows);
  fit.discrete_0_5ms = model::c2d(fit.continuous, 0.5e-3);
  fit.discrete_1ms = model::c2d(fit.continuous, 1e-3);

  FitReport& r = fit.report;
  r.method = "grey-box M/C/K regression (RLS, UD)";
  r.structure = std::string("q'' = [-M^-1 K, -M^-1 C, M^-1") +
                (o.coulomb_friction ? ", Coulomb]" : "]") + " (3 x 7)";
  r.termination = Termination::kDirect;
  r.samples = static_cast<int>(n);
  r.parameters = o.coulomb_friction ? 21 : 18;
  double sse = 0.0;
  for (int i = 0; i < 3; ++i) {
    Eigen::VectorXd pred(n);
    for (Eigen::Index t = 0; t < n; ++t) {
      const Eigen::Vector3d qt = q.row(t).transpose(), qdt = qd.row(t).transpose();
      pred(t) = grey_box_regressor(qt, qdt, tau(t), o).dot(fit.parameters.col(i));
    }
    sse += (qdd.col(i) - pred).squaredNorm();
    const double spread = (qdd.col(i).array() - qdd.col(i).mean()).matrix().norm();
    fit.acceleration_fit_percent(i) =
        spread > 0.0 ? 100.0 * (1.0 - (qdd.col(i) - pred).norm() / spread) : 0.0;
  }
  r.final_cost = r.initial_cost = 0.5 * sse;
  r.loss = sse / (3.0 * n);
  r.message = "equation-error fit of q'' rows: " + std::to_string(fit.acceleration_fit_percent(0)) +
              "%, " + std::to_string(fit.acceleration_fit_percent(1)) + "%, " +
              std::to_string(fit.acceleration_fit_percent(2)) + "%";
  // Output simulation from the measured initial state (the rigid mode integrates torque, so a
  // zero initial state would be meaningless for a log that starts in motion).
  const model::LinearModel dm = model::c2d(fit.continuous, ts);
  Eigen::VectorXd x0(6);
  x0 << q.row(0).transpose(), qd.row(0).transpose();
  const Eigen::VectorXd ysim = model::lsim(dm, tau, 0.0, x0).y.col(0);
  const Eigen::VectorXd ymeas = q * rows.row(0).transpose();
  if ((ymeas.array() - ymeas.mean()).matrix().norm() > 0.0) {
    r.simulation_fit = {fit_percent(ymeas, ysim), 0};
  }
  add_grey_box_model_warnings(fit.continuous, dm, r.warnings);
  if (o.coulomb_friction && rls.covariance().diagonal()(6) > 1e-2 * o.rls.initial_covariance) {
    r.warnings.push_back(
        "poor excitation of the Coulomb friction regressor (theta' hardly "
        "changes sign)");
  }
  if (rls.covariance_trace() > 1e-3 * o.rls.initial_covariance * kGreyBoxParameters) {
    r.warnings.push_back("poor excitation: the RLS covariance is still close to its prior");
  }
  return fit;
}

void add_grey_box_model_warnings(const model::LinearModel& continuous,
                                 const model::LinearModel& discrete,
                                 std::vector<std::string>& warnings) {
  std::vector<std::string> found;
  add_model_warnings(discrete.transfer_function(0, 0), found);
  // The rigid mode gives a pole at z = 1: not a warning worth raising for this arm.
  std::erase_if(found, [](const std::string& w) {
    return w.find("unstable model") != std::string::npos && w.find("|z| = 1)") != std::string::npos;
  });
  warnings.insert(warnings.end(), found.begin(), found.end());
  const Eigen::VectorXcd poles = continuous.poles();
  for (Eigen::Index i = 0; i < poles.size(); ++i) {
    if (poles(i).real() > 1e-9 * std::max(1.0, std::abs(poles(i)))) {
      warnings.push_back(
          "unstable identified model: pole at s = " + std::to_string(poles(i).real()) + "+" +
          std::to_string(poles(i).imag()) + "j");
    }
  }
}

}  // namespace flexid::ident
