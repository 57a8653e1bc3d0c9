#include "flexid/model/reconstruction.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace flexid::model {

CoordinateReconstructor::CoordinateReconstructor(const FlexibleLinkModel& link,
                                                 const std::vector<GaugeCalibration>& gauges)
    : dofs_(link.dofs()) {
  const int ne = dofs_ - 1;
  const int ng = static_cast<int>(gauges.size());
  if (ng < ne) {
    throw std::invalid_argument("CoordinateReconstructor: " + std::to_string(ng) +
                                " gauges cannot determine the " + std::to_string(ne) +
                                " elastic coordinates of a " + std::to_string(link.elements()) +
                                "-element model (need at least " + std::to_string(ne) + ")");
  }
  Eigen::MatrixXd h(ng, ne);
  Eigen::VectorXd weight(ng);
  offsets_.resize(ng);
  bool all_noisy = true;
  for (int i = 0; i < ng; ++i) {
    h.row(i) = gauges[i].gain_per_inv_m * link.curvature_row(gauges[i].position_m).tail(ne);
    offsets_(i) = gauges[i].offset;
    all_noisy = all_noisy && gauges[i].noise_std > 0.0;
  }
  for (int i = 0; i < ng; ++i) {
    weight(i) = all_noisy ? 1.0 / (gauges[i].noise_std * gauges[i].noise_std) : 1.0;
  }
  const Eigen::MatrixXd normal = h.transpose() * weight.asDiagonal() * h;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(normal);
  const Eigen::VectorXd sv = svd.singularValues();
  if (!(sv(sv.size() - 1) > 1e-12 * sv(0))) {
    throw std::invalid_argument(
        "CoordinateReconstructor: the gauge positions do not determine "
        "the elastic coordinates (curvature rows rank deficient)");
  }
  const Eigen::MatrixXd inv = normal.ldlt().solve(Eigen::MatrixXd::Identity(ne, ne));
  estimator_ = inv * h.transpose() * weight.asDiagonal();
  covariance_ = all_noisy ? inv : Eigen::MatrixXd::Zero(ne, ne);
}

void CoordinateReconstructor::reconstruct(double encoder_angle_rad,
                                          const Eigen::Ref<const Eigen::VectorXd>& readings,
                                          Eigen::Ref<Eigen::VectorXd> q) const {
  if (readings.size() != offsets_.size() || q.size() != dofs_) {
    throw std::invalid_argument("CoordinateReconstructor::reconstruct: expected " +
                                std::to_string(offsets_.size()) + " readings and q of size " +
                                std::to_string(dofs_));
  }
  q(0) = encoder_angle_rad;
  q.tail(dofs_ - 1).noalias() = estimator_ * (readings - offsets_);
}

Eigen::RowVectorXd tip_reconstruction_weights(const FlexibleLinkModel& link,
                                              const std::vector<GaugeCalibration>& gauges) {
  const CoordinateReconstructor rec(link, gauges);
  const Eigen::RowVectorXd tip = link.output_row(OutputChannel::kTip);
  Eigen::RowVectorXd w(1 + gauges.size());
  w(0) = tip(0);
  w.tail(gauges.size()) = tip.tail(rec.dofs() - 1) * rec.estimator();
  return w;
}

Eigen::VectorXd CoordinateReconstructor::reconstruct(
    double encoder_angle_rad, const Eigen::Ref<const Eigen::VectorXd>& readings) const {
  Eigen::VectorXd q(dofs_);
  reconstruct(encoder_angle_rad, readings, q);
  return q;
}

namespace {
void check_sg(int m, int p) {
  if (m < 1 || p < 0 || p > 2 * m) {
    throw std::invalid_argument(
        "Savitzky-Golay: expected half_window >= 1 and 0 <= "
        "polynomial_order <= 2 half_window, got half_window " +
        std::to_string(m) + ", polynomial_order " + std::to_string(p));
  }
}
}  // namespace

Eigen::VectorXd savitzky_golay_weights(int m, int p, int derivative, int eval_index) {
  check_sg(m, p);
  const int window = 2 * m + 1;
  if (derivative < 0 || eval_index < 0 || eval_index >= window) {
    throw std::invalid_argument("savitzky_golay_weights: derivative >= 0 and eval_index in [0, " +
                                std::to_string(window - 1) + "] expected");
  }
  if (derivative > p) return Eigen::VectorXd::Zero(window);
  // Fit x(j) ~ sum_k a_k t^k with t = (j - m) / m (scaled for conditioning); the derivative of
  // order d at t_e in samples is sum_k a_k k!/(k-d)! t_e^(k-d) / m^d.
  Eigen::MatrixXd v(window, p + 1);
  for (int j = 0; j < window; ++j) {
    const double t = static_cast<double>(j - m) / m;
    double pw = 1.0;
    for (int k = 0; k <= p; ++k, pw *= t) v(j, k) = pw;
  }
  const Eigen::MatrixXd pinv =
      v.colPivHouseholderQr().solve(Eigen::MatrixXd::Identity(window, window));
  const double te = static_cast<double>(eval_index - m) / m;
  Eigen::RowVectorXd e = Eigen::RowVectorXd::Zero(p + 1);
  for (int k = derivative; k <= p; ++k) {
    double c = 1.0;
    for (int i = 0; i < derivative; ++i) c *= (k - i);
    e(k) = c * std::pow(te, k - derivative) / std::pow(static_cast<double>(m), derivative);
  }
  return (e * pinv).transpose();
}

