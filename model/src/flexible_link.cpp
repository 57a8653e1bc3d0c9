#include "flexid/model/flexible_link.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace flexid::model {
namespace {

// 5-point Gauss-Legendre on [0, 1]: exact to degree 9, enough for x * N N^T (degree 7) and
// the geometric stiffness P(x) N' N'^T (degree 6).
constexpr std::array<double, 5> kGaussPoint = {0.04691007703066800, 0.23076534494715845, 0.5,
                                               0.76923465505284155, 0.95308992296933200};
constexpr std::array<double, 5> kGaussWeight = {0.11846344252809454, 0.23931433524968324,
                                                0.28444444444444444, 0.23931433524968324,
                                                0.11846344252809454};

struct Shape {
  Eigen::Vector4d n, dn, ddn;  // values, d/ds, d^2/ds^2 of the 4 element Hermite functions
};

Shape hermite(double xi, double h) {
  const double x2 = xi * xi, x3 = x2 * xi;
  Shape s;
  s.n << 1 - 3 * x2 + 2 * x3, h * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, h * (-x2 + x3);
  s.dn << (-6 * xi + 6 * x2) / h, 1 - 4 * xi + 3 * x2, (6 * xi - 6 * x2) / h, -2 * xi + 3 * x2;
  s.ddn << (-6 + 12 * xi) / (h * h), (-4 + 6 * xi) / h, (6 - 12 * xi) / (h * h), (-2 + 6 * xi) / h;
  return s;
}

// Global index of element e's local dof (0..3), or -1 for the clamped root node.
int global_dof(int e, int local) {
  const int node = e + local / 2;  // 0 = root
  if (node == 0) return -1;
  return 1 + 2 * (node - 1) + local % 2;
}

}  // namespace

OutputChannel parse_output_channel(std::string_view name) {
  if (name == "tip") return OutputChannel::kTip;
  if (name == "hub") return OutputChannel::kHub;
  if (name == "gauge1") return OutputChannel::kGauge1;
  if (name == "gauge2") return OutputChannel::kGauge2;
  if (name == "gauge3") return OutputChannel::kGauge3;
  throw std::invalid_argument("unknown output '" + std::string(name) +
                              "' (expected tip, hub, gauge1, gauge2 or gauge3)");
}

std::string to_string(OutputChannel c) {
  switch (c) {
    case OutputChannel::kTip:
      return "tip";
    case OutputChannel::kHub:
      return "hub";
    case OutputChannel::kGauge1:
      return "gauge1";
    case OutputChannel::kGauge2:
      return "gauge2";
    case OutputChannel::kGauge3:
      return "gauge3";
  }
  return "?";
}

