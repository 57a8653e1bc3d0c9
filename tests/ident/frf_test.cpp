// Frequency-response estimates against closed forms: a known discrete system's FRF recovered
// from its own simulated data within the estimate's own standard deviation, coherence against
// the signal-to-noise ratio, a multisine without leakage, the closed-loop bias that the
// reference as instrument removes, and a resonance's frequency and damping read off the FRF.
#include "flexid/ident/frf.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <random>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/linear_model.hpp"

namespace {

using Eigen::VectorXd;
using flexid::ident::estimate_frf;
using flexid::ident::FrfEstimator;
using flexid::ident::FrfOptions;
using flexid::ident::pick_frf_peaks;

constexpr double kPi = 3.14159265358979323846;
constexpr double kTs = 1e-3;

// A lightly damped mode: natural frequency wn [rad/s], damping zeta, discretized by pole
// matching, unit DC gain. y_t = -a1 y_{t-1} - a2 y_{t-2} + b1 u_{t-1} + b2 u_{t-2}.
struct Mode {
  double a1, a2, b1, b2;
  Mode(double wn, double zeta) {
    const double r = std::exp(-zeta * wn * kTs), wd = wn * std::sqrt(1 - zeta * zeta);
    a1 = -2 * r * std::cos(wd * kTs);
    a2 = r * r;
    const double dc = 1 + a1 + a2;
    b1 = b2 = dc / 2;
  }
  std::complex<double> at(double f_hz) const {
    const std::complex<double> z1 = std::polar(1.0, -2 * kPi * f_hz * kTs);
    return (b1 * z1 + b2 * z1 * z1) / (1.0 + a1 * z1 + a2 * z1 * z1);
  }
  VectorXd filter(const VectorXd& u) const {
    VectorXd y = VectorXd::Zero(u.size());
    for (Eigen::Index t = 2; t < u.size(); ++t) {
      y(t) = -a1 * y(t - 1) - a2 * y(t - 2) + b1 * u(t - 1) + b2 * u(t - 2);
    }
    return y;
  }
};

VectorXd white(Eigen::Index n, double sigma, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, sigma);
  VectorXd x(n);
  for (auto& v : x) v = g(rng);
  return x;
}

// Output noise only: H1 is unbiased, and its error is of the size of its standard deviation
// (about 68 % of bins within 1 sigma; here: 95 % within 3 sigma, no bias in the mean).
TEST(EstimateFrf, RecoversAKnownModeFromNoisyDataWithinItsOwnStandardDeviation) {
  const Mode mode(2 * kPi * 20.0, 0.05);
  const VectorXd u = white(1 << 17, 1.0, 1);
  const VectorXd y = mode.filter(u) + white(u.size(), 0.05, 2);
  // 8 s segments: 16 bins across the mode's 2 Hz half-power band, so the window's smoothing
  // (leakage bias) stays well below the noise.
  FrfOptions o;
  o.segment_length = 8192;
  const auto e = estimate_frf(u, y, kTs, o);
  EXPECT_EQ(e.method, "H1 (S_uy/S_uu)");
  EXPECT_EQ(e.averages, 1 + ((1 << 17) - 8192) / 4096);
  ASSERT_EQ(e.frequency_hz.size(), 4096);
  EXPECT_DOUBLE_EQ(e.frequency_hz(0), 1.0 / (8192 * kTs));
  int within = 0, bins = 0;
  double bias = 0.0;
  for (Eigen::Index i = 0; i < e.frequency_hz.size(); ++i) {
    const double f = e.frequency_hz(i);
    if (f > 60) break;  // where the mode stands well above the noise (coherence > 0.9)
    const std::complex<double> g = mode.at(f);
    const double err = std::abs(e.response(i, 0) - g);
    within += err <= 3 * e.std_dev(i, 0);
    bias += (std::abs(e.response(i, 0)) - std::abs(g)) / std::abs(g);
    ++bins;
  }
  EXPECT_GE(within, 0.95 * bins) << within << " of " << bins;
  EXPECT_LT(std::abs(bias / bins), 0.01);
  // Coherence: the signal's share of the output power, |G|^2 S_uu / (|G|^2 S_uu + S_nn), here
  // with short segments (255 averages) away from the resonance (where short segments leak).
  o.segment_length = 1024;
  const auto c = estimate_frf(u, y, kTs, o);
  for (const double f : {5.0, 50.0}) {
    const auto i = static_cast<Eigen::Index>(std::lround(f * 1024 * kTs)) - 1;
    const double sig = std::norm(mode.at(c.frequency_hz(i)));
    EXPECT_NEAR(c.coherence(i, 0), sig / (sig + 0.05 * 0.05), 0.03) << f;
  }
}

