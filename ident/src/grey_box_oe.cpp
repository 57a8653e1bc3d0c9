#include "flexid/ident/grey_box_oe.hpp"

#include <ceres/ceres.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>

#include "ceres_support.hpp"
#include "flexid/model/lsim.hpp"

namespace flexid::ident {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix7d = Eigen::Matrix<double, 7, 7>;

// kFree layout: H(i,1), H(i,2) for i = 0..2 (6), J row-major (9), g (3), then x0 (6).
// kUniformBeam layout: m00, rho, kappa, C00, C01, C02, C11, C12, C22, then x0 (6).
constexpr int kFreeParameters = 18;

Eigen::VectorXd pack(const GreyBoxModel& m, const Vector6d& x0) {
  Eigen::VectorXd p(kFreeParameters + 6);
  for (int i = 0; i < 3; ++i) {
    p(2 * i) = m.stiffness_part(i, 1);
    p(2 * i + 1) = m.stiffness_part(i, 2);
    for (int j = 0; j < 3; ++j) p(6 + 3 * i + j) = m.damping_part(i, j);
    p(15 + i) = m.input_part(i);
  }
  p.tail<6>() = x0;
  return p;
}

GreyBoxModel unpack(const Eigen::Ref<const Eigen::VectorXd>& p) {
  GreyBoxModel m;
  for (int i = 0; i < 3; ++i) {
    m.stiffness_part(i, 1) = p(2 * i);
    m.stiffness_part(i, 2) = p(2 * i + 1);
    for (int j = 0; j < 3; ++j) m.damping_part(i, j) = p(6 + 3 * i + j);
    m.input_part(i) = p(15 + i);
  }
  return m;
}

Eigen::Matrix3d structured_mass(double m00, double rho, const Eigen::Matrix3d& nominal) {
  Eigen::Matrix3d m = rho * nominal;
  m(0, 0) = m00;
  return m;
}

Eigen::Matrix3d structured_stiffness(double kappa, const Eigen::Matrix3d& nominal) {
  Eigen::Matrix3d k = Eigen::Matrix3d::Zero();
  k.bottomRightCorner<2, 2>() = kappa * nominal.bottomRightCorner<2, 2>();
  return k;
}

Eigen::Matrix3d symmetric_from(const double* c) {
  Eigen::Matrix3d m;
  m << c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5];
  return m;
}

// H = -M^-1 K, J = -M^-1 C, g = M^-1 e1; false when M is not positive definite.
bool model_from_mck(const Eigen::Matrix3d& m, const Eigen::Matrix3d& k, const Eigen::Matrix3d& c,
                    GreyBoxModel& out) {
  const Eigen::LLT<Eigen::Matrix3d> llt(m);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix3d minv = llt.solve(Eigen::Matrix3d::Identity());
  out.stiffness_part = -minv * k;
  out.stiffness_part.col(0).setZero();
  out.damping_part = -minv * c;
  out.input_part = minv.col(0);
  out.friction_part.setZero();
  return out.stiffness_part.allFinite() && out.damping_part.allFinite();
}

struct Parametrization {
  GreyBoxOeStructure structure = GreyBoxOeStructure::kFree;
  Eigen::Matrix3d nominal_mass = Eigen::Matrix3d::Zero(),
                  nominal_stiffness = Eigen::Matrix3d::Zero();
  int model_parameters() const {
    return structure == GreyBoxOeStructure::kFree ? kFreeParameters : 9;
  }
  bool to_model(const Eigen::Ref<const Eigen::VectorXd>& p, GreyBoxModel& m) const {
    if (structure == GreyBoxOeStructure::kFree) {
      m = unpack(p);
      return true;
    }
    return model_from_mck(structured_mass(p(0), p(1), nominal_mass),
                          structured_stiffness(p(2), nominal_stiffness),
                          symmetric_from(p.data() + 3), m);
  }
};

