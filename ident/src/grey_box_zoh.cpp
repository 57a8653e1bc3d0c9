#include "flexid/ident/grey_box_zoh.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "flexid/model/reconstruction.hpp"

namespace flexid::ident {

ZohArx ZohArx::from_parameters(const Eigen::Ref<const Eigen::MatrixXd>& theta, double ts) {
  if (theta.rows() != kZohGreyBoxParameters || theta.cols() != kGreyBoxOutputs) {
    throw std::invalid_argument("ZohArx::from_parameters: expected an 8 x 3 matrix, got " +
                                std::to_string(theta.rows()) + " x " +
                                std::to_string(theta.cols()));
  }
  Eigen::Matrix3d psi = Eigen::Matrix3d::Zero(), d;
  psi(0, 0) = 1.0;  // (A1 + A2) e1 = e1: the rigid joint has no spring.
  for (int i = 0; i < 3; ++i) {
    psi(i, 1) = theta(0, i);
    psi(i, 2) = theta(1, i);
    for (int j = 0; j < 3; ++j) d(i, j) = theta(2 + j, i);
  }
  ZohArx a;
  a.a2 = -d;
  a.a1 = psi + d;
  a.b1 = theta.row(5).transpose();
  a.b2 = theta.row(6).transpose();
  a.friction = theta.row(7).transpose();
  a.sample_period_s = ts;
  return a;
}

ZohGreyBoxParameters ZohArx::parameters() const {
  const Eigen::Matrix3d psi = a1 + a2, d = -a2;
  ZohGreyBoxParameters t;
  for (int i = 0; i < 3; ++i) {
    t.col(i) << psi(i, 1), psi(i, 2), d.row(i).transpose(), b1(i), b2(i), friction(i);
  }
  return t;
}

ZohArx ZohArx::from_grey_box(const GreyBoxModel& m, double ts) {
  const model::LinearModel dm = model::c2d(m.continuous(Eigen::Matrix3d::Identity()), ts);
  const Eigen::MatrixXd& phi = dm.a();
  const Eigen::MatrixXd c = dm.c(), gamma = dm.b();
  Eigen::Matrix<double, 6, 6> o;
  o << c, c * phi;
  const Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(o);
  if (!lu.isInvertible()) {
    throw std::domain_error(
        "ZohArx::from_grey_box: [C; C Phi] is singular (the gauges do not "
        "see both elastic coordinates)");
  }
  // W [q_k-1; q_k] = C Phi^2 x_k-1 + (terms in tau): W = C Phi^2 O^-1.
  const Eigen::Matrix<double, 3, 6> wc = (c * phi * phi) * lu.inverse();
  ZohArx a;
  a.a2 = wc.leftCols<3>();
  a.a1 = wc.rightCols<3>();
  a.b1 = c * gamma;
  a.b2 = c * phi * gamma - a.a1 * a.b1;
  // A Coulomb torque -f_c s held like the input over the two periods the regression spans.
  a.friction = -(a.b1 + a.b2) * m.coulomb_friction_n_m();
  a.sample_period_s = ts;
  return a;
}

model::LinearModel ZohArx::realization() const {
  Eigen::MatrixXd phi = Eigen::MatrixXd::Zero(6, 6), gamma(6, 1), c = Eigen::MatrixXd::Zero(3, 6);
  phi.topLeftCorner(3, 3) = a1;
  phi.topRightCorner(3, 3).setIdentity();
  phi.bottomLeftCorner(3, 3) = a2;
  gamma << b1, b2;
  c.leftCols(3).setIdentity();
  return model::LinearModel(phi, gamma, c, Eigen::MatrixXd::Zero(3, 1), sample_period_s);
}

ZohConversion to_grey_box(const ZohArx& arx) {
  if (!(arx.sample_period_s > 0.0)) {
    throw std::invalid_argument("to_grey_box: the ARX has no sample period");
  }
  const model::LinearModel ct = model::d2c(arx.realization());
  const Eigen::MatrixXd& ac = ct.a();
  Eigen::Matrix<double, 6, 6> t = Eigen::Matrix<double, 6, 6>::Zero();
  t.topLeftCorner<3, 3>().setIdentity();
  t.bottomRows<3>() = ac.topRows(3);
  const Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(t);
  if (!lu.isInvertible()) {
    throw std::domain_error("to_grey_box: q and q' do not span the identified state (T singular)");
  }
  const Eigen::Matrix<double, 6, 6> a_x = t * ac * lu.inverse();
  const Eigen::Matrix<double, 6, 1> b_x = t * ct.b();
  ZohConversion r;
  r.model.stiffness_part = a_x.bottomLeftCorner<3, 3>();
  // (A1 + A2) e1 = e1 makes H e1 = 0 up to the rounding of the matrix log: the zero first
  // column of K (seed eq. 4.42), exactly.
  r.model.stiffness_part.col(0).setZero();
  r.model.damping_part = a_x.bottomRightCorner<3, 3>();
  r.model.input_part = b_x.tail<3>();
  const double gn = r.model.input_part.norm();
  r.structure_residual = gn > 0.0 ? b_x.head<3>().norm() / gn : 0.0;
  const Eigen::Vector3d bsum = arx.b1 + arx.b2;
  if (bsum.squaredNorm() > 0.0) {
    const double fc = -bsum.dot(arx.friction) / bsum.squaredNorm();
    r.model.friction_part = -r.model.input_part * fc;
  }
  return r;
}

ZohGreyBoxRiv::ZohGreyBoxRiv(double forgetting_factor) : forgetting_factor_(forgetting_factor) {
  if (!(forgetting_factor > 0.0 && forgetting_factor <= 1.0)) {
    throw std::invalid_argument("ZohGreyBoxRiv: forgetting_factor must be in (0, 1], got " +
                                std::to_string(forgetting_factor));
  }
}

void ZohGreyBoxRiv::reset() {
  r_.setZero();
  b_.setZero();
  zz_.setZero();
  pp_.setZero();
  updates_ = 0;
}

bool ZohGreyBoxRiv::solve(int active, ZohGreyBoxParameters& theta, double* trace) const {
  if (active < 1 || active > kZohGreyBoxParameters) {
    throw std::invalid_argument("ZohGreyBoxRiv::solve: active must be in [1, 8], got " +
                                std::to_string(active));
  }
  if (updates_ < active) return false;
  // R_s = Sz R Sp with Sz, Sp the inverse RMS of each instrument and regressor; inactive
  // parameters get an identity block (their estimate is 0).
  ZohGreyBoxRegressor sz = ZohGreyBoxRegressor::Ones(), sp = ZohGreyBoxRegressor::Ones();
  for (int j = 0; j < active; ++j) {
    if (!(zz_(j) > 0.0) || !(pp_(j) > 0.0)) return false;
    sz(j) = 1.0 / std::sqrt(zz_(j));
    sp(j) = 1.0 / std::sqrt(pp_(j));
  }
  Moment rs = sz.asDiagonal() * r_ * sp.asDiagonal();
  ZohGreyBoxParameters bs = sz.asDiagonal() * b_;
  for (int j = active; j < kZohGreyBoxParameters; ++j) {
    rs.row(j).setZero();
    rs.col(j).setZero();
    rs(j, j) = 1.0;
    bs.row(j).setZero();
  }
  // Scaled R has unit-RMS rows and columns: a tiny pivot is a direction the instruments do not
  // see, not an effect of units.
  Eigen::FullPivLU<Moment> lu;
  lu.setThreshold(1e-12);
  lu.compute(rs);
  if (!lu.isInvertible()) return false;
  const ZohGreyBoxParameters ts = lu.solve(bs);
  if (!ts.allFinite()) return false;
  theta = sp.asDiagonal() * ts;
  if (trace) {
    const Moment ri = lu.inverse();
    double t = 0.0;
    for (int j = 0; j < active; ++j) t += sp(j) * ri(j, j) * sz(j);
    *trace = t;
  }
  return true;
}

namespace {

// Rows k = 1 .. n-2 of the regression: regressors from (q, tau), outputs from q.
void build_regression(const Eigen::Ref<const Eigen::MatrixXd>& q,
                      const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                      const ZohGreyBoxOptions& o, Eigen::MatrixXd& phi, Eigen::MatrixXd* y) {
  const Eigen::Index n = tau.size(), rows = n - 2;
  phi.resize(rows, kZohGreyBoxParameters);
  if (y) y->resize(rows, 3);
  for (Eigen::Index k = 1; k < n - 1; ++k) {
    const Eigen::Vector3d qk = q.row(k).transpose(), qp = q.row(k - 1).transpose();
    phi.row(k - 1) = zoh_grey_box_regressor(qk, qp, tau(k), tau(k - 1), ts, o).transpose();
    if (y) y->row(k - 1) = zoh_grey_box_output(q.row(k + 1).transpose(), qk).transpose();
  }
}

// Noise-free recursion of `arx` driven by tau from the measured first two samples; the Coulomb
// sign is taken from the measured joint angle (an exogenous regressor here).
Eigen::MatrixXd simulate(const ZohArx& arx, const Eigen::Ref<const Eigen::MatrixXd>& q,
                         const Eigen::Ref<const Eigen::VectorXd>& tau,
                         const Eigen::Ref<const Eigen::MatrixXd>& phi_measured) {
  const Eigen::Index n = tau.size();
  Eigen::MatrixXd qs(n, 3);
  qs.row(0) = q.row(0);
  qs.row(1) = q.row(1);
  for (Eigen::Index k = 1; k < n - 1; ++k) {
    qs.row(k + 1) = arx.predict(qs.row(k).transpose(), qs.row(k - 1).transpose(), tau(k),
                                tau(k - 1), phi_measured(k - 1, 7))
                        .transpose();
  }
  return qs;
}

// Theta = (Z^T Phi)^-1 Z^T Y over the active columns, with columns scaled to unit RMS (the
// regressors span orders of magnitude). Z = Phi is least squares (then solved by QR).
bool solve(const Eigen::MatrixXd& phi, const Eigen::MatrixXd* z, const Eigen::MatrixXd& y,
           int active, ZohGreyBoxParameters& theta, ZohGreyBoxParameters& std_dev) {
  const Eigen::Index rows = phi.rows();
  Eigen::VectorXd scale(active);
  for (int j = 0; j < active; ++j) {
    const double rms = phi.col(j).norm() / std::sqrt(static_cast<double>(rows));
    scale(j) = rms > 0.0 ? 1.0 / rms : 1.0;
  }
  const Eigen::MatrixXd ps = phi.leftCols(active) * scale.asDiagonal();
  Eigen::MatrixXd th, cov_unscaled;
  if (!z) {
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(ps);
    if (qr.rank() < active) return false;
    th = qr.solve(y);
    const Eigen::MatrixXd r =
        qr.matrixR().topLeftCorner(active, active).triangularView<Eigen::Upper>();
    const Eigen::MatrixXd rinv =
        r.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(active, active));
    cov_unscaled =
        qr.colsPermutation() * (rinv * rinv.transpose()) * qr.colsPermutation().transpose();
  } else {
    const Eigen::MatrixXd zs = z->leftCols(active) * scale.asDiagonal();
    const Eigen::MatrixXd zp = zs.transpose() * ps;
    const Eigen::FullPivLU<Eigen::MatrixXd> lu(zp);
    if (!lu.isInvertible()) return false;
    th = lu.solve(zs.transpose() * y);
    const Eigen::MatrixXd zpi = lu.inverse();
    cov_unscaled = zpi * (zs.transpose() * zs) * zpi.transpose();
  }
  if (!th.allFinite()) return false;
  const Eigen::MatrixXd e = y - ps * th;
  theta.setZero();
  std_dev.setZero();
  const double dof = std::max<double>(1.0, static_cast<double>(rows - active));
  for (int i = 0; i < 3; ++i) {
    const double var = e.col(i).squaredNorm() / dof;
    theta.col(i).head(active) = scale.asDiagonal() * th.col(i);
    std_dev.col(i).head(active) = scale.cwiseProduct((var * cov_unscaled.diagonal()).cwiseSqrt());
  }
  return true;
}

}  // namespace

