#pragma once
// Modal parameters from frequency-domain data (MATLAB's modalfit / modalsd, PolyMAX): a
// common-denominator rational fit (least-squares complex frequency, LSCF) at every model order
// up to a maximum, the stabilization diagram over those orders, the physical modes read off the
// poles that stay put as the order grows, and each mode's residue at every output (the mode
// shape at the sensors). docs/identification.md, "Modal parameters".
//
// The fit is in discrete time, in powers of Omega_k = exp(-j w_k Ts): for sampled data the
// model is then exact (a ZOH-sampled plant is rational in z), and the basis, on the unit circle,
// stays far better conditioned than powers of j w, which at 1 kHz span 1 to 3e3 rad/s (still,
// on a band a tenth of the circle the normal equations' condition is ~1e8: noise-free data give
// poles to ~1e-7, not 1e-15). Two kinds of data:
//   - an FRF (ident/frf.hpp): A(Omega) H_o - B_o(Omega) ~ 0, weighted by 1 / sigma;
//   - the DFT of a whole record (record_spectra): A(Omega) Y_o - B_o(Omega) U - I_o(Omega) ~ 0,
//     where I_o, of degree n - 1, is the transient of a finite record (Pintelon and Schoukens,
//     System Identification: A Frequency Domain Approach, ch. 6): with it the full record's
//     resolution is used without a window and without leakage, so a 20 s log resolves a mode
//     whose half-power band is a tenth of a hertz.
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "flexid/ident/frf.hpp"

namespace flexid::ident {

/// Complex spectra at a set of frequencies: one input, one column per output.
struct FrequencyData {
  double sample_period_s = 0.0;  ///< The sampling the Omega basis refers to (> 0).
  Eigen::VectorXd frequency_hz;  ///< Ascending, in (0, Nyquist).
  /// Input spectrum per frequency; all ones for an FRF.
  Eigen::VectorXcd input;
  /// One column per output: Y (a record) or H (an FRF).
  Eigen::MatrixXcd output;
  /// Same shape as output: weight of each equation (1 / sigma; 0 leaves a line out).
  Eigen::MatrixXd weight;
  /// Record data: fit the transient polynomial I_o too (else the data are an FRF).
  bool transient = false;
  std::vector<std::string> output_names;  ///< Optional, for reports.
};

/// The FRF as modal data: the lines in [min_hz, max_hz] (max_hz 0: up to Nyquist, which is
/// left out), weights 1 / std_dev (lines where std_dev is 0 or not finite are weighted by the
/// largest finite weight; lines with coherence below min_coherence get 0).
FrequencyData frequency_data(const FrfEstimate& frf, double sample_period_s,
                             double min_coherence = 0.0, double min_hz = 0.0, double max_hz = 0.0);

/// The DFT of the whole record of u and y (means removed), at the bins between min_hz and
/// max_hz (0: up to 0.45 / ts), each output weighted by 1 / its rms over those bins (so each
/// output counts alike). Throws std::invalid_argument naming the parameter (sizes, a band with
/// fewer than 8 bins, non-finite samples).
FrequencyData record_spectra(const Eigen::Ref<const Eigen::VectorXd>& u,
                             const Eigen::Ref<const Eigen::MatrixXd>& y, double ts,
                             double min_hz = 0.0, double max_hz = 0.0);

/// One LSCF fit of order n: the common denominator and its poles.
struct LscfFit {
  int order = 0;
  /// Monic denominator A(z) = z^n + a_1 z^(n-1) + ... + a_n (descending powers of z).
  Eigen::VectorXd denominator;
  /// Per output, the numerator B_o(z) of the same degree (descending powers of z).
  Eigen::MatrixXd numerators;  ///< (n + 1) x outputs
  /// Record data: per output, the transient I_o (ascending powers of Omega), n x outputs.
  Eigen::MatrixXd transients;
  Eigen::VectorXcd poles_z;  ///< Roots of A.
  Eigen::VectorXcd poles_s;  ///< log(z) / Ts, rad/s.
  /// Weighted equation error a' M a (plain LSCF), or with Sanathanan-Koerner the output
  /// error sum w^2 |Y - (B U + I) / A|^2.
  double cost = 0.0;
};

/// With sk_iterations > 0, Sanathanan-Koerner reweighting (each solve weighted by 1 / |A| of the
/// previous one) turns the equation error into the output error, which noise at the
/// resonances does not bias; the iterate of lowest output-error cost is returned. Throws
/// std::invalid_argument when the order is < 1 or the data hold fewer equations than unknowns
/// (or are malformed: sizes, non-finite values).
LscfFit fit_lscf(const FrequencyData& data, int order, int sk_iterations = 0);

/// A pole of the stabilization diagram.
struct StabilizationPole {
  int order = 0;
  double frequency_hz = 0.0;   ///< Natural frequency |s| / 2 pi.
  double damping_ratio = 0.0;  ///< -Re(s) / |s|.
  /// Against the nearest pole of the previous order: frequency within frequency_tolerance,
  /// and also damping within damping_tolerance (MATLAB modalsd's "f" and "s" marks).
  bool stable_frequency = false;
  bool stable = false;
};

struct ModalOptions {
  int max_order = 40;  ///< Orders 2, 4, .., max_order are fitted.
  int min_order = 2;
  /// Sanathanan-Koerner reweightings at each order (fit_lscf); 0: plain LSCF, whose damping
  /// scatters by 10-20 % order to order on noisy data.
  int sk_iterations = 5;
  /// Modes to return (the most persistent ones); 0: every mode stable in at least
  /// min_stable_fraction of the orders above its first appearance.
  int modes = 0;
  double frequency_tolerance = 0.01;  ///< Relative change order to order (1 %).
  double damping_tolerance = 0.05;    ///< Relative change order to order (5 %).
  double min_stable_fraction = 0.3;
  /// Poles are physical modes only with damping in (0, max_damping_ratio) and inside the
  /// data's band.
  double max_damping_ratio = 0.3;
};

struct Mode {
  double frequency_hz = 0.0;   ///< Natural frequency (median over the stable orders).
  double damping_ratio = 0.0;  ///< Median over the stable orders.
  /// Spread over the stable orders (median absolute deviation x 1.4826: a robust sigma).
  double frequency_spread_hz = 0.0, damping_spread = 0.0;
  int stable_orders = 0;  ///< Orders at which the pole was stable in frequency and damping.
  int first_order = 0;    ///< The lowest order the pole appeared stable at.
  /// Residue of each output at the pole (continuous-time convention: near the mode,
  /// G_o(j w) ~ R_o / (j w - lambda) + conj), from the fit at `order_used`.
  Eigen::VectorXcd residues;
  /// The residues rotated to the largest one and scaled to it, real parts: the mode shape at
  /// the sensors (+1 at the largest; signs give the relative phase, 0 or 180 degrees for a
  /// proportionally damped structure); complexity = norm of the imaginary parts left / norm.
  Eigen::VectorXd shape;
  double complexity = 0.0;
  int order_used = 0;
};

struct ModalFit {
  std::vector<Mode> modes;  ///< Ascending in frequency.
  /// Every in-band, positive-frequency pole of every order (the diagram), by order.
  std::vector<StabilizationPole> diagram;
  std::vector<int> orders;
  std::vector<std::string> output_names;
  std::vector<std::string> warnings;
};

/// LSCF at every order, the stabilization diagram and the modes. Throws std::invalid_argument
/// naming the option (orders, tolerances) or for malformed data.
ModalFit fit_modes(const FrequencyData& data, const ModalOptions& options = {});

}  // namespace flexid::ident