// Exact ZOH of A = [0 I; H J], B = [0; g] (seed eq. 4.45) from the augmented exponential.
void discretize(const GreyBoxModel& m, double ts, Matrix6d& ad, Vector6d& bd) {
  Matrix7d big = Matrix7d::Zero();
  big.block<3, 3>(0, 3).setIdentity();
  big.block<3, 3>(3, 0) = m.stiffness_part;
  big.block<3, 3>(3, 3) = m.damping_part;
  big.block<3, 1>(3, 6) = m.input_part;
  const Matrix7d e = (big * ts).exp();
  ad = e.topLeftCorner<6, 6>();
  bd = e.topRightCorner<6, 1>();
}

// yhat (samples x p) = R q_k along x_k+1 = Ad x_k + Bd tau_k from x0.
void simulate(const Matrix6d& ad, const Vector6d& bd, const Vector6d& x0,
              const Eigen::Ref<const Eigen::MatrixXd>& rows,
              const Eigen::Ref<const Eigen::VectorXd>& tau, Eigen::MatrixXd& yhat) {
  const Eigen::Index n = tau.size();
  Eigen::MatrixXd q(3, n);
  Vector6d x = x0;
  for (Eigen::Index k = 0; k < n; ++k) {
    q.col(k) = x.head<3>();
    x = ad * x + bd * tau(k);
  }
  yhat.noalias() = (rows * q).transpose();
}

struct Data {
  Parametrization param;
  Eigen::Ref<const Eigen::MatrixXd> y;
  Eigen::Ref<const Eigen::MatrixXd> rows;
  Eigen::Ref<const Eigen::VectorXd> tau;
  double ts;
};

// Weighted residuals of parameter vector p (physical units); false when the simulation is not
// finite (an unstable trial model).
bool residuals_of(const Data& d, const Eigen::Ref<const Eigen::VectorXd>& p,
                  const Eigen::VectorXd& w, Eigen::Ref<Eigen::VectorXd> r, Eigen::MatrixXd& yhat) {
  Matrix6d ad;
  Vector6d bd;
  GreyBoxModel m;
  if (!d.param.to_model(p, m)) return false;
  discretize(m, d.ts, ad, bd);
  if (!ad.allFinite() || !bd.allFinite()) return false;
  simulate(ad, bd, p.tail<6>(), d.rows, d.tau, yhat);
  const Eigen::Index n = d.tau.size();
  for (Eigen::Index c = 0; c < d.y.cols(); ++c) {
    r.segment(c * n, n) = w(c) * (d.y.col(c) - yhat.col(c));
  }
  return r.allFinite();
}

// One residual block with all residuals: the simulation couples every sample to every
// parameter, so the Jacobian is dense (central differences of the whole simulation).
class OutputErrorCost : public ceres::CostFunction {
 public:
  OutputErrorCost(const Data& d, const Eigen::VectorXd& scale, const Eigen::VectorXd& weights,
                  const std::vector<int>& free, const Eigen::VectorXd& fixed, double step)
      : d_(d), scale_(scale), w_(weights), free_(free), fixed_(fixed), step_(step) {
    set_num_residuals(static_cast<int>(d.y.size()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(free.size()));
  }

  Eigen::VectorXd physical(const double* x) const {
    Eigen::VectorXd p = fixed_;
    for (std::size_t i = 0; i < free_.size(); ++i) p(free_[i]) = scale_(free_[i]) * x[i];
    return p;
  }

  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const int m = num_residuals();
    Eigen::Map<Eigen::VectorXd> r(residuals, m);
    Eigen::VectorXd p = physical(x[0]);
    Eigen::MatrixXd yhat;
    if (!residuals_of(d_, p, w_, r, yhat)) return false;
    if (jacobians == nullptr || jacobians[0] == nullptr) return true;
    const int n = static_cast<int>(free_.size());
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> jac(
        jacobians[0], m, n);
    Eigen::VectorXd rp(m), rm(m);
    for (int i = 0; i < n; ++i) {
      const int k = free_[i];
      const double h = step_ * std::max(1.0, std::abs(x[0][i]));
      Eigen::VectorXd pp = p, pm = p;
      pp(k) += scale_(k) * h;
      pm(k) -= scale_(k) * h;
      if (!residuals_of(d_, pp, w_, rp, yhat) || !residuals_of(d_, pm, w_, rm, yhat)) return false;
      jac.col(i) = (rp - rm) / (2.0 * h);
    }
    return true;
  }

