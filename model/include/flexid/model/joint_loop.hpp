#pragma once
// The joint PD loop, one owner: tau = kp (theta_r - theta) + kv (theta_r' - v) (seed eq. 3.22,
// with the reference-rate feedforward of the joint-input controllers; theta_r' = 0 gives the
// seed's tau = kp (theta_r - theta) - kv v), where v estimates theta' from the encoder by a
// backward difference through a first-order low-pass:
//   v_k = a v_{k-1} + (1 - a) (theta_k - theta_{k-1}) / Ts,   a = exp(-2 pi f Ts)
// (the exact sampling of a low-pass of corner f; f = 0: a = 0, the plain difference), v_0 = 0.
// Logged experiments (datasets/experiment.hpp), refine's simulation of a joint-PD log, the
// joint-input inversion controller and the rig's joint-PD controller all run this loop.

#include <string>

namespace flexid::model {

/// Gains of the joint loop and its velocity filter.
struct JointPdGains {
  double kp_n_m_per_rad = 0.0;
  double kv_n_m_s_per_rad = 0.0;
  double velocity_filter_hz = 0.0;  ///< 0: unfiltered backward difference.
};

/// a = exp(-2 pi f Ts) (0 for f = 0). Throws std::invalid_argument unless f >= 0 and Ts > 0.
double velocity_filter_pole(double velocity_filter_hz, double sample_period_s);
/// The corner f whose pole is tau / (tau + Ts): the filter written v += Ts / (tau + Ts) (diff -
/// v), as controller files record it (rate_filter_s), is this loop's filter at that f. 0 s: 0 Hz.
double velocity_filter_hz_for_time_constant(double time_constant_s, double sample_period_s);
/// The inverse: tau = Ts a / (1 - a).
double velocity_filter_time_constant_s(double velocity_filter_hz, double sample_period_s);

/// What the loop remembers between samples.
struct JointPdState {
  double last_angle_rad = 0.0;
  double velocity_rad_s = 0.0;
};

/// The loop at one sample period (immutable; the state is the caller's, so one loop serves any
/// number of runs and a const controller keeps its state in its workspace).
class JointPdLoop {
 public:
  JointPdLoop() = default;
  /// Throws std::invalid_argument naming the gain and what was expected (kp, kv >= 0 and
  /// finite, f >= 0, Ts > 0).
  JointPdLoop(const JointPdGains& gains, double sample_period_s);

  const JointPdGains& gains() const { return gains_; }
  double sample_period_s() const { return ts_; }
  double filter_pole() const { return a_; }

  /// At the first sample: v = 0, the difference starts from this angle.
  void reset(JointPdState& s, double joint_angle_rad) const {
    s.last_angle_rad = joint_angle_rad;
    s.velocity_rad_s = 0.0;
  }
  /// One sample: updates v with the new encoder angle, returns the PD torque [N m] (unclamped).
  double update(JointPdState& s, double joint_angle_rad, double reference_rad,
                double reference_rate_rad_s = 0.0) const {
    s.velocity_rad_s =
        a_ * s.velocity_rad_s + (1.0 - a_) * (joint_angle_rad - s.last_angle_rad) / ts_;
    s.last_angle_rad = joint_angle_rad;
    return gains_.kp_n_m_per_rad * (reference_rad - joint_angle_rad) +
           gains_.kv_n_m_s_per_rad * (reference_rate_rad_s - s.velocity_rad_s);
  }

  /// "kp=600 N m/rad, kv=8 N m s/rad, velocity filter 200 Hz" (or "unfiltered velocity").
  std::string describe() const;

 private:
  JointPdGains gains_{};
  double ts_ = 1e-3;
  double a_ = 0.0;
};

}  // namespace flexid::model