TEST(EstimateFrf, NoiseFreeDataGiveCoherenceNearOneAndH2IsH1OverTheCoherence) {
  const Mode mode(2 * kPi * 8.0, 0.1);
  const VectorXd u = white(1 << 18, 1.0, 3);
  Eigen::MatrixXd y(u.size(), 2);
  y.col(0) = mode.filter(u);
  y.col(1) = -2.0 * y.col(0);  // a second output: the same mode, gain -2
  // Without noise only leakage (the response to input before a segment) keeps the coherence
  // below 1: about a percent with 8 s segments of a mode whose time constant is 0.2 s. H2 is H1
  // divided by the coherence, exactly (S_yy / S_yu = S_uy S_yy / |S_uy|^2).
  FrfOptions o;
  o.segment_length = 8192;
  const auto h1 = estimate_frf(u, y, kTs, o);
  o.estimator = FrfEstimator::kH2;
  const auto h2 = estimate_frf(u, y, kTs, o);
  EXPECT_EQ(h2.method, "H2 (S_yy/S_yu)");
  for (Eigen::Index i = 3; i < 800; ++i) {
    EXPECT_GT(h1.coherence(i, 0), 0.97) << i;
    EXPECT_NEAR(std::abs(h2.response(i, 0) - h1.response(i, 0) / h1.coherence(i, 0)), 0.0,
                1e-9 * std::abs(h2.response(i, 0)));
    if (i < 200) {  // to 25 Hz: above, the response is small and the leakage relatively large
      const auto g = Mode(2 * kPi * 8.0, 0.1).at(h1.frequency_hz(i));
      EXPECT_LT(std::abs(h1.response(i, 0) - g), 0.03 * std::abs(g)) << i;
    }
    EXPECT_NEAR(std::abs(h1.response(i, 1) + 2.0 * h1.response(i, 0)), 0.0, 1e-9);
  }
  EXPECT_TRUE(h1.warnings.empty());
}

// Input measured with noise: H1 is biased low by S_nn / (S_uu + S_nn), H2 is not.
TEST(EstimateFrf, H2IsUnbiasedByInputNoiseWhereH1IsBiasedLow) {
  const Mode mode(2 * kPi * 10.0, 0.2);
  const VectorXd u = white(1 << 16, 1.0, 5);
  const VectorXd y = mode.filter(u);
  const VectorXd u_measured = u + white(u.size(), 0.5, 6);  // S_nn / S_uu = 0.25
  FrfOptions o;
  o.segment_length = 1024;
  const auto h1 = estimate_frf(u_measured, y, kTs, o);
  o.estimator = FrfEstimator::kH2;
  const auto h2 = estimate_frf(u_measured, y, kTs, o);
  double r1 = 0, r2 = 0;
  int n = 0;
  for (Eigen::Index i = 0; i < 50; ++i, ++n) {
    const double g = std::abs(mode.at(h1.frequency_hz(i)));
    r1 += std::abs(h1.response(i, 0)) / g;
    r2 += std::abs(h2.response(i, 0)) / g;
  }
  EXPECT_NEAR(r1 / n, 1.0 / 1.25, 0.02);
  EXPECT_NEAR(r2 / n, 1.0, 0.02);
}