ZohGreyBoxFit fit_grey_box_zoh(const Eigen::Ref<const Eigen::MatrixXd>& q,
                               const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                               const Eigen::Ref<const Eigen::MatrixXd>& output_rows,
                               const ZohGreyBoxOptions& o) {
  const Eigen::Index n = tau.size();
  if (q.rows() != n || q.cols() != 3) {
    throw std::invalid_argument("fit_grey_box_zoh: q must be " + std::to_string(n) +
                                " x 3 (one row per torque sample), got " +
                                std::to_string(q.rows()) + " x " + std::to_string(q.cols()));
  }
  if (n < 30) {
    throw std::invalid_argument("fit_grey_box_zoh: needs at least 30 samples, got " +
                                std::to_string(n));
  }
  if (!(ts > 0.0)) throw std::invalid_argument("fit_grey_box_zoh: sample period must be > 0 s");
  if (!q.allFinite() || !tau.allFinite()) {
    throw std::invalid_argument("fit_grey_box_zoh: non-finite samples in q or tau");
  }
  if ((tau.array() == tau(0)).all()) {
    throw std::invalid_argument("fit_grey_box_zoh: the torque is constant: no excitation");
  }
  if (o.iv_iterations < 0) throw std::invalid_argument("fit_grey_box_zoh: iv_iterations < 0");
  const int active = o.coulomb_friction ? kZohGreyBoxParameters : kZohGreyBoxParameters - 1;
  Eigen::MatrixXd phi, y;
  build_regression(q, tau, ts, o, phi, &y);

  ZohGreyBoxFit fit;
  FitReport& r = fit.report;
  if (!solve(phi, nullptr, y, active, fit.arx_parameters, fit.arx_standard_deviations)) {
    throw std::invalid_argument(
        "fit_grey_box_zoh: the regressors are rank deficient (poor "
        "excitation: the torque and the gauges must move)");
  }
  fit.least_squares_parameters = fit.arx_parameters;
  fit.arx = ZohArx::from_parameters(fit.arx_parameters, ts);
  const int window = 2 * o.savitzky_golay_half_window + 1;
  if (o.iv_iterations > 0 && o.savitzky_golay_first_stage && n >= 2 * window) {
    // Same smoothing on the torque as on q, q', q'' (consistent filtering, cli/cmd_greybox).
    model::SavitzkyGolayOptions sg;
    sg.half_window = o.savitzky_golay_half_window;
    const model::Derivatives d = model::savitzky_golay(q, ts, sg);
    const Eigen::VectorXd tau_s = model::savitzky_golay(tau, ts, sg).value.col(0);
    const GreyBoxFit first =
        fit_grey_box(d.value, d.first, d.second, tau_s, ts, Eigen::RowVector3d(1.0, 0.0, 0.0),
                     {.coulomb_friction = false});
    fit.arx = ZohArx::from_grey_box(first.model, ts);
  }
  for (int it = 0; it < o.iv_iterations; ++it) {
    const Eigen::MatrixXd qs = simulate(fit.arx, q, tau, phi);
    if (!qs.allFinite() || qs.rightCols(2).cwiseAbs().maxCoeff() >
                               1e6 * std::max(1e-12, q.rightCols(2).cwiseAbs().maxCoeff())) {
      r.warnings.push_back("instrumental-variable step " + std::to_string(it + 1) +
                           ": the simulated instruments diverged; kept the previous estimate");
      break;
    }
    Eigen::MatrixXd z;
    build_regression(qs, tau, ts, o, z, nullptr);
    z.col(7) = phi.col(7);
    ZohGreyBoxParameters th, sd;
    if (!solve(phi, &z, y, active, th, sd)) {
      r.warnings.push_back("instrumental-variable step " + std::to_string(it + 1) +
                           ": singular instrument matrix; kept the previous estimate");
      break;
    }
    fit.arx_parameters = th;
    fit.arx_standard_deviations = sd;
    fit.arx = ZohArx::from_parameters(th, ts);
    fit.iv_iterations = it + 1;
  }
  const ZohConversion conv = to_grey_box(fit.arx);
  fit.model = conv.model;
  fit.structure_residual = conv.structure_residual;
  Eigen::MatrixXd rows = output_rows;
  if (rows.size() == 0) rows = Eigen::RowVector3d(1.0, 0.0, 0.0);
  fit.continuous = fit.model.continuous(rows);
  fit.discrete_0_5ms = model::c2d(fit.continuous, 0.5e-3);
  fit.discrete_1ms = model::c2d(fit.continuous, 1e-3);

  r.method = fit.iv_iterations > 0 ? "ZOH-exact grey-box ARX (QR least squares + " +
                                         std::to_string(fit.iv_iterations) + " IV steps)"
                                   : std::string("ZOH-exact grey-box ARX (QR least squares)");
  r.structure = std::string("q_k+1 = A1 q_k + A2 q_k-1 + b1 tau_k + b2 tau_k-1") +
                (o.coulomb_friction ? " + f sign" : "") + " (3 x " + std::to_string(active) +
                ") -> [-M^-1 K, -M^-1 C, M^-1]";
  r.termination = Termination::kDirect;
  r.samples = static_cast<int>(n);
  r.parameters = 3 * active;
  const Eigen::MatrixXd e = y - phi * fit.arx_parameters;
  r.final_cost = r.initial_cost = 0.5 * e.squaredNorm();
  r.loss = e.squaredNorm() / (3.0 * static_cast<double>(y.rows()));
  r.message = "structure residual |C B'|/|g| = " + std::to_string(fit.structure_residual);
  const Eigen::MatrixXd qs = simulate(fit.arx, q, tau, phi);
  const Eigen::VectorXd ysim = qs * rows.row(0).transpose();
  const Eigen::VectorXd ymeas = q * rows.row(0).transpose();
  if (ysim.allFinite() && (ymeas.array() - ymeas.mean()).matrix().norm() > 0.0) {
    r.simulation_fit = {fit_percent(ymeas, ysim), 2};
  }
  add_grey_box_model_warnings(fit.continuous, model::c2d(fit.continuous, ts), r.warnings);
  if (fit.structure_residual > 0.05) {
    r.warnings.push_back(
        "the identified model has a direct torque -> q' path (structure "
        "residual " +
        std::to_string(fit.structure_residual) + "): the data do not fit the M/C/K structure well");
  }
  return fit;
}

}  // namespace flexid::ident
