#pragma once
// Excitation signals for experiments, simulated or on the rig, from one text spec:
//
//   KIND[:key=value,key=value,...]
//
// torque signals (N m):  step, pulse, square, sine, chirp, prbs, multisine, zero, csv:FILE
// joint-angle references (rad) under the PD joint loop of seed sec. 3.3.2 (eq. 3.22):
//   joint-KIND[:...,kp=600,kv=8]   e.g. joint-square:amplitude=0.02,period=64
//
// Every signal is 0 before `start` (s, default 0) and has `offset` added (default 0). Frequencies
// are in Hz, times in s. The full syntax with every parameter is in docs/log-format.md and
// `flexid simulate --help`; Excitation::spec() gives the spec with all defaults filled in.
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "flexid/model/joint_loop.hpp"

namespace flexid::datasets {

enum class ExcitationTarget {
  kTorque,          ///< value() is the torque command in N m.
  kJointReference,  ///< value() is the joint-angle reference in rad.
};

class Excitation {
 public:
  /// Throws std::invalid_argument naming the spec, the parameter and what was expected.
  static Excitation parse(std::string_view spec);

  /// Signal value at time t (held by the caller over each sample period).
  double value(double t_s) const;
  ExcitationTarget target() const { return target_; }
  /// "step", "prbs", ... (without the "joint-" prefix).
  const std::string& kind() const { return kind_; }
  /// Canonical spec with every parameter, defaults included (recorded in log metadata).
  const std::string& spec() const { return spec_; }
  /// PD gains for joint references (defaults when not given in the spec).
  /// Gains of the joint PD loop a joint-* signal runs under (model/joint_loop.hpp): the spec's kp
  /// and kv (defaults 600 and 8, the experimental gains of seed ch. 5); velocity_filter_hz is 0
  /// here, since the filter belongs to the experiment or the rig, not to the spec.
  const model::JointPdGains& joint_pd() const { return pd_; }
  /// Largest |value| over the signal (exact for all kinds; multisine: within 0.2 %).
  double peak() const { return peak_; }
  /// Multisine: peak / rms over a period (sqrt 2 for one sine; Schroeder phases ~1.4-1.8, the
  /// crest design lower); NaN for the other kinds.
  double crest_factor() const { return crest_factor_; }
  /// Multisine: the excited harmonics of f0, ascending (empty for the other kinds).
  const std::vector<double>& harmonics() const { return harmonics_; }
  /// Multisine: f0 [Hz], the period's inverse (0 for the other kinds).
  double fundamental_hz() const { return fundamental_hz_; }

  struct Signal;

 private:
  std::shared_ptr<const Signal> signal_;
  ExcitationTarget target_ = ExcitationTarget::kTorque;
  std::string kind_, spec_;
  model::JointPdGains pd_;
  double peak_ = 0.0;
  double crest_factor_ = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> harmonics_;
  double fundamental_hz_ = 0.0;
};

/// "80 lines from 0.5 to 40 Hz, crest factor 1.442" for a multisine, "" for the other kinds
/// (what simulate and rig excite say about the signal they run).
std::string describe_multisine(const Excitation& e);

/// Fills out[k] = e.value(k * ts) for k = 0..n-1.
std::vector<double> sample_excitation(const Excitation& e, double sample_period_s, long n);

/// Maximum-length pseudo-random binary sequence of a `bits`-bit Fibonacci LFSR (2 <= bits <=
/// 24), period 2^bits - 1, started from `state` (non-zero, masked to bits); entries 0/1.
std::vector<unsigned char> mls_sequence(int bits, unsigned state = 1);

}  // namespace flexid::datasets
