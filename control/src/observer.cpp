#include "flexid/control/observer.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "flexid/control/designs.hpp"
#include "flexid/control/riccati.hpp"
#include "internal.hpp"

// The steady-state Kalman observer: its design on a model's measured outputs, and what a
// controller runs each tick (correct, predict, reset at rest) with its record in controller files.
namespace flexid::control {

namespace detail {

// Observer at run time.
void ObserverRuntime::save(RecordWriter& out) const {
  out.begin("observer");
  out.matrix("Phi", d.phi);
  out.matrix("Gamma", d.gam);
  out.matrix("H", d.h);
  out.matrix("L", d.l);
  Eigen::MatrixXd ch(1, d.channels.size());
  for (size_t i = 0; i < d.channels.size(); ++i) ch(0, i) = d.channels[i];
  out.matrix("channels", ch);
  if (d.tip_weights.size() > 0) out.matrix("tip_weights", d.tip_weights);
  out.end();
}
void ObserverRuntime::load(const RecordReader& in) {
  const auto r = in.child("observer");
  d.phi = r->matrix("Phi");
  d.gam = r->matrix("Gamma");
  d.h = r->matrix("H");
  d.l = r->matrix("L");
  const Eigen::MatrixXd ch = r->matrix("channels");
  d.channels.clear();
  for (Eigen::Index i = 0; i < ch.size(); ++i) {
    const int c = static_cast<int>(ch(i));
    if (c < 0 || c > 4 || c != ch(i)) {
      throw std::invalid_argument(in.where("observer") + ": channels: expected 0..4, got " +
                                  std::to_string(ch(i)));
    }
    d.channels.push_back(c);
  }
  d.tip_weights = Eigen::RowVectorXd();
  if (r->has("tip_weights")) d.tip_weights = r->matrix("tip_weights").reshaped().transpose();
  const bool needs_weights = std::find(d.channels.begin(), d.channels.end(), 4) != d.channels.end();
  if (needs_weights && d.tip_weights.size() != 4) {
    throw std::invalid_argument(in.where("observer") +
                                ": the reconstructed tip (channel 4) needs tip_weights (4 values)");
  }
  if (d.phi.rows() != d.phi.cols() || d.gam.rows() != d.phi.rows() || d.h.cols() != d.phi.rows() ||
      d.l.rows() != d.phi.rows() || d.l.cols() != d.h.rows() ||
      static_cast<Eigen::Index>(d.channels.size()) != d.h.rows()) {
    throw std::invalid_argument(in.where("observer") + ": inconsistent observer sizes");
  }
  enabled = true;
}

void ObserverState::size(const ObserverDesign& d) {
  x_pred = Eigen::VectorXd::Zero(d.phi.rows());
  x = x_pred;
  meas = Eigen::VectorXd::Zero(d.h.rows());
  innov = meas;
}

namespace {
double channel_value(const ObserverDesign& d, const Measurement& m, int ch) {
  if (ch == 4) {
    return d.tip_weights(0) * m.joint_angle_rad + d.tip_weights(1) * m.gauge_curvature_per_m[0] +
           d.tip_weights(2) * m.gauge_curvature_per_m[1] +
           d.tip_weights(3) * m.gauge_curvature_per_m[2];
  }
  return ch == 0 ? m.joint_angle_rad : m.gauge_curvature_per_m[ch - 1];
}
}  // namespace

// x_{k|k} from the measurement (or the given state).
const Eigen::VectorXd& observer_correct(const ObserverDesign& d, ObserverState& s,
                                        const Measurement& m) {
  if (m.state && m.state_size == s.x.size()) {
    for (Eigen::Index i = 0; i < s.x.size(); ++i) s.x(i) = m.state[i];
    return s.x;
  }
  for (size_t i = 0; i < d.channels.size(); ++i) s.meas(i) = channel_value(d, m, d.channels[i]);
  s.innov.noalias() = s.meas - d.h * s.x_pred;
  s.x = s.x_pred;
  s.x.noalias() += d.l * s.innov;
  return s.x;
}
void observer_predict(const ObserverDesign& d, ObserverState& s, double u) {
  s.x_pred.noalias() = d.phi * s.x;
  s.x_pred += d.gam.col(0) * u;
}
// Initial state: least-squares fit of the measurement at rest.
void observer_reset(const ObserverDesign& d, ObserverState& s, const Measurement& m) {
  s.size(d);
  if (m.state && m.state_size == s.x.size()) {
    for (Eigen::Index i = 0; i < s.x.size(); ++i) s.x_pred(i) = m.state[i];
    return;
  }
  for (size_t i = 0; i < d.channels.size(); ++i) s.meas(i) = channel_value(d, m, d.channels[i]);
  s.x_pred = d.h.completeOrthogonalDecomposition().solve(s.meas);
}

}  // namespace detail

ObserverDesign design_observer(const model::LinearModel& m, double ts, const ObserverOptions& o) {
  if (!m.is_continuous()) throw std::invalid_argument("design_observer: needs a continuous model");
  ObserverDesign d;
  std::vector<int> rows;
  const char* names[4] = {"hub", "gauge1", "gauge2", "gauge3"};
  for (int c = 0; c < 4; ++c) {
    const int i = find_output(m, names[c]);
    if (i >= 0 && !(c == 0 && m.output_names.empty())) {
      rows.push_back(i);
      d.channels.push_back(c);
    }
  }
  const int tip = find_output(m, "tip");
  if (rows.empty() && tip >= 0 && o.tip_weights.size() == 4) {
    // Only a tip output: observe it as the rig reconstructs it from the encoder and gauges.
    rows.push_back(tip);
    d.channels.push_back(4);
    d.tip_weights = o.tip_weights;
  }
  if (rows.empty()) {
    throw std::domain_error(
        "design_observer: the model has no measured output ('hub', 'gauge1'..'gauge3') and no "
        "tip reconstruction was given; the state cannot be estimated from the rig's sensors");
  }
  const model::LinearModel dm = model::c2d(m, ts);
  d.phi = dm.a();
  d.gam = dm.b().col(0);
  const int n = m.states();
  d.h.resize(rows.size(), n);
  Eigen::MatrixXd v = Eigen::MatrixXd::Zero(rows.size(), rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    d.h.row(i) = dm.c().row(rows[i]);
    if (d.channels[i] == 4) {
      // Noise of the reconstruction: the encoder's and each gauge's through their weights.
      const Eigen::RowVectorXd& w = d.tip_weights;
      v(i, i) = w(0) * w(0) * o.encoder_noise_rad * o.encoder_noise_rad +
                w.tail(3).squaredNorm() * o.gauge_noise_per_m * o.gauge_noise_per_m;
    } else {
      const double s = d.channels[i] == 0 ? o.encoder_noise_rad : o.gauge_noise_per_m;
      v(i, i) = s * s;
    }
  }
  const Eigen::MatrixXd w = d.gam * d.gam.transpose() * (o.torque_noise_n_m * o.torque_noise_n_m) +
                            Eigen::MatrixXd::Identity(n, n) * (o.state_noise * o.state_noise);
  d.l = steady_state_kalman(d.phi, d.h, w, v).l;
  return d;
}

}  // namespace flexid::control