// A multisine of whole periods: the FRF at its lines is exact (no leakage), the lines it does
// not excite show the output's nonlinear distortion, odd and even apart.
TEST(EstimateFrf, AMultisineGivesTheExactFrfAtItsLinesAndSeparatesEvenDistortion) {
  const Mode mode(2 * kPi * 15.0, 0.03);
  const int p = 1000, periods = 6;
  VectorXd u(p * periods);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> phase(0, 2 * kPi);
  std::vector<double> phases(60);
  for (auto& ph : phases) ph = phase(rng);
  for (int t = 0; t < u.size(); ++t) {
    double s = 0;
    for (int k = 1; k <= 119; k += 2) {  // odd lines 1 .. 119 Hz (1 Hz apart at P = 1 s)
      s += std::cos(2 * kPi * k * t / p + phases[static_cast<std::size_t>(k / 2)]);
    }
    u(t) = s;
  }
  Eigen::MatrixXd y(u.size(), 2);
  y.col(0) = mode.filter(u);
  const VectorXd lin = y.col(0);
  y.col(1) = lin + 0.01 * lin.array().square().matrix();  // an even (quadratic) distortion
  FrfOptions o;
  o.period_samples = p;
  o.skip_periods = 2;  // the transient
  const auto e = estimate_frf(u, y, kTs, o);
  EXPECT_EQ(e.averages, 4);
  EXPECT_EQ(e.method, "periodic (Y/U averaged over 4 periods)");
  ASSERT_EQ(e.frequency_hz.size(), 60);
  EXPECT_DOUBLE_EQ(e.frequency_hz(0), 1.0);
  EXPECT_DOUBLE_EQ(e.frequency_hz(59), 119.0);
  double worst = 0;
  for (Eigen::Index i = 0; i < 60; ++i) {
    const auto g = mode.at(e.frequency_hz(i));
    worst = std::max(worst, std::abs(e.response(i, 0) - g) / std::abs(g));
  }
  // The transient of a 0.03-damped 15 Hz mode after 2 s: e^{-0.03 * 94 * 2} ~ 4e-3 of it.
  EXPECT_LT(worst, 5e-3);
  // In output units (unit-amplitude lines give |G| ~ 1, 17 at the resonance): the linear
  // output has only the transient's remainder off its lines, the distorted one even lines
  // (products of odd lines are even).
  EXPECT_LT(e.unexcited_even_rms(0), 1e-3);
  EXPECT_LT(e.unexcited_odd_rms(0), 1e-3);
  EXPECT_GT(e.unexcited_even_rms(1), 1e-2);
  EXPECT_GT(e.unexcited_even_rms(1), 30 * e.unexcited_odd_rms(1));
  EXPECT_LT(e.noise_rms(0), 1e-3);
}