FlexibleLinkModel::FlexibleLinkModel(const PhysicalParams& params, int elements)
    : params_(params), elements_(elements) {
  validate(params_);
  if (elements_ < 1 || elements_ > kMaxElements) {
    throw std::invalid_argument("parameter 'elements': expected an integer in 1.." +
                                std::to_string(kMaxElements) + ", got " +
                                std::to_string(elements_));
  }
  const int n = dofs();
  const double rho_a = params_.mass_per_length_kg_m(), ei = params_.flexural_rigidity_n_m2();
  const double r = params_.hub_radius_m, l = params_.beam_length_m, h = l / elements_;
  const double tip_x = r + l, mt = params_.tip_mass_kg, jt = params_.tip_inertia_kg_m2;
  m_ = Eigen::MatrixXd::Zero(n, n);
  k_ = Eigen::MatrixXd::Zero(n, n);
  kg_ = Eigen::MatrixXd::Zero(n, n);
  m_(0, 0) = params_.hub_inertia_kg_m2;
  for (int e = 0; e < elements_; ++e) {
    for (std::size_t g = 0; g < kGaussPoint.size(); ++g) {
      const double xi = kGaussPoint[g], w = kGaussWeight[g] * h;
      const double x = r + (e + xi) * h;
      const Shape s = hermite(xi, h);
      const double axial = rho_a * (tip_x * tip_x - x * x) / 2.0 + mt * tip_x;
      m_(0, 0) += rho_a * x * x * w;
      for (int a = 0; a < 4; ++a) {
        const int ga = global_dof(e, a);
        if (ga < 0) continue;
        m_(0, ga) += rho_a * x * s.n(a) * w;
        m_(ga, 0) += rho_a * x * s.n(a) * w;
        for (int b = 0; b < 4; ++b) {
          const int gb = global_dof(e, b);
          if (gb < 0) continue;
          m_(ga, gb) += rho_a * s.n(a) * s.n(b) * w;
          k_(ga, gb) += ei * s.ddn(a) * s.ddn(b) * w;
          kg_(ga, gb) += axial * s.dn(a) * s.dn(b) * w;
        }
      }
    }
  }
  // Tip body: mass at (r+L) moving with (r+L) theta' + w_N', inertia turning with theta' + w'_N'.
  const int tw = n - 2, ts = n - 1;
  m_(0, 0) += mt * tip_x * tip_x + jt;
  m_(0, tw) += mt * tip_x;
  m_(tw, 0) += mt * tip_x;
  m_(0, ts) += jt;
  m_(ts, 0) += jt;
  m_(tw, tw) += mt;
  m_(ts, ts) += jt;

  c_ = Eigen::MatrixXd::Zero(n, n);
  if (params_.damping_model == DampingModel::kRayleigh) {
    c_ = params_.rayleigh_mass_coefficient_per_s * m_ +
         params_.rayleigh_stiffness_coefficient_s * k_;
  } else if (!params_.modal_damping_ratios.empty()) {
    // C = M Phi diag(2 zeta_i omega_i) Phi^T M with mass-normalized modes, flexible modes only:
    // the rigid mode's damping is the joint friction.
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(k_, m_);
    const Eigen::MatrixXd& phi = es.eigenvectors();
    Eigen::VectorXd diag = Eigen::VectorXd::Zero(n);
    for (int i = 1; i < n; ++i) {
      const std::size_t idx = std::min<std::size_t>(i - 1, params_.modal_damping_ratios.size() - 1);
      diag(i) =
          2.0 * params_.modal_damping_ratios[idx] * std::sqrt(std::max(0.0, es.eigenvalues()(i)));
    }
    c_ = m_ * phi * diag.asDiagonal() * phi.transpose() * m_;
    c_ = 0.5 * (c_ + c_.transpose());
  }
  c_(0, 0) += params_.joint_viscous_friction_n_m_s_per_rad;
}

Eigen::VectorXd FlexibleLinkModel::natural_frequencies_rad_s() const {
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(k_, m_, Eigen::EigenvaluesOnly);
  Eigen::VectorXd w(dofs() - 1);
  for (int i = 1; i < dofs(); ++i) w(i - 1) = std::sqrt(std::max(0.0, es.eigenvalues()(i)));
  return w;
}

namespace {
// Element and local coordinate of a point s along the beam.
std::pair<int, double> locate(double s, double l, int elements) {
  if (!(s >= 0.0 && s <= l)) {
    throw std::invalid_argument("position " + std::to_string(s) + " m is outside the beam [0, " +
                                std::to_string(l) + "] m");
  }
  const double h = l / elements;
  const int e = std::min(elements - 1, static_cast<int>(std::floor(s / h)));
  return {e, s / h - e};
}
}  // namespace

Eigen::RowVectorXd FlexibleLinkModel::deflection_row(double s_m) const {
  const auto [e, xi] = locate(s_m, params_.beam_length_m, elements_);
  const Shape s = hermite(xi, params_.beam_length_m / elements_);
  Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(dofs());
  for (int a = 0; a < 4; ++a) {
    if (global_dof(e, a) >= 0) row(global_dof(e, a)) = s.n(a);
  }
  return row;
}

Eigen::RowVectorXd FlexibleLinkModel::slope_row(double s_m) const {
  const auto [e, xi] = locate(s_m, params_.beam_length_m, elements_);
  const Shape s = hermite(xi, params_.beam_length_m / elements_);
  Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(dofs());
  for (int a = 0; a < 4; ++a) {
    if (global_dof(e, a) >= 0) row(global_dof(e, a)) = s.dn(a);
  }
  return row;
}

