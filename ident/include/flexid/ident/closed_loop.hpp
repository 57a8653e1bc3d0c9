#pragma once
// Closed-loop identification of an arm under the joint PD loop (model/joint_loop.hpp): the rig's
// logs are recorded with tau = kp (r - theta) - kv v computed from the measured angle, so the
// torque carries the measurement noise and open-loop estimators of torque -> outputs are biased
// (docs/identification.md, "Closed-loop identification"). Two consistent routes to the open-loop
// plant, and a check that they agree:
//
//  - indirect: identify the closed loop r -> outputs (n4sid; the reference is independent of the
//    noise, so this is an open-loop problem), then undo the known controller exactly by algebra
//    on the state space (recover_plant) and remove the states the inversion leaves
//    uncontrollable or unobservable (minimal_realization);
//  - direct: identify torque -> output from the logged torque by prediction error with a noise
//    model (ARMAX; consistent in closed loop when the noise model can represent the noise), or by
//    n4sid (biased in closed loop, offered for comparison);
//  - compare_closed_loop_methods / identify_closed_loop: modal frequencies and damping of both,
//    per-mode disagreement, a verdict against a tolerance, and whether the reference excites the
//    band of the modes at all.
//
// The discrete joint loop at sample period Ts, a = exp(-2 pi f Ts) its velocity-filter pole and
// c = (1 - a) / Ts, with the reference-rate feedforward zero as the logged experiments and the
// rig's joint-PD controller run it:
//   v_k   = a v_{k-1} + c (theta_k - theta_{k-1})
//   tau_k = kp (r_k - theta_k) - kv v_k
// With the one state w_k = a v_{k-1} - c theta_{k-1} (v_k = w_k + c theta_k):
//   w_{k+1} = a w_k - (1 - a) c theta_k
//   tau_k   = kp r_k - (kv w_k + (kp + kv c) theta_k)
// i.e. tau = kp r - K(z) theta with K(z) = kp + kv c (z - 1) / (z - a): (Ak, Bk, Ck, Dk) =
// (a, -(1 - a) c, kv, kp + kv c). The reset of the loop (v_0 = 0, theta_{-1} = theta_0) is
// w_0 = -c theta_0, an initial state like any other.
//
// Closing it around a plant x+ = A x + B tau, y = C x + D tau whose joint-angle row has no
// feedthrough (theta = c_theta x: the angle does not move within the sample a torque is applied)
// gives the closed loop r -> y on [x; w] (close_joint_loop):
//   x+ = (A - B Dk c_theta) x - B Ck w + B kp r,   w+ = Bk c_theta x + Ak w,
//   y  = (C - D Dk c_theta) x - D Ck w + D kp r.
// Undoing it (recover_plant): a closed loop X+ = Ac X + Bc r, y = Cc X + Dc r with theta = c_th X
// (no feedthrough from r) was driven by r = (tau + K theta) / kp, so with the controller state w
// driven by the model's own theta:
//   X+ = (Ac + Bc Dk c_th / kp) X + (Bc Ck / kp) w + (Bc / kp) tau
//   w+ = Bk c_th X + Ak w
//   y  = (Cc + Dc Dk c_th / kp) X + (Dc Ck / kp) w + (Dc / kp) tau.
// This is exactly the plant whose loop is the model (G = T (kp - K T_theta)^-1), in n_cl + 1
// states. When the closed loop is the loop of an n-state plant (n_cl = n + 1), the difference
// between the copy w and the loop's own controller state evolves as e+ = a e whatever tau does
// (uncontrollable), and the loop's controller state no longer reaches y (unobservable): two
// states at z = a that the minimal realization removes, leaving the n plant states exactly.
#include <Eigen/Dense>
#include <complex>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/pem.hpp"
#include "flexid/ident/subspace.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/linear_model.hpp"