// Closed loop: u = C (r - y) with noise v added to y, as much noise as reference. S_uy/S_uu is
// pulled towards -1/C by Phi_v / (Phi_r + Phi_v) (half way here); S_ry/S_ru (the reference as
// instrument) recovers the plant, within its own standard deviation.
TEST(EstimateFrf, TheReferenceAsInstrumentRemovesTheClosedLoopBias) {
  const Mode plant(2 * kPi * 12.0, 0.05);
  const double kp = 2.0;
  const Eigen::Index n = 1 << 20;
  const VectorXd r = white(n, 0.2, 11), v = white(n, 0.2, 12);
  VectorXd u = VectorXd::Zero(n), x = VectorXd::Zero(n), y = VectorXd::Zero(n);
  for (Eigen::Index t = 0; t < n; ++t) {
    if (t >= 2) {
      x(t) = -plant.a1 * x(t - 1) - plant.a2 * x(t - 2) + plant.b1 * u(t - 1) + plant.b2 * u(t - 2);
    }
    y(t) = x(t) + v(t);
    u(t) = kp * (r(t) - y(t));
  }
  FrfOptions o;
  o.segment_length = 2048;
  const auto open = estimate_frf(u, y, kTs, o);
  const auto iv = estimate_frf(u, y, kTs, o, &r);
  EXPECT_EQ(iv.method, "reference as instrument (S_ry/S_ru)");
  // 1 to 30 Hz, where the reference drives the output (coherence 0.3 to 1); above, the loop
  // passes little of r to y and the estimate's standard deviation says so. Bin 1 is left out:
  // with the segments' means removed it is not a clean line.
  double err_open = 0, err_iv = 0, within = 0, bins = 0;
  for (Eigen::Index i = 2; i < 60; ++i) {
    const auto g = plant.at(iv.frequency_hz(i));
    err_open += std::abs(open.response(i, 0) - g) / std::abs(g);
    const double e = std::abs(iv.response(i, 0) - g);
    err_iv += e / std::abs(g);
    within += e <= 3 * iv.std_dev(i, 0);
    ++bins;
  }
  EXPECT_GT(err_open / bins, 0.2);  // the open-loop estimate is far off
  EXPECT_LT(err_iv / bins, 0.05);
  EXPECT_GE(within, 0.9 * bins);
}

// The ist-rig link (two beam elements, torque -> tip and gauge 1), ZOH-discretized at 1 kHz and
// driven by white torque with measurement noise on both outputs: where the coherence is above
// 0.9 the estimate is within 1 dB and 5 degrees of the model's exact response.
TEST(EstimateFrf, AFlexibleLinkLogMatchesTheModelsExactResponseWithin1DbAnd5Degrees) {
  using flexid::model::OutputChannel;
  const flexid::model::LinearModel g =
      flexid::model::c2d(flexid::model::FlexibleLinkModel(flexid::model::preset("ist-rig"), 2)
                             .state_space({OutputChannel::kTip, OutputChannel::kGauge1}),
                         kTs);
  const Eigen::Index n = 1 << 20;
  const VectorXd u = white(n, 0.05, 31);
  Eigen::MatrixXd y(n, 2);
  VectorXd x = VectorXd::Zero(g.a().rows());
  for (Eigen::Index t = 0; t < n; ++t) {
    y.row(t) = (g.c() * x + g.d() * u(t)).transpose();
    x = g.a() * x + g.b() * u(t);
  }
  // Noise at 1 % of each output's spread; the gauge (the tip drifts with the rigid mode).
  for (Eigen::Index j = 0; j < 2; ++j) {
    const double spread = (y.col(j).array() - y.col(j).mean()).matrix().norm() / std::sqrt(n);
    y.col(j) += white(n, 0.01 * spread, 40 + static_cast<unsigned>(j));
  }
  // 16 s segments (0.06 Hz bins, 127 averages): at coherence 0.9 the phase's standard deviation
  // is 1.2 degrees, and the first mode's half-power band (about 0.1 Hz) is two bins.
  FrfOptions o;
  o.segment_length = 16384;
  const auto e = estimate_frf(u, y.col(1), kTs, o);
  int checked = 0;
  for (Eigen::Index i = 0; i < e.frequency_hz.size(); ++i) {
    const double f = e.frequency_hz(i);
    if (f < 1.0 || f > 100.0 || e.coherence(i, 0) < 0.9) continue;
    const std::complex<double> exact = g.frequency_response(2 * kPi * f)(1, 0);
    const std::complex<double> ratio = e.response(i, 0) / exact;
    EXPECT_LT(std::abs(20 * std::log10(std::abs(ratio))), 1.0) << f << " Hz";
    EXPECT_LT(std::abs(std::arg(ratio)) * 180 / kPi, 5.0) << f << " Hz";
    ++checked;
  }
  EXPECT_GT(checked, 1200);  // most of the 1 620 bins from 1 to 100 Hz
  // Its two lowest resonances are the model's first two flexible modes, within a bin.
  const auto peaks = pick_frf_peaks(e, 0);
  ASSERT_GE(peaks.size(), 2u);
  const Eigen::VectorXcd poles = g.poles();
  std::vector<double> modes;
  for (Eigen::Index k = 0; k < poles.size(); ++k) {
    const std::complex<double> s = std::log(poles(k)) / kTs;
    if (s.imag() > 1.0) modes.push_back(std::abs(s) / (2 * kPi));
  }
  std::sort(modes.begin(), modes.end());
  ASSERT_GE(modes.size(), 2u);
  EXPECT_NEAR(peaks[0].frequency_hz, modes[0], 0.05);
  EXPECT_NEAR(peaks[1].frequency_hz, modes[1], 0.05);
}