 private:
  Data d_;
  Eigen::VectorXd scale_, w_;
  std::vector<int> free_;
  Eigen::VectorXd fixed_;
  double step_;
};

std::string format(double v, int precision = 5) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", precision, v);
  return b;
}

}  // namespace

StructuredGreyBox project_to_uniform_beam(const GreyBoxModel& gm,
                                          const Eigen::Matrix3d& nominal_mass,
                                          const Eigen::Matrix3d& nominal_stiffness) {
  const Eigen::Matrix3d& mn = nominal_mass;
  if (!mn.allFinite() || !nominal_stiffness.allFinite() ||
      nominal_stiffness.bottomRightCorner<2, 2>().norm() == 0.0 ||
      mn.bottomRightCorner<2, 2>().norm() == 0.0) {
    throw std::invalid_argument(
        "project_to_uniform_beam: the nominal mass and stiffness must be "
        "finite with nonzero elastic blocks");
  }
  // Unknowns u = (m00, rho, kappa); M(u) = m00 E00 + rho (Mn - Mn00 E00), K = kappa Kn.
  // Equations (linear in u): M g = e1 (3) and M H_:,1:2 + K_:,1:2 = 0 (6), each row scaled to
  // unit size of its largest term.
  const Eigen::Matrix3d mr = [&] {
    Eigen::Matrix3d t = mn;
    t(0, 0) = 0.0;
    return t;
  }();
  const Eigen::Matrix3d kn = structured_stiffness(1.0, nominal_stiffness);
  Eigen::Matrix<double, 9, 3> a = Eigen::Matrix<double, 9, 3>::Zero();
  Eigen::Matrix<double, 9, 1> b = Eigen::Matrix<double, 9, 1>::Zero();
  const Eigen::Vector3d g = gm.input_part;
  const Eigen::Matrix3d h = gm.stiffness_part;
  for (int i = 0; i < 3; ++i) {
    a(i, 0) = i == 0 ? g(0) : 0.0;
    a(i, 1) = mr.row(i).dot(g);
    b(i) = i == 0 ? 1.0 : 0.0;
    for (int j = 1; j < 3; ++j) {
      const int r = 3 + 2 * i + (j - 1);
      a(r, 0) = i == 0 ? h(0, j) : 0.0;
      a(r, 1) = mr.row(i).dot(h.col(j));
      a(r, 2) = kn(i, j);
    }
  }
  // Row scaling: the M g = e1 rows are dimensionless; the others by the nominal stiffness.
  const double ks = kn.cwiseAbs().maxCoeff();
  a.bottomRows<6>() /= ks;
  b.bottomRows<6>() /= ks;
  const Eigen::Vector3d u = a.colPivHouseholderQr().solve(b);
  StructuredGreyBox s;
  s.m00 = u(0);
  s.rho = u(1);
  s.kappa = u(2);
  s.mass = structured_mass(u(0), u(1), mn);
  s.stiffness = structured_stiffness(u(2), nominal_stiffness);
  const Eigen::Matrix3d c = -s.mass * gm.damping_part;
  s.damping = 0.5 * (c + c.transpose());
  if (!model_from_mck(s.mass, s.stiffness, s.damping, s.model)) {
    throw std::invalid_argument(
        "project_to_uniform_beam: the projected mass matrix is not "
        "positive definite (m00 = " +
        format(u(0)) + ", rho = " + format(u(1)) + ")");
  }
  return s;
}

