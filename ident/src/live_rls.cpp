#include "flexid/ident/live_rls.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/reconstruction.hpp"

namespace flexid::ident {
namespace {

// The loop hands over calibrated curvatures (1/m), so the reconstruction's gauges have unit gain
// and no offset; zero noise gives the unweighted least squares over the three gauges.
std::vector<model::GaugeCalibration> calibrated_gauges(const model::PhysicalParams& p) {
  if (p.gauge_positions_m.size() != 3) {
    throw std::invalid_argument("live RLS needs 3 gauges, got " +
                                std::to_string(p.gauge_positions_m.size()));
  }
  std::vector<model::GaugeCalibration> g;
  for (double x : p.gauge_positions_m) {
    g.push_back({.position_m = x, .gain_per_inv_m = 1.0, .offset = 0.0, .noise_std = 0.0});
  }
  return g;
}

}  // namespace

LiveRls::LiveRls(const model::PhysicalParams& p, double period_s, const LiveRlsOptions& o)
    : options_(o),
      period_s_(period_s),
      gauge_to_w_(
          model::CoordinateReconstructor(model::FlexibleLinkModel(p, 1), calibrated_gauges(p))
              .estimator()),
      rls_(o.grey_box.rls),
      zoh_rls_(o.zoh.rls),
      zoh_riv_(o.zoh.rls.forgetting_factor) {
  const model::FlexibleLinkModel link(p, 1);
  output_rows_.row(0) = link.output_row(model::OutputChannel::kTip);
  output_rows_.row(1) = link.output_row(model::OutputChannel::kHub);
  for (int g = 0; g < 3; ++g) output_rows_.row(2 + g) = link.curvature_row(p.gauge_positions_m[g]);
  const int m = o.half_window;
  w0_ = model::savitzky_golay_weights(m, o.polynomial_order, 0, m);
  w1_ = model::savitzky_golay_weights(m, o.polynomial_order, 1, m) / period_s;
  w2_ = model::savitzky_golay_weights(m, o.polynomial_order, 2, m) / (period_s * period_s);
  window_.setZero(4, 2 * m + 1);
  if (o.instrument_delay < 0 || o.instrument_delay >= kMaxInstrumentDelay) {
    throw std::invalid_argument("live RLS: instrument_delay must be in [0, " +
                                std::to_string(kMaxInstrumentDelay - 1) + "], got " +
                                std::to_string(o.instrument_delay));
  }
  if (!(o.prefilter_hz >= 0.0) || o.prefilter_hz * period_s >= 0.45) {
    throw std::invalid_argument("live RLS: prefilter_hz must be in [0, 0.45 / period) = [0, " +
                                std::to_string(0.45 / period_s) + "), got " +
                                std::to_string(o.prefilter_hz));
  }
  if (o.prefilter_hz > 0.0) {
    // Bilinear transform with prewarping; the two sections' Q of a 4th-order Butterworth.
    prefilter_ = true;
    const double k = std::tan(M_PI * o.prefilter_hz * period_s);
    const double qs[2] = {0.54119610014619698, 1.3065629648763766};
    for (int j = 0; j < 2; ++j) {
      const double norm = 1.0 / (1.0 + k / qs[j] + k * k);
      const double b0 = k * k * norm;
      biquad_[j] = {b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) * norm, (1.0 - k / qs[j] + k * k) * norm};
    }
  }
}

double LiveRls::filter(int signal, double x) {
  for (int j = 0; j < 2; ++j) {
    const auto& c = biquad_[j];
    auto& st = filter_state_[signal][j];
    const double y = c[0] * x + c[1] * st[0] + c[2] * st[1] - c[3] * st[2] - c[4] * st[3];
    st[1] = st[0];
    st[0] = x;
    st[3] = st[2];
    st[2] = y;
    x = y;
  }
  return x;
}

long long LiveRls::updates() const {
  return options_.method == LiveRlsMethod::kZohArx ? zoh_rls_.updates() : rls_.updates();
}

double LiveRls::covariance_trace() const {
  return options_.method == LiveRlsMethod::kZohArx ? zoh_rls_.covariance_trace()
                                                   : rls_.covariance_trace();
}

GreyBoxModel LiveRls::model() const { return GreyBoxModel::from_parameters(parameters()); }

Eigen::Matrix<double, 7, 3> LiveRls::parameters() const {
  return options_.method == LiveRlsMethod::kZohArx ? zoh_parameters_ : rls_.parameters();
}