Derivatives savitzky_golay(const Eigen::Ref<const Eigen::MatrixXd>& x, double ts,
                           const SavitzkyGolayOptions& o) {
  check_sg(o.half_window, o.polynomial_order);
  if (!(ts > 0.0 && std::isfinite(ts))) {
    throw std::invalid_argument("savitzky_golay: sample_period_s must be > 0");
  }
  const int m = o.half_window, window = 2 * m + 1;
  const Eigen::Index n = x.rows();
  if (n < window) {
    throw std::invalid_argument("savitzky_golay: " + std::to_string(n) +
                                " samples, need at least the window of " + std::to_string(window));
  }
  Derivatives d;
  d.value.resize(n, x.cols());
  d.first.resize(n, x.cols());
  d.second.resize(n, x.cols());
  std::vector<Eigen::VectorXd> w0(window), w1(window), w2(window);
  for (int e = 0; e < window; ++e) {
    w0[e] = savitzky_golay_weights(m, o.polynomial_order, 0, e);
    w1[e] = savitzky_golay_weights(m, o.polynomial_order, 1, e) / ts;
    w2[e] = savitzky_golay_weights(m, o.polynomial_order, 2, e) / (ts * ts);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Index start = i - m;
    int e = m;
    if (start < 0) {
      e = static_cast<int>(i);
      start = 0;
    } else if (start + window > n) {
      start = n - window;
      e = static_cast<int>(i - start);
    }
    const auto block = x.middleRows(start, window);
    d.value.row(i) = w0[e].transpose() * block;
    d.first.row(i) = w1[e].transpose() * block;
    d.second.row(i) = w2[e].transpose() * block;
  }
  return d;
}

CausalSavitzkyGolay::CausalSavitzkyGolay(int channels, double ts, const SavitzkyGolayOptions& o)
    : channels_(channels), window_(2 * o.half_window + 1), ts_(ts) {
  check_sg(o.half_window, o.polynomial_order);
  if (channels < 1 || !(ts > 0.0 && std::isfinite(ts))) {
    throw std::invalid_argument(
        "CausalSavitzkyGolay: expected channels >= 1 and sample_period_s > 0");
  }
  w0_ = savitzky_golay_weights(o.half_window, o.polynomial_order, 0, window_ - 1);
  w1_ = savitzky_golay_weights(o.half_window, o.polynomial_order, 1, window_ - 1) / ts;
  w2_ = savitzky_golay_weights(o.half_window, o.polynomial_order, 2, window_ - 1) / (ts * ts);
  buffer_ = Eigen::MatrixXd::Zero(channels, window_);
  value_ = first_ = second_ = Eigen::VectorXd::Zero(channels);
}

void CausalSavitzkyGolay::reset() {
  buffer_.setZero();
  head_ = count_ = 0;
  value_.setZero();
  first_.setZero();
  second_.setZero();
}

void CausalSavitzkyGolay::push(const Eigen::Ref<const Eigen::VectorXd>& x) {
  if (x.size() != channels_) {
    throw std::invalid_argument("CausalSavitzkyGolay::push: expected " + std::to_string(channels_) +
                                " channels, got " + std::to_string(x.size()));
  }
  buffer_.col(head_) = x;
  head_ = (head_ + 1) % window_;
  if (count_ < window_) ++count_;
  if (!ready()) return;
  value_.setZero();
  first_.setZero();
  second_.setZero();
  // Oldest sample sits at head_ after the increment.
  for (int j = 0; j < window_; ++j) {
    const int col = (head_ + j) % window_;
    value_ += w0_(j) * buffer_.col(col);
    first_ += w1_(j) * buffer_.col(col);
    second_ += w2_(j) * buffer_.col(col);
  }
}

ReconstructedTrajectory reconstruct_trajectory(const CoordinateReconstructor& rec,
                                               const Eigen::Ref<const Eigen::VectorXd>& angle,
                                               const Eigen::Ref<const Eigen::MatrixXd>& gauges,
                                               double ts, const SavitzkyGolayOptions& o) {
  if (angle.size() != gauges.rows()) {
    throw std::invalid_argument("reconstruct_trajectory: " + std::to_string(angle.size()) +
                                " encoder samples but " + std::to_string(gauges.rows()) +
                                " gauge samples");
  }
  Eigen::MatrixXd q(angle.size(), rec.dofs());
  Eigen::VectorXd qi(rec.dofs());
  for (Eigen::Index i = 0; i < angle.size(); ++i) {
    rec.reconstruct(angle(i), gauges.row(i).transpose(), qi);
    q.row(i) = qi.transpose();
  }
  Derivatives d = savitzky_golay(q, ts, o);
  return {std::move(d.value), std::move(d.first), std::move(d.second)};
}

}  // namespace flexid::model