Eigen::RowVectorXd FlexibleLinkModel::curvature_row(double s_m) const {
  const auto [e, xi] = locate(s_m, params_.beam_length_m, elements_);
  const Shape s = hermite(xi, params_.beam_length_m / elements_);
  Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(dofs());
  for (int a = 0; a < 4; ++a) {
    if (global_dof(e, a) >= 0) row(global_dof(e, a)) = s.ddn(a);
  }
  return row;
}

double FlexibleLinkModel::curvature_at(double s_m,
                                       const Eigen::Ref<const Eigen::VectorXd>& q) const {
  const auto [e, xi] = locate(s_m, params_.beam_length_m, elements_);
  const Shape s = hermite(xi, params_.beam_length_m / elements_);
  double kappa = 0.0;
  for (int a = 0; a < 4; ++a) {
    if (global_dof(e, a) >= 0) kappa += s.ddn(a) * q(global_dof(e, a));
  }
  return kappa;
}

Eigen::RowVectorXd FlexibleLinkModel::tip_displacement_row() const {
  Eigen::RowVectorXd row = deflection_row(params_.beam_length_m);
  row(0) = params_.hub_radius_m + params_.beam_length_m;
  return row;
}

Eigen::RowVectorXd FlexibleLinkModel::hub_angle_row() const {
  Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(dofs());
  row(0) = 1.0;
  return row;
}

Eigen::RowVectorXd FlexibleLinkModel::output_row(OutputChannel c) const {
  switch (c) {
    case OutputChannel::kTip:
      return tip_displacement_row();
    case OutputChannel::kHub:
      return hub_angle_row();
    default:
      break;
  }
  const std::size_t g =
      static_cast<std::size_t>(c) - static_cast<std::size_t>(OutputChannel::kGauge1);
  if (g >= params_.gauge_positions_m.size()) {
    throw std::invalid_argument("output '" + to_string(c) + "' needs gauge_positions_m[" +
                                std::to_string(g) + "], but only " +
                                std::to_string(params_.gauge_positions_m.size()) +
                                " gauge positions are given");
  }
  return curvature_row(params_.gauge_positions_m[g]);
}

LinearModel FlexibleLinkModel::state_space(const std::vector<OutputChannel>& outputs) const {
  const int n = dofs();
  const Eigen::LDLT<Eigen::MatrixXd> mass_ldlt(m_);
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  a.topRightCorner(n, n).setIdentity();
  a.bottomLeftCorner(n, n) = -mass_ldlt.solve(k_);
  a.bottomRightCorner(n, n) = -mass_ldlt.solve(c_);
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(2 * n, 1);
  b.bottomRows(n) = mass_ldlt.solve(Eigen::VectorXd::Unit(n, 0));
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(outputs.size(), 2 * n);
  for (std::size_t i = 0; i < outputs.size(); ++i) c.row(i).head(n) = output_row(outputs[i]);
  LinearModel model(a, b, c, Eigen::MatrixXd::Zero(outputs.size(), 1), 0.0);
  std::vector<std::string> q = {"theta_rad"};
  for (int j = 1; j <= elements_; ++j) {
    q.push_back("w" + std::to_string(j) + "_m");
    q.push_back("slope" + std::to_string(j) + "_rad");
  }
  for (const auto& s : q) model.state_names.push_back(s);
  for (const auto& s : q) model.state_names.push_back(s + "_per_s");
  model.input_names = {"torque_Nm"};
  for (auto o : outputs) model.output_names.push_back(to_string(o));
  model.exact_structure = true;
  return model;
}