void LiveRls::refresh_modes() {
  if (options_.method == LiveRlsMethod::kZohArx && zoh_rls_.updates() > 0) {
    ZohGreyBoxParameters theta = zoh_rls_.parameters();
    if (options_.instrument_delay > 0) {
      const int active =
          options_.zoh.coulomb_friction ? kZohGreyBoxParameters : kZohGreyBoxParameters - 1;
      ZohGreyBoxParameters iv;
      if (zoh_riv_.solve(active, iv)) theta = iv;
    }
    try {
      const ZohConversion c = to_grey_box(ZohArx::from_parameters(theta, period_s_));
      const Eigen::Matrix<double, 7, 3> p = c.model.parameters();
      if (p.allFinite()) zoh_parameters_ = p;
    } catch (const std::domain_error&) {
      // Early estimates may have no ZOH equivalent (a real pole <= 0): keep the last one.
    }
  }
  const ModalEstimate m = modes();
  for (std::size_t i = 0; i < 2; ++i) {
    const bool found = i < m.frequencies_rad_s.size();
    last_modes_[2 * i] = found ? m.frequencies_rad_s[i] : 0.0;
    last_modes_[2 * i + 1] = found ? m.damping_ratios[i] : 0.0;
  }
}

void LiveRls::push(double theta, const std::array<double, 3>& kappa, double tau) {
  Eigen::Vector3d q;
  q(0) = theta;
  q.tail<2>().noalias() = gauge_to_w_ * Eigen::Map<const Eigen::Vector3d>(kappa.data());
  if (options_.method == LiveRlsMethod::kZohArx) {
    // Sample k completes the regression row of k - 1: y_k-1 = [theta_k - theta_k-1, w_k].
    if (prefilter_) {
      if (count_ == 0) {
        // Start each filter in steady state at the first sample (unit DC gain): a run starts
        // at rest, where any constant theta is an equilibrium, so the filtered signals obey
        // the difference equation from the first sample (zero states would filter a jump
        // from 0 to theta_0 the arm never made).
        const double first[4] = {q(0), q(1), q(2), tau};
        for (int i = 0; i < 4; ++i) {
          for (auto& st : filter_state_[i]) st.fill(first[i]);
        }
      }
      for (int i = 0; i < 3; ++i) q(i) = filter(i, q(i));
      tau = filter(3, tau);
    }
    if (count_ >= 2) {
      const ZohGreyBoxRegressor phi =
          zoh_grey_box_regressor(q1_, q2_, tau1_, tau2_, period_s_, options_.zoh);
      const Eigen::Vector3d y = zoh_grey_box_output(q, q1_);
      zoh_rls_.update(phi, y);
      const int d = options_.instrument_delay;
      if (d > 0) {
        if (rows_ >= d) {
          zoh_riv_.update(phi_history_[(phi_head_ - d + kMaxInstrumentDelay) % kMaxInstrumentDelay],
                          phi, y);
        }
        phi_history_[phi_head_] = phi;
        phi_head_ = (phi_head_ + 1) % kMaxInstrumentDelay;
      }
      ++rows_;
    } else {
      ++count_;
    }
    q2_ = q1_;
    q1_ = q;
    tau2_ = tau1_;
    tau1_ = tau;
    return;
  }
  const int n = static_cast<int>(window_.cols());
  window_.col(head_).head<3>() = q;
  window_(3, head_) = tau;
  head_ = (head_ + 1) % n;
  if (count_ < n) ++count_;
  if (count_ < n) return;
  // Oldest sample is at head_; weights index 0 .. n-1 from oldest to newest.
  q.setZero();
  Eigen::Vector3d qd = q, qdd = q;
  for (int j = 0; j < n; ++j) {
    const int c = (head_ + j) % n;
    q += w0_(j) * window_.col(c).head<3>();
    qd += w1_(j) * window_.col(c).head<3>();
    qdd += w2_(j) * window_.col(c).head<3>();
  }
  // The fitted q'' at the centre is a smoothed acceleration: with a torque that steps every
  // period (ZOH), q'' jumps at every sample, and the window's polynomial averages them. The
  // same smoothing applied to the torque keeps the regression consistent (filtering both sides
  // of a linear ODE with one linear filter preserves it); u_j acts on [t_j, t_j+1), so the
  // value at t_j is the mean of u_j-1 and u_j.
  double tau_c = 0.0;
  for (int j = 0; j < n; ++j) {
    const int c = (head_ + j) % n;
    const int prev = (head_ + std::max(j - 1, 0)) % n;
    tau_c += w0_(j) * 0.5 * (window_(3, c) + window_(3, prev));
  }
  const GreyBoxRegressor phi = grey_box_regressor(q, qd, tau_c, options_.grey_box);
  rls_.update(phi, qdd);
}