namespace flexid::ident {

/// The joint loop's feedback path K(z), theta -> kp theta + kv v (one state, above): what the
/// loop subtracts from kp r. Throws std::invalid_argument as model::JointPdLoop does.
model::LinearModel joint_loop_feedback(const model::JointPdGains& gains, double sample_period_s);

/// The closed loop r -> outputs of a discrete plant torque -> outputs under the joint loop at
/// the plant's sample period; output `joint_output` is the angle the loop measures. The plant's
/// states come first, then the controller's. Throws std::invalid_argument for a continuous or
/// multi-input plant, joint_output out of range, or a feedthrough from torque to the angle.
model::LinearModel close_joint_loop(const model::LinearModel& plant, int joint_output,
                                    const model::JointPdGains& gains);

/// A realization with its uncontrollable and unobservable states removed (Kalman
/// decomposition by orthogonal staircase reductions, Varga's algorithm).
struct MinimalRealization {
  model::LinearModel model;
  int uncontrollable_removed = 0;
  int unobservable_removed = 0;
  /// The rank decisions: a singular value of a staircase step counts when it exceeds
  /// tolerance x the scale (the norm of [A B] resp. [A; C] of the diagonally balanced model).
  double tolerance = 0.0;
  /// Smallest accepted and largest neglected singular value relative to the scale (0 when none
  /// was neglected): how clear the decisions were (1e-15 against 1e-3 is an exact
  /// cancellation; 1e-10 against 1e-9 is not).
  double smallest_kept_relative = 0.0;
  double largest_dropped_relative = 0.0;
};

/// Throws std::invalid_argument unless 0 < relative_tolerance < 1.
MinimalRealization minimal_realization(const model::LinearModel& m,
                                       double relative_tolerance = 1e-9);

struct PlantRecoveryOptions {
  /// The minimal realization's relative rank tolerance (exact cancellations: the algebra of an
  /// exactly known loop leaves singular values at the rounding level, 1e-15).
  double minimal_tolerance = 1e-9;
  /// After the exact reduction: states of the recovered plant whose Hankel singular value,
  /// relative to the largest, is below this are removed by balanced truncation (the two states
  /// at the controller pole that an identified, inexact closed loop cancels only nearly). The
  /// Gramians are those of A / rho, rho = 1.001 max(1, max|z|), so the rigid mode's integrator
  /// (z = 1) has a finite, large one and is always kept. 0: no truncation.
  double hankel_tolerance = 1e-4;
};

struct PlantRecovery {
  model::LinearModel plant;  ///< torque -> outputs, discrete at the closed loop's sample period.
  int closed_loop_states = 0;
  int augmented_states = 0;  ///< closed_loop_states + the controller's state.
  MinimalRealization minimal;
  /// Hankel singular values of the minimal realization (largest first, relative to the
  /// largest) and how many balanced truncation removed.
  Eigen::VectorXd hankel_singular_values_relative;
  int truncated = 0;
  std::vector<std::string> notes;
};

/// The open-loop plant torque -> outputs of a closed-loop model r -> outputs under the joint
/// loop (the algebra above). Throws std::invalid_argument for a continuous or multi-input
/// model, joint_output out of range, a feedthrough from r to the angle, or kp <= 0 (the loop
/// then passes nothing of r).
PlantRecovery recover_plant(const model::LinearModel& closed_loop, int joint_output,
                            const model::JointPdGains& gains,
                            const PlantRecoveryOptions& options = {});

/// The same at the frequency-response level: G_y = T_y / (kp - K(e^{jw}) T_theta) per bin
/// (rows) and output (columns) from the closed-loop responses T (r -> each output), K at
/// sample period ts. Throws std::invalid_argument for sizes that disagree or joint_output out
/// of range.
Eigen::MatrixXcd plant_frf_from_closed_loop(const Eigen::Ref<const Eigen::VectorXd>& frequency_hz,
                                            const Eigen::Ref<const Eigen::MatrixXcd>& closed_loop,
                                            int joint_output, const model::JointPdGains& gains,
                                            double ts);

/// A lightly damped (flexible) mode of a discrete model: its pole pair mapped to continuous time
/// by the ZOH inverse, s = ln(z) / Ts (the eigenvalues of d2c's matrix logarithm).
struct ModalMode {
  double frequency_hz = 0.0;   ///< Natural frequency |s| / 2 pi.
  double damping_ratio = 0.0;  ///< -Re(s) / |s|.
  std::complex<double> pole_z, pole_s;
};

/// The poles of a discrete model sorted into what a flexible arm has.
struct ModalSummary {
  /// Complex pairs (upper half plane) with damping below max_damping at or above
  /// rigid_below_hz, ascending in frequency.
  std::vector<ModalMode> flexible;
  /// Poles (s) slower than rigid_below_hz, real or complex: the rigid body's integrator and the
  /// joint friction's pole (0 and -0.18 rad/s on the ist-rig). A closed loop around them pins
  /// them down only in absolute terms: identified from the joint loop they come out within a
  /// fraction of a hertz of s = 0, as two real poles or as a slow pair, which is the same rigid
  /// body for every purpose here; so they are listed, not compared.
  std::vector<std::complex<double>> rigid_poles_s;
  /// Every other pole (s): fast real poles, heavily damped pairs, poles on the negative real
  /// z axis (mapped to the Nyquist frequency), z = 0 (s = -inf).
  std::vector<std::complex<double>> other_poles_s;
};
/// Throws std::invalid_argument for a continuous model, max_damping outside (0, 1) or
/// rigid_below_hz < 0.
ModalSummary modal_summary(const model::LinearModel& discrete, double max_damping = 0.5,
                           double rigid_below_hz = 1.0);

enum class DirectMethod {
  kArmax,  ///< ARMAX(n, n, n, 1) by prediction error: consistent in closed loop.
  kN4sid,  ///< PO-MOESP on the torque: biased in closed loop, for comparison.
};

struct ClosedLoopOptions {
  /// n4sid of the closed loop r -> outputs: its order and horizon (0: chosen, as N4sidOptions).
  /// Order 0: n4sid's largest singular-value gap, raised one at a time (up to max_order, at the
  /// same horizon) until the inversion cancels two states (removed by the minimal realization or
  /// balanced truncation: the controller's copy and the loop's own state, above). The algebra is
  /// exact only when the loop model holds the loop's controller state, and on closed-loop data
  /// the largest gap often falls
  /// before the loop's fast, weakly excited states (ist-rig, joint angle and tip: 97 -> 7.0 is
  /// the largest gap, at order 5; the loop has 7 states, and at 7 two states cancel).
  int closed_loop_order = 0;
  int max_order = 10;
  int horizon = 0;
  PlantRecoveryOptions recovery{};
  DirectMethod direct = DirectMethod::kArmax;
  /// ARMAX: na = nb = nc = this, nk = 1; n4sid: the order. 0: the indirect plant's order.
  int direct_order = 0;
  /// Output (column of the outputs) the ARMAX fit uses; -1: the joint angle. A tip sees the
  /// flexible modes best (on the nonlinear ist-rig simulator, with friction and the encoder's
  /// counts, the first mode from the angle came out 3 % low, from the tip within 0.01 %); a
  /// gauge does not see the rigid mode (torque -> curvature has zeros at s = 0), so give it
  /// direct_order = the plant's order - 2. n4sid uses all outputs.
  int direct_output = -1;
  int max_iterations = kDefaultMaxIterations;  ///< ARMAX.
  /// The verdict: every excited flexible mode (below) of each method has a partner in the other
  /// within this relative frequency difference (%).
  double agreement_percent = 2.0;
  /// Modes are flexible below this damping ratio and at or above rigid_below_hz; slower poles
  /// are the rigid mode (modal_summary).
  double max_mode_damping = 0.5;
  double rigid_below_hz = 1.0;
  /// Remove the mean of the reference and of each output first (constant offsets: the
  /// encoder's truncation to a whole count reads half a count low on average, gauges have
  /// offsets, the rig's reference starts at the initial angle), as n4sid expects. Not the
  /// torque's: through the rigid mode's integrator a constant torque is a ramp.
  bool remove_means = true;
  /// Only modes below this frequency are compared (0: all; the modes the sample rate can hold).
  double max_mode_hz = 0.0;
  /// Excitation check: a mode is excited when the coherence of the reference with some output,
  /// averaged over the band f_n (1 +- band_fraction) (at least 3 bins either side), is at least
  /// min_coherence.
  double min_coherence = 0.5;
  double band_fraction = 0.1;
  /// A band of interest known beforehand (band_low_hz < band_high_hz, e.g. the modes of a model
  /// or of an earlier identification): the coherence averaged over it must be at least
  /// min_coherence as well. Without it (0, 0) only the bands of the modes found are checked, and
  /// a log whose estimates have no mode at all gets a warning of its own.
  double band_low_hz = 0.0, band_high_hz = 0.0;
  /// Welch segment for the coherence (0: estimate_frf's default, eight segments).
  int coherence_segment = 0;
  /// The logged torque is compared with the recorded loop run on the logged angle and
  /// reference: above this RMS difference (% of the torque's RMS) the gains do not describe the
  /// log and the indirect method's algebra is wrong (a warning).
  double controller_mismatch_percent = 1.0;
  std::function<bool()> stop_requested{};  ///< Polled by the ARMAX iterations.
};

/// One flexible mode of one method, with its partner in the other.
struct ModeComparison {
  /// NaN on the side that has no partner.
  double indirect_hz = 0.0, direct_hz = 0.0;
  double indirect_damping = 0.0, direct_damping = 0.0;
  /// 100 |f_direct - f_indirect| / f_indirect, and the same for the damping ratio (NaN without a
  /// partner).
  double frequency_disagreement_percent = 0.0;
  double damping_disagreement_percent = 0.0;
  bool matched = false;
  /// Largest band-averaged coherence of the reference with an output around the mode.
  double coherence = 0.0;
  /// coherence >= min_coherence: the data support the mode, and the verdict judges it; a mode
  /// the reference does not excite (one method's fit of the noise beyond the band, say) is
  /// listed with a warning, not judged.
  bool excited = false;
};

/// What identify_closed_loop found (a disagreement is data, as in Ceres' Solver::Summary).
struct ClosedLoopComparison {
  N4sidFit closed_loop;  ///< r -> outputs.
  /// How its order was chosen: "given", "gap" (n4sid's, whose inversion cancelled) or
  /// "cancellation" (raised from the gap until it did).
  std::string closed_loop_order_choice;
  PlantRecovery indirect;     ///< torque -> outputs.
  model::LinearModel direct;  ///< torque -> direct output(s), discrete.
  std::string direct_method;  ///< "ARMAX(6,6,6,1) on output 1" / "n4sid (PO-MOESP), 6 states".
  FitReport direct_report;
  std::optional<PolynomialFit> direct_armax;  ///< DirectMethod::kArmax.
  ModalSummary indirect_modes, direct_modes;
  /// Ascending in frequency; the indirect mode's (or the unmatched direct mode's).
  std::vector<ModeComparison> modes;
  double worst_frequency_disagreement_percent = 0.0;  ///< Over the judged, matched modes.
  double agreement_percent = 2.0;
  int judged_modes = 0;  ///< The excited ones.
  /// At least one mode judged, and every judged mode matched within agreement_percent.
  bool agree = false;
  /// The reference excites the band of interest: every mode both methods found is excited (and
  /// there is at least one), and so is the given band. False is what the warning "does not
  /// excite" says.
  bool excited = false;
  /// The coherence averaged over the given band (the best output); NaN without one.
  double band_coherence = std::numeric_limits<double>::quiet_NaN();
  /// RMS of logged torque minus the recorded loop's torque on the logged data (% of the
  /// torque's RMS), skipping the filter's start-up; NaN when not computed.
  double controller_mismatch_percent = 0.0;
  std::vector<std::string> warnings;
  /// "agree: worst 0.05 % in frequency over 2 excited mode(s) (tolerance 2 %)" or
  /// "DISAGREE: ...", with the modes found by one method only and those not judged.
  std::string verdict() const;
};

/// Indirect and direct estimates of the plant from one closed-loop log and their comparison.
/// reference: joint_ref_rad; torque: the applied torque (torque_Nm); outputs: N x p with the
/// joint angle at column joint_output; ts the sample period; gains the loop's. Throws
/// std::invalid_argument naming the parameter: sizes that disagree, non-finite samples, a
/// constant reference, joint_output out of range, bad gains (kp <= 0), bad options.
ClosedLoopComparison identify_closed_loop(const Eigen::Ref<const Eigen::VectorXd>& reference,
                                          const Eigen::Ref<const Eigen::VectorXd>& torque,
                                          const Eigen::Ref<const Eigen::MatrixXd>& outputs,
                                          int joint_output, double ts,
                                          const model::JointPdGains& gains,
                                          const ClosedLoopOptions& options = {});

/// The indirect plant's model file (kind state_space, discrete, input torque_Nm, outputs as
/// given; method "closed-loop indirect (n4sid + joint-loop inversion)"), the closed loop's fit
/// as fit.percent, and under details the loop it was identified under, the states removed, both
/// methods' modes, the disagreement and the verdict. Provenance is the caller's to add.
datasets::ModelFile closed_loop_model_file(const ClosedLoopComparison& c,
                                           const model::JointPdGains& gains,
                                           const std::vector<std::string>& outputs,
                                           const std::string& torque_column = "torque_Nm");

}  // namespace flexid::ident