// A 20 s record of a mode 0.28 Hz wide at half power (7 Hz, 2 % damping: the IST rig's first
// mode) with output noise, at the record's 0.05 Hz resolution (5 lines across the band), the
// transient estimated: the local rational estimate is within 3 of its own standard deviations
// at 95 % of the lines and within 0.5 dB at the peak; the local polynomial one flattens the
// peak by about 1.4 dB (a 9-line quadratic cannot follow 5 lines of resonance), and Welch's
// default (2.2 s Hann segments, 0.45 Hz bins) smooths it by about 3 dB.
TEST(EstimateFrf, TheLocalRationalMethodResolvesAResonanceWelchSmearsWithinItsStandardDeviation) {
  const Mode mode(2 * kPi * 7.0, 0.02);
  const Eigen::Index n = 20000;
  const VectorXd u = white(n, 1.0, 61);
  const VectorXd y = mode.filter(u) + white(n, 0.02, 62);
  const auto peak_error_db = [&](const flexid::ident::FrfEstimate& e) {
    Eigen::Index peak = 0;
    for (Eigen::Index i = 0; i < e.frequency_hz.size(); ++i) {
      if (std::abs(e.response(i, 0)) > std::abs(e.response(peak, 0))) peak = i;
    }
    // Against the exact resonance peak |G(7 Hz)| ~ 1 / (2 zeta).
    double exact = 0.0;
    for (double f = 6.5; f < 7.5; f += 1e-4) exact = std::max(exact, std::abs(mode.at(f)));
    return 20 * std::log10(std::abs(e.response(peak, 0)) / exact);
  };
  FrfOptions o;
  o.method = flexid::ident::FrfMethod::kLocalRational;
  const auto e = estimate_frf(u, y, kTs, o);
  EXPECT_EQ(e.method, "local rational (degree 2, 11 bins)");
  EXPECT_DOUBLE_EQ(e.frequency_hz(0), 1.0 / (n * kTs));
  int within = 0, lines = 0;
  for (Eigen::Index i = 0; i < e.frequency_hz.size(); ++i) {
    const double f = e.frequency_hz(i);
    if (f < 1.0 || f > 60.0) continue;
    ++lines;
    within += std::abs(e.response(i, 0) - mode.at(f)) < 3 * e.std_dev(i, 0);
  }
  EXPECT_GT(within, 0.95 * lines) << within << " of " << lines;
  o.method = flexid::ident::FrfMethod::kLocalPolynomial;
  const auto lpm = estimate_frf(u, y, kTs, o);
  EXPECT_EQ(lpm.method, "local polynomial (degree 2, 9 bins)");
  const double lrm_db = peak_error_db(e), lpm_db = peak_error_db(lpm),
               welch_db = peak_error_db(estimate_frf(u, y, kTs));
  std::cout << "peak |G| error: local rational " << lrm_db << " dB, local polynomial " << lpm_db
            << " dB, Welch " << welch_db << " dB\n";
  EXPECT_LT(std::abs(lrm_db), 0.5);
  EXPECT_LT(lpm_db, -0.7);
  EXPECT_LT(welch_db, -2.0);
}