ModalEstimate LiveRls::modes() const {
  const GreyBoxModel g = model();
  Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Zero();
  a.topRightCorner<3, 3>().setIdentity();
  a.bottomLeftCorner<3, 3>() = g.stiffness_part;
  a.bottomRightCorner<3, 3>() = g.damping_part;
  const Eigen::VectorXcd lambda = a.eigenvalues();
  std::vector<std::pair<double, double>> pairs;  // (omega, zeta) of complex pairs, Im > 0.
  for (int i = 0; i < lambda.size(); ++i) {
    if (lambda(i).imag() > 1e-9) {
      const double w = std::abs(lambda(i));
      pairs.push_back({w, -lambda(i).real() / w});
    }
  }
  std::sort(pairs.begin(), pairs.end());
  ModalEstimate e;
  for (const auto& [w, zeta] : pairs) {
    e.frequencies_rad_s.push_back(w);
    e.damping_ratios.push_back(zeta);
  }
  // Rigid mode: q'' = H q + J q' + g tau with H v = 0 (right null vector v, left w). Below the
  // first flexible mode tau -> q ~ v w^T g / (w^T v s^2), so tau -> theta ~ 1 / (J_r s^2) with
  // J_r = w^T v / (v_1 w^T g). The rigid mode of the estimate is where H is nearly singular.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(g.stiffness_part,
                                              Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d s = svd.singularValues();
  if (s(2) < 1e-9 * s(0)) {
    const Eigen::Vector3d v = svd.matrixV().col(2), w = svd.matrixU().col(2);
    const double den = v(0) * w.dot(g.input_part);
    if (std::abs(den) > 0.0) e.rigid_inertia_kg_m2 = std::abs(w.dot(v) / den);
  }
  return e;
}

model::LinearModel LiveRls::discrete_model() const {
  model::LinearModel m = model().discrete(period_s_, output_rows_);
  m.input_names = {"torque_Nm"};
  m.output_names = {"tip", "hub", "gauge1", "gauge2", "gauge3"};
  return m;
}

Eigen::Matrix<double, 7, 3> LiveRls::model_parameters(const model::PhysicalParams& p) {
  const model::FlexibleLinkModel link(p, 1);
  const Eigen::Matrix3d minv = link.mass().inverse();
  GreyBoxModel g;
  g.stiffness_part = -minv * link.stiffness();
  g.damping_part = -minv * link.damping();
  g.input_part = minv.col(0);
  return g.parameters();
}

std::vector<std::string> LiveRls::column_names() {
  static const char* rows[3] = {"q1", "q2", "q3"};
  static const char* regs[7] = {"q2", "q3", "dq1", "dq2", "dq3", "tau", "sgn"};
  std::vector<std::string> names;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 7; ++j) {
      names.push_back(std::string("ctrl_rls_") + rows[i] + "_" + regs[j] + "_1");
    }
  }
  names.push_back("ctrl_rls_ptrace_1");
  names.push_back("ctrl_rls_omega1_rad_s");
  names.push_back("ctrl_rls_zeta1_1");
  names.push_back("ctrl_rls_omega2_rad_s");
  names.push_back("ctrl_rls_zeta2_1");
  return names;
}

void LiveRls::fill_columns(double* out) const {
  const Eigen::Matrix<double, 7, 3>& th =
      options_.method == LiveRlsMethod::kZohArx ? zoh_parameters_ : rls_.parameters();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 7; ++j) *out++ = th(j, i);
  }
  *out++ = covariance_trace();
  for (double m : last_modes_) *out++ = m;
}

std::string describe_modes(const ModalEstimate& modes) {
  if (modes.frequencies_rad_s.empty()) return "no complex pole pair yet";
  std::string out;
  char buf[80];
  for (std::size_t i = 0; i < modes.frequencies_rad_s.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%s%.3g Hz (zeta %.3g)", i ? ", " : "",
                  modes.frequencies_rad_s[i] / (2.0 * M_PI), modes.damping_ratios[i]);
    out += buf;
  }
  return out;
}

}  // namespace flexid::ident
