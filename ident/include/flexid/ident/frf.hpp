#pragma once
// Nonparametric frequency response (MATLAB's tfestimate/mscohere, etfe with averaging): Welch's
// averaged periodograms of windowed, overlapping segments (H1 = S_uy / S_uu, H2 = S_yy / S_yu),
// the coherence, and the estimate's standard deviation from the number of averages; periodic
// excitation (a multisine) averaged over whole periods with no window and no leakage; and for
// closed-loop data the reference as instrument (S_ry / S_ru), which the feedback of the output
// noise into the input does not bias (docs/identification.md, "Frequency response").
// FFTs by FFTW (libfftw3), wrapped once (model/fft.hpp).
#include <Eigen/Dense>
#include <string>
#include <vector>

namespace flexid::ident {

enum class FrfEstimator {
  kH1,  ///< S_uy / S_uu: unbiased by output noise (the usual choice).
  kH2,  ///< S_yy / S_yu: unbiased by input noise; biased by output noise.
};

enum class FrfMethod {
  kWelch,  ///< Averaged periodograms of windowed segments (MATLAB's tfestimate).
  /// The local polynomial method (Pintelon, Schoukens et al., 2010): the whole record's DFT,
  /// and at each bin G and the transient (leakage) term as polynomials of the bin offset over
  /// a few neighbouring bins, fitted by least squares; the residual gives the noise and the
  /// FRF's standard deviation. No window: the full resolution of the record, and leakage is
  /// estimated rather than smeared, so a resonance narrower than a Welch bin is resolved.
  kLocalPolynomial,
  /// The local rational method (McKelvey and Guerin, 2012): as kLocalPolynomial, with G a ratio
  /// of local polynomials (denominator 1 at the bin), which follows a resonance only a few lines
  /// wide where a local polynomial flattens its peak (a 2 % mode at 7 Hz on a 20 s record: 1.4
  /// dB low by the local polynomial). The choice for lightly damped structures.
  kLocalRational,
};

struct FrfOptions {
  FrfMethod method = FrfMethod::kWelch;
  /// kLocalPolynomial, kLocalRational: degree of the local polynomials (of G, or of its
  /// numerator and denominator, and of the transient), and the bins on each side (0: the
  /// fewest that leave 3 degrees of freedom for the noise: degree + 2, rational 3 degree / 2 + 2).
  int lpm_degree = 2;
  int lpm_half_width = 0;
  /// Samples per segment; 0: MATLAB's default, eight segments with 50 % overlap
  /// (floor(2 N / 9)), rounded down to a product of 2, 3, 5 and 7 (FFTW's fast sizes).
  /// Periodic mode: ignored (a segment is a period).
  int segment_length = 0;
  double overlap = 0.5;         ///< Fraction of a segment shared with the next, in [0, 1).
  std::string window = "hann";  ///< hann | hamming | rectangular (periodic Hann/Hamming).
  FrfEstimator estimator = FrfEstimator::kH1;
  bool detrend = true;  ///< Remove each segment's mean (the 0 Hz bin is then left out).
  /// > 0: the input repeats every period_samples samples (a multisine): the first whole
  /// periods are averaged in the frequency domain with a rectangular window (no leakage), G is
  /// given on the excited lines only, with its standard deviation from the spread between
  /// periods, and the output at the lines the input does not excite measures noise plus
  /// nonlinear distortion.
  int period_samples = 0;
  /// Periodic mode: periods to skip at the start (the transient).
  int skip_periods = 1;
};

struct FrfEstimate {
  Eigen::VectorXd frequency_hz;  ///< Bins (periodic: the excited lines), ascending.
  /// One column per output: G at each bin.
  Eigen::MatrixXcd response;
  /// Magnitude-squared coherence in [0, 1] per bin and output (of input and output; with a
  /// reference, of reference and output). Periodic mode: 1 - noise / total power per line.
  Eigen::MatrixXd coherence;
  /// Standard deviation of |G| per bin and output: Welch, sqrt((1 - g2) / (2 n g2)) |G| for n
  /// averages (Bendat and Piersol); with a reference the same for S_ry and S_ru added in
  /// quadrature; periodic, the standard error of the mean over periods divided by |U|.
  Eigen::MatrixXd std_dev;
  int averages = 0;        ///< Segments (Welch) or periods (periodic) averaged.
  int segment_length = 0;  ///< Samples per segment or period.
  double overlap = 0.0;
  std::string window;
  /// "H1 (S_uy/S_uu)", "H2 (S_yy/S_yu)", "reference as instrument (S_ry/S_ru)",
  /// "periodic (Y/U averaged over P periods)", "local polynomial (degree 2, 9 bins)",
  /// "local rational (degree 2, 11 bins)", each local one possibly followed by ", reference as
  /// instrument (G_ry/G_ru)".
  std::string method;
  /// Periodic mode, per output, in output units (the amplitude of a sinusoid at a line): RMS
  /// amplitude at the lines the input does not excite, odd and even multiples of the
  /// fundamental separately (odd/even nonlinear distortion plus noise and what is left of the
  /// transient), and the noise level (the standard error of the mean) at the excited lines.
  Eigen::VectorXd unexcited_odd_rms, unexcited_even_rms, noise_rms;
  std::vector<std::string> warnings;
};

/// The FRF u -> each column of y at sample period ts [s]. With `reference` (the joint reference
/// of a PD-closed loop, any signal that drives the loop and is independent of the noise) the
/// plant u -> y is estimated as S_ry / S_ru. Throws std::invalid_argument naming the parameter
/// (sizes, non-finite samples, a segment longer than the data or shorter than 8, overlap outside
/// [0, 1), an unknown window, a period that does not fit twice after the skipped ones).
FrfEstimate estimate_frf(const Eigen::Ref<const Eigen::VectorXd>& u,
                         const Eigen::Ref<const Eigen::MatrixXd>& y, double ts,
                         const FrfOptions& options = {},
                         const Eigen::VectorXd* reference = nullptr);

/// A resonance read off an FRF magnitude (peak picking; the half-power bandwidth).
struct FrfPeak {
  double frequency_hz = 0;
  double magnitude = 0;      ///< |G| at the peak.
  double damping_ratio = 0;  ///< (f2 - f1) / (2 f_n) between the -3 dB points; NaN if unbounded.
  double coherence = 0;      ///< At the peak.
  /// Whether the half-power band spans at least 5 bins; else damping_ratio is an upper bound
  /// set by the resolution and the window (longer segments resolve it).
  bool damping_resolved = false;
};

/// Local maxima of |G| (column `output`) that stand at least `prominence_db` above the lowest
/// point between them and every higher peak, with coherence >= min_coherence, ascending in
/// frequency; at most max_peaks (the most prominent).
std::vector<FrfPeak> pick_frf_peaks(const FrfEstimate& frf, int output, double prominence_db = 6.0,
                                    double min_coherence = 0.5, int max_peaks = 8);

}  // namespace flexid::ident