Eigen::VectorXd grey_box_oe_residuals(const GreyBoxModel& m,
                                      const Eigen::Ref<const Eigen::VectorXd>& x0,
                                      const Eigen::Ref<const Eigen::MatrixXd>& measurements,
                                      const Eigen::Ref<const Eigen::MatrixXd>& measurement_rows,
                                      const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                                      const Eigen::Ref<const Eigen::VectorXd>& weights) {
  if (x0.size() != 6 || measurements.rows() != tau.size() || measurement_rows.cols() != 3 ||
      measurement_rows.rows() != measurements.cols() || weights.size() != measurements.cols()) {
    throw std::invalid_argument("grey_box_oe_residuals: inconsistent sizes");
  }
  const Data d{Parametrization{}, measurements, measurement_rows, tau, ts};
  Eigen::VectorXd r(measurements.size());
  Eigen::MatrixXd yhat;
  residuals_of(d, pack(m, x0), weights, r, yhat);
  return r;
}

GreyBoxOeFit fit_grey_box_oe(const GreyBoxModel& start_model,
                             const Eigen::Ref<const Eigen::MatrixXd>& y,
                             const Eigen::Ref<const Eigen::MatrixXd>& rows,
                             const Eigen::Ref<const Eigen::VectorXd>& tau, double ts,
                             const Eigen::Ref<const Eigen::MatrixXd>& output_rows,
                             const GreyBoxOeOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const Eigen::Index n = tau.size();
  const Eigen::Index channels = y.cols();
  if (y.rows() != n) {
    throw std::invalid_argument("fit_grey_box_oe: measurements have " + std::to_string(y.rows()) +
                                " rows, the torque " + std::to_string(n) + " samples");
  }
  if (rows.cols() != 3 || rows.rows() != channels) {
    throw std::invalid_argument("fit_grey_box_oe: measurement_rows must be " +
                                std::to_string(channels) + " x 3 (one row per measurement column)");
  }
  if (n < 30) {
    throw std::invalid_argument("fit_grey_box_oe: needs at least 30 samples, got " +
                                std::to_string(n));
  }
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    throw std::invalid_argument("fit_grey_box_oe: sample period must be > 0 s");
  }
  if (!y.allFinite() || !tau.allFinite() || !rows.allFinite()) {
    throw std::invalid_argument("fit_grey_box_oe: non-finite measurements, rows or torque");
  }
  if ((tau.array() == tau(0)).all()) {
    throw std::invalid_argument("fit_grey_box_oe: the torque is constant: no excitation");
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd_r(rows, Eigen::ComputeThinU | Eigen::ComputeThinV);
  if (svd_r.singularValues()(svd_r.singularValues().size() - 1) <=
      1e-10 * svd_r.singularValues()(0)) {
    throw std::invalid_argument(
        "fit_grey_box_oe: measurement_rows have rank < 3: the sensors do "
        "not determine q");
  }
  if (!o.noise_std.empty()) {
    if (static_cast<Eigen::Index>(o.noise_std.size()) != channels) {
      throw std::invalid_argument("fit_grey_box_oe: noise_std has " +
                                  std::to_string(o.noise_std.size()) + " entries for " +
                                  std::to_string(channels) + " measurement channels");
    }
    for (double s : o.noise_std) {
      if (!(s > 0.0) || !std::isfinite(s)) {
        throw std::invalid_argument("fit_grey_box_oe: noise_std entries must be > 0");
      }
    }
  }
  Eigen::MatrixXd out_rows = output_rows;
  if (out_rows.size() == 0) out_rows = Eigen::RowVector3d(1.0, 0.0, 0.0);
  if (out_rows.cols() != 3)
    throw std::invalid_argument("fit_grey_box_oe: output_rows must be p x 3");

  GreyBoxOeFit fit;
  fit.start = start_model;
  fit.start.friction_part.setZero();
  for (int i = 0; i < 3; ++i) fit.start.stiffness_part(i, 0) = 0.0;

  // Least-squares q from the sensors (unit weights here; the start state and the scales only).
  const Eigen::MatrixXd pinv = svd_r.solve(Eigen::MatrixXd::Identity(channels, channels));
  const Eigen::MatrixXd q_ls = y * pinv.transpose();  // n x 3
  Vector6d x0 = Vector6d::Zero();
  x0.head<3>() = q_ls.row(0).transpose();
  const Eigen::Index lag = std::min<Eigen::Index>(5, n - 1);
  x0.tail<3>() = (q_ls.row(lag) - q_ls.row(0)).transpose() / (lag * ts);

  Parametrization param;
  param.structure = o.structure;
  const int nm = param.model_parameters();
  const int n_all = nm + 6;
  Eigen::VectorXd p0(n_all);
  Eigen::VectorXd scale(n_all);
  const auto block_scale = [&](int first, int count) {
    const double big = std::max(p0.segment(first, count).cwiseAbs().maxCoeff(), 1e-300);
    for (int i = first; i < first + count; ++i) scale(i) = std::max(std::abs(p0(i)), 1e-3 * big);
  };
  // Scales: each parameter's magnitude, floored at 1e-3 of its block's largest; the states by
  // the spread of the measured coordinates.
  if (o.structure == GreyBoxOeStructure::kFree) {
    p0 = pack(fit.start, x0);
    block_scale(0, 6);
    block_scale(6, 9);
    block_scale(15, 3);
  } else {
    param.nominal_mass = o.nominal_mass;
    param.nominal_stiffness = o.nominal_stiffness;
    const StructuredGreyBox sb =
        project_to_uniform_beam(fit.start, o.nominal_mass, o.nominal_stiffness);
    p0.head<3>() << sb.m00, sb.rho, sb.kappa;
    p0.segment<6>(3) << sb.damping(0, 0), sb.damping(0, 1), sb.damping(0, 2), sb.damping(1, 1),
        sb.damping(1, 2), sb.damping(2, 2);
    p0.tail<6>() = x0;
    fit.start = sb.model;
    for (int i = 0; i < 3; ++i) scale(i) = std::max(std::abs(p0(i)), 1e-300);
    block_scale(3, 6);
  }
  for (int i = 0; i < 3; ++i) {
    const double spread =
        std::max(std::sqrt((q_ls.col(i).array() - q_ls.col(i).mean()).square().mean()), 1e-12);
    scale(nm + i) = spread;
    scale(nm + 3 + i) = spread / (100.0 * ts);
  }
  std::vector<int> free;
  for (int i = 0; i < (o.estimate_initial_state ? n_all : nm); ++i) free.push_back(i);
  const int nf = static_cast<int>(free.size());
  const Data d{param, y, rows, tau, ts};

  // Initial weights: the given noise levels, else the start model's residual RMS per channel.
  Eigen::VectorXd w = Eigen::VectorXd::Ones(channels);
  Eigen::VectorXd r(y.size());
  Eigen::MatrixXd yhat;
  Eigen::VectorXd signal_std(channels);
  for (Eigen::Index c = 0; c < channels; ++c) {
    signal_std(c) = std::sqrt((y.col(c).array() - y.col(c).mean()).square().mean());
  }
  const auto rms_weights = [&](const Eigen::VectorXd& p, Eigen::VectorXd& weights) {
    Eigen::VectorXd ones = Eigen::VectorXd::Ones(channels), e(y.size());
    if (!residuals_of(d, p, ones, e, yhat)) return false;
    for (Eigen::Index c = 0; c < channels; ++c) {
      const double rms = std::sqrt(e.segment(c * n, n).squaredNorm() / n);
      weights(c) = 1.0 / std::max(rms, 1e-9 * signal_std(c) + 1e-300);
    }
    return true;
  };
  if (!o.noise_std.empty()) {
    for (Eigen::Index c = 0; c < channels; ++c) w(c) = 1.0 / o.noise_std[c];
  } else if (!rms_weights(p0, w)) {
    throw std::invalid_argument("fit_grey_box_oe: the start model's simulation is not finite");
  }

  Eigen::VectorXd x(nf);
  for (int i = 0; i < nf; ++i) x(i) = p0(free[i]) / scale(free[i]);
  ceres::Solver::Summary summary;
  double initial_cost = -1.0;
  int iterations = 0;
  Eigen::VectorXd p = p0;
  for (int pass = 0; pass <= std::max(0, o.reweight_passes); ++pass) {
    OutputErrorCost* cost = new OutputErrorCost(d, scale, w, free, p, o.difference_step);
    ceres::Problem problem;
    problem.AddResidualBlock(cost, nullptr, x.data());
    ceres::Solver::Options so = detail::dense_lm_options(
        o.max_iterations, o.function_tolerance, o.parameter_tolerance, o.gradient_tolerance);
    ceres::Solve(so, &problem, &summary);
    if (initial_cost < 0.0) initial_cost = summary.initial_cost;
    iterations += std::max(0, static_cast<int>(summary.iterations.size()) - 1);
    p = cost->physical(x.data());
    fit.passes = pass + 1;
    if (pass == o.reweight_passes || summary.termination_type == ceres::FAILURE) break;
    Eigen::VectorXd w_new(channels);
    if (!rms_weights(p, w_new)) break;
    const bool changed = ((w_new.array() / w.array() - 1.0).abs() > 0.05).any();
    w = w_new;
    if (!changed) break;
  }

  if (!param.to_model(p, fit.model)) fit.model = fit.start;
  fit.initial_state = p.tail<6>();
  if (o.structure == GreyBoxOeStructure::kUniformBeam) {
    fit.mass = structured_mass(p(0), p(1), o.nominal_mass);
    fit.stiffness = structured_stiffness(p(2), o.nominal_stiffness);
    fit.damping = symmetric_from(p.data() + 3);
  }
  fit.parameters = fit.model.parameters();
  fit.weights = w;

  // Gauss-Newton covariance at the optimum, scaled by the weighted residual variance.
  fit.standard_deviations.setZero();
  const int m = static_cast<int>(y.size());
  {
    OutputErrorCost cost(d, scale, w, free, p, o.difference_step);
    Eigen::VectorXd xs(nf);
    for (int i = 0; i < nf; ++i) xs(i) = p(free[i]) / scale(free[i]);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> jac(m, nf);
    const double* xp = xs.data();
    double* jp = jac.data();
    if (cost.Evaluate(&xp, r.data(), &jp)) {
      const double sigma2 = r.squaredNorm() / std::max(1, m - nf);
      const Eigen::MatrixXd jtj = jac.transpose() * jac;
      const Eigen::LDLT<Eigen::MatrixXd> ldlt(jtj);
      if (ldlt.info() == Eigen::Success) {
        const Eigen::MatrixXd cov = ldlt.solve(Eigen::MatrixXd::Identity(nf, nf)) * sigma2;
        if (o.structure == GreyBoxOeStructure::kFree) {
          Eigen::VectorXd sd = Eigen::VectorXd::Zero(n_all);
          for (int i = 0; i < nf; ++i) {
            sd(free[i]) = scale(free[i]) * std::sqrt(std::max(cov(i, i), 0.0));
          }
          fit.standard_deviations = unpack(sd).parameters();
        } else {
          // First-order propagation to the 7 x 3 layout through the parametrization.
          const Eigen::Matrix<double, 7, 3> t0 = fit.model.parameters();
          Eigen::MatrixXd dt(21, nf);
          dt.setZero();
          for (int i = 0; i < nf; ++i) {
            if (free[i] >= nm) continue;
            Eigen::VectorXd pp = p;
            const double h = 1e-6 * scale(free[i]);
            pp(free[i]) += h;
            GreyBoxModel mp;
            if (!param.to_model(pp, mp)) continue;
            const Eigen::Matrix<double, 7, 3> tp = mp.parameters();
            const Eigen::Matrix<double, 7, 3> diff = (tp - t0) / h * scale(free[i]);
            dt.col(i) = Eigen::Map<const Eigen::VectorXd>(diff.data(), 21);
          }
          const Eigen::VectorXd var = (dt * cov * dt.transpose()).diagonal();
          fit.standard_deviations = Eigen::Map<const Eigen::Matrix<double, 7, 3>>(
              var.cwiseMax(0.0).cwiseSqrt().eval().data());
        }
      }
    }
  }

  fit.continuous = fit.model.continuous(out_rows);
  fit.discrete_0_5ms = model::c2d(fit.continuous, 0.5e-3);
  fit.discrete_1ms = model::c2d(fit.continuous, 1e-3);

  // Per-channel simulation fit and the report's fit (first output row on the least-squares q,
  // as fit_grey_box reports it).
  Eigen::VectorXd e(y.size());
  const bool finite = residuals_of(d, p, Eigen::VectorXd::Ones(channels), e, yhat);
  fit.channel_fit_percent = Eigen::VectorXd::Zero(channels);
  FitReport& rep = fit.report;
  if (finite) {
    for (Eigen::Index c = 0; c < channels; ++c) {
      if (signal_std(c) > 0.0) fit.channel_fit_percent(c) = fit_percent(y.col(c), yhat.col(c));
    }
    const Eigen::MatrixXd wr = w.asDiagonal() * rows;
    const Eigen::MatrixXd q_w =
        (wr.colPivHouseholderQr().solve((y * w.asDiagonal()).transpose())).transpose();
    const Eigen::VectorXd ymeas = q_w * out_rows.row(0).transpose();
    const Eigen::MatrixXd q_sim = yhat * pinv.transpose();
    const Eigen::VectorXd ysim = q_sim * out_rows.row(0).transpose();
    if ((ymeas.array() - ymeas.mean()).matrix().norm() > 0.0) {
      rep.simulation_fit = {fit_percent(ymeas, ysim), 0};
    }
  }
  rep.method = "grey-box output error (ZOH simulation, Ceres LM, central differences)";
  rep.structure = std::string(o.structure == GreyBoxOeStructure::kFree
                                  ? "q'' = H q + J q' + g tau: H (6), J (9), g (3)"
                                  : "uniform-beam M (m00, rho), K (kappa), C symmetric (6)") +
                  (o.estimate_initial_state ? " + x0 (6)" : "") + " on " +
                  std::to_string(channels) + " sensors";
  rep.termination = detail::termination_from_ceres(summary.termination_type, summary.message);
  rep.iterations = iterations;
  rep.initial_cost = initial_cost;
  rep.final_cost = summary.final_cost;
  rep.samples = static_cast<int>(n);
  rep.parameters = nf;
  const double sse = 2.0 * summary.final_cost;
  rep.loss = sse / m;
  if (rep.loss > 0.0) {
    rep.aic = m * std::log(rep.loss) + 2.0 * nf;
    rep.bic = m * std::log(rep.loss) + nf * std::log(static_cast<double>(m));
    rep.fpe = rep.loss * (1.0 + static_cast<double>(nf) / m) / (1.0 - static_cast<double>(nf) / m);
  }
  std::string fits;
  for (Eigen::Index c = 0; c < channels; ++c) {
    fits += (c ? ", " : "") + format(fit.channel_fit_percent(c), 6) + "%";
  }
  rep.message =
      summary.message + " (" + std::to_string(fit.passes) +
      " solve(s), weights re-estimated from the residuals); sensor simulation fits: " + fits;
  fit.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  if (start_model.friction_part.norm() > 0.0) {
    rep.warnings.push_back(
        "the start model's Coulomb column was dropped (not simulated; for a "
        "one-signed theta' it scales g)");
  }
  if (!finite) rep.warnings.push_back("the final model's simulation is not finite");
  const Eigen::VectorXcd poles = fit.continuous.poles();
  for (Eigen::Index i = 0; i < poles.size(); ++i) {
    if (poles(i).real() > 1e-9 * std::max(1.0, std::abs(poles(i)))) {
      rep.warnings.push_back("unstable identified model: pole at s = " + format(poles(i).real()) +
                             "+" + format(poles(i).imag()) + "j");
    }
  }
  return fit;
}

}  // namespace flexid::ident