TEST(PickFrfPeaks, ReadsTheNaturalFrequencyAndDampingOfEachModeOffTheFrf) {
  const Mode m1(2 * kPi * 7.0, 0.02), m2(2 * kPi * 45.0, 0.04);
  const VectorXd u = white(1 << 18, 1.0, 21);
  const VectorXd y = m1.filter(u) + 0.3 * m2.filter(u);
  // 33 s segments: 0.03 Hz bins, 9 across the 7 Hz mode's half-power band (0.28 Hz): the
  // window's smoothing widens it by a few percent.
  FrfOptions o;
  o.segment_length = 32768;
  const auto e = estimate_frf(u, y, kTs, o);
  const auto peaks = pick_frf_peaks(e, 0);
  ASSERT_EQ(peaks.size(), 2u);
  // The damped peak of |G| sits at wn sqrt(1 - 2 zeta^2); half-power width 2 zeta fn.
  EXPECT_NEAR(peaks[0].frequency_hz, 7.0, 0.15);
  EXPECT_NEAR(peaks[0].damping_ratio, 0.02, 0.004);
  EXPECT_NEAR(peaks[1].frequency_hz, 45.0, 0.3);
  EXPECT_NEAR(peaks[1].damping_ratio, 0.04, 0.006);
  EXPECT_GT(peaks[0].coherence, 0.9);
  EXPECT_TRUE(peaks[0].damping_resolved && peaks[1].damping_resolved);
  // Short segments (1 Hz bins) cannot resolve a 0.28 Hz band: flagged, an upper bound.
  o.segment_length = 1000;
  const auto coarse = pick_frf_peaks(estimate_frf(u, y, kTs, o), 0);
  ASSERT_FALSE(coarse.empty());
  EXPECT_FALSE(coarse[0].damping_resolved);
  EXPECT_GT(coarse[0].damping_ratio, 0.02);
  EXPECT_THROW(pick_frf_peaks(e, 1), std::invalid_argument);
}

TEST(EstimateFrf, BadOptionsAndDataAreRefusedNamingTheParameter) {
  const VectorXd u = white(1000, 1.0, 1);
  const Eigen::MatrixXd y = u;
  const auto message = [&](const FrfOptions& o, const VectorXd* r = nullptr) -> std::string {
    try {
      estimate_frf(u, y, kTs, o, r);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  FrfOptions o;
  o.segment_length = 2000;
  EXPECT_NE(message(o).find("segment_length 2000: expected 8 .. 1000"), std::string::npos);
  o = {};
  o.overlap = 1.0;
  EXPECT_NE(message(o).find("overlap"), std::string::npos);
  o = {};
  o.window = "kaiser";
  EXPECT_NE(message(o).find("window 'kaiser'"), std::string::npos);
  o = {};
  o.period_samples = 400;
  EXPECT_NE(message(o).find("period_samples 400"), std::string::npos);  // 2 periods, skip 1
  o.method = flexid::ident::FrfMethod::kLocalRational;
  EXPECT_NE(message(o).find("period_samples with a local method"), std::string::npos);
  o = {};
  o.method = flexid::ident::FrfMethod::kLocalPolynomial;
  o.lpm_degree = 12;
  EXPECT_NE(message(o).find("lpm_degree 12"), std::string::npos);
  o = {};
  const VectorXd short_r = u.head(10);
  EXPECT_NE(message({}, &short_r).find("reference has 10 samples"), std::string::npos);
  VectorXd bad = u;
  bad(3) = std::nan("");
  EXPECT_THROW(estimate_frf(bad, y, kTs), std::invalid_argument);
  EXPECT_THROW(estimate_frf(u, y.topRows(10), kTs), std::invalid_argument);
  EXPECT_THROW(estimate_frf(u, y, 0.0), std::invalid_argument);
}

}  // namespace