ModalModel FlexibleLinkModel::modal_state_space(const std::vector<OutputChannel>& outputs,
                                                int flexible_modes) const {
  const int n = dofs();
  if (flexible_modes >= n) {
    throw std::invalid_argument("modal model: " + std::to_string(flexible_modes) +
                                " flexible modes requested; " + std::to_string(elements_) +
                                " element(s) have " + std::to_string(n - 1));
  }
  const int kept = flexible_modes < 0 ? n : flexible_modes + 1;  // with the rigid mode
  // K phi = w^2 M phi; Eigen normalizes Phi^T M Phi = I. The first eigenvalue is the rigid
  // mode's 0 (theta has no stiffness).
  const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(k_, m_);
  const Eigen::MatrixXd& phi = es.eigenvectors();
  Eigen::VectorXd w(n);
  w(0) = 0.0;
  for (int i = 1; i < n; ++i) w(i) = std::sqrt(std::max(0.0, es.eigenvalues()(i)));
  const Eigen::MatrixXd dm = phi.transpose() * c_ * phi;  // modal damping, all modes
  const Eigen::VectorXd fm = phi.row(0).transpose();      // Phi^T e_theta
  Eigen::MatrixXd cm(outputs.size(), n);
  for (std::size_t i = 0; i < outputs.size(); ++i) cm.row(i) = output_row(outputs[i]) * phi;

  // Position states scaled by w (the rigid one by 1).
  Eigen::VectorXd scale = w.head(kept);
  scale(0) = 1.0;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * kept, 2 * kept);
  a.topRightCorner(kept, kept) = scale.asDiagonal();
  Eigen::VectorXd wk = w.head(kept);
  a.bottomLeftCorner(kept, kept) = -Eigen::MatrixXd(wk.asDiagonal());
  a.bottomRightCorner(kept, kept) = -dm.topLeftCorner(kept, kept);
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(2 * kept, 1);
  b.bottomRows(kept) = fm.head(kept);
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(outputs.size(), 2 * kept);
  c.leftCols(kept) = cm.leftCols(kept) * scale.cwiseInverse().asDiagonal();
  ModalModel out;
  out.model = LinearModel(a, b, c, Eigen::MatrixXd::Zero(outputs.size(), 1), 0.0);
  out.model.state_names.push_back("eta0_rad");
  for (int i = 1; i < kept; ++i)
    out.model.state_names.push_back("w" + std::to_string(i) + "_eta" + std::to_string(i));
  for (int i = 0; i < kept; ++i)
    out.model.state_names.push_back("eta" + std::to_string(i) + "_per_s");
  out.model.input_names = {"torque_Nm"};
  out.model.exact_structure = true;
  for (auto o : outputs) out.model.output_names.push_back(to_string(o));
  out.kept_frequencies_rad_s = w.segment(1, kept - 1);
  out.dropped_frequencies_rad_s = w.tail(n - kept);
  const int dropped = n - kept;
  out.dropped_residues.resize(outputs.size(), dropped);
  out.static_error = Eigen::VectorXd::Zero(outputs.size());
  out.hinf_error_bound = Eigen::VectorXd::Zero(outputs.size());
  for (int j = 0; j < dropped; ++j) {
    const int m = kept + j;
    const double zeta = dm(m, m) / (2.0 * w(m));
    for (std::size_t i = 0; i < outputs.size(); ++i) {
      const double r = cm(i, m) * fm(m);
      out.dropped_residues(i, j) = r;
      out.static_error(i) += r / (w(m) * w(m));
      const double peak =
          zeta >= std::sqrt(0.5)
              ? std::abs(r) / (w(m) * w(m))
              : (zeta > 0.0
                     ? std::abs(r) / (2.0 * zeta * w(m) * w(m) * std::sqrt(1.0 - zeta * zeta))
                     : (r == 0.0 ? 0.0 : std::numeric_limits<double>::infinity()));
      out.hinf_error_bound(i) += peak;
    }
  }
  return out;
}

LinearModel to_seed_coordinates(const LinearModel& m, double beam_length_m) {
  if (m.states() != 6) {
    throw std::invalid_argument("to_seed_coordinates: expects the N = 1 model with 6 states, got " +
                                std::to_string(m.states()));
  }
  Eigen::Matrix3d s = Eigen::Vector3d(1.0, 1.0, -beam_length_m).asDiagonal();
  Eigen::MatrixXd t = Eigen::MatrixXd::Zero(6, 6);
  t.topRightCorner(3, 3) = s;  // seed velocities first
  t.bottomLeftCorner(3, 3) = s;
  const Eigen::MatrixXd ti = t.inverse();
  LinearModel out(t * m.a() * ti, t * m.b(), m.c() * ti, m.d(), m.sample_period_s());
  out.state_names = {"theta_dot", "eta1_dot", "eta2_dot", "theta", "eta1", "eta2"};
  out.input_names = m.input_names;
  out.output_names = m.output_names;
  return out;
}

}  // namespace flexid::model
