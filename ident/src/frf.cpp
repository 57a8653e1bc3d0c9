// Nonparametric frequency response: Welch (H1, H2, reference as instrument) and periodic
// averaging, and peak picking.
#include "flexid/ident/frf.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "flexid/model/fft.hpp"

namespace flexid::ident {
namespace {

using cd = std::complex<double>;
using Eigen::Index;
using Eigen::MatrixXcd;
using Eigen::MatrixXd;
using Eigen::VectorXd;

constexpr double kPi = 3.14159265358979323846;

VectorXd make_window(const std::string& name, int n) {
  VectorXd w(n);
  for (int i = 0; i < n; ++i) {
    const double c = std::cos(2.0 * kPi * i / n);  // periodic: for spectral averaging
    if (name == "hann") {
      w(i) = 0.5 - 0.5 * c;
    } else if (name == "hamming") {
      w(i) = 0.54 - 0.46 * c;
    } else if (name == "rectangular") {
      w(i) = 1.0;
    } else {
      throw std::invalid_argument("estimate_frf: window '" + name +
                                  "': expected hann, hamming or rectangular");
    }
  }
  return w;
}

// One segment of x (from `start`, `n` samples), mean removed when asked, windowed, transformed
// into bins[0 .. bins).
void transform(model::RealFft& fft, const double* x, Index start, const VectorXd& w, bool detrend,
               std::vector<cd>& bins) {
  const int n = fft.size();
  double mean = 0.0;
  if (detrend) {
    for (int i = 0; i < n; ++i) mean += x[start + i];
    mean /= n;
  }
  double* in = fft.input();
  for (int i = 0; i < n; ++i) in[i] = (x[start + i] - mean) * w(i);
  fft.execute();
  bins.assign(fft.output(), fft.output() + fft.bins());
}

void check_inputs(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const MatrixXd>& y,
                  double ts, const VectorXd* r) {
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    throw std::invalid_argument("estimate_frf: sample period ts must be > 0 s");
  }
  if (y.rows() != u.size()) {
    throw std::invalid_argument("estimate_frf: y has " + std::to_string(y.rows()) + " samples, u " +
                                std::to_string(u.size()) + " (expected the same)");
  }
  if (y.cols() < 1) throw std::invalid_argument("estimate_frf: y has no output column");
  if (r && r->size() != u.size()) {
    throw std::invalid_argument("estimate_frf: reference has " + std::to_string(r->size()) +
                                " samples, u " + std::to_string(u.size()));
  }
  if (!u.allFinite() || !y.allFinite() || (r && !r->allFinite())) {
    throw std::invalid_argument("estimate_frf: non-finite samples (NaN or inf) in the data");
  }
}

// The largest n <= limit whose prime factors are 2, 3, 5 and 7: FFTW's fast sizes (a default
// segment of 2 N / 9 samples is often a multiple of a large prime; on a 1 M-sample log the
// rounded one is 7x faster and at most a few percent shorter).
int fast_fft_size(int limit) {
  for (int n = limit; n > 1; --n) {
    int m = n;
    for (const int p : {2, 3, 5, 7}) {
      while (m % p == 0) m /= p;
    }
    if (m == 1) return n;
  }
  return std::max(limit, 1);
}

FrfEstimate periodic(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const MatrixXd>& y,
                     double ts, const FrfOptions& o) {
  const int p = o.period_samples;
  const Index whole = u.size() / p;
  const Index m = whole - o.skip_periods;
  if (o.skip_periods < 0) {
    throw std::invalid_argument("estimate_frf: skip_periods must be >= 0");
  }
  if (p < 4 || m < 2) {
    throw std::invalid_argument(
        "estimate_frf: period_samples " + std::to_string(p) + ": expected >= 4 and at least " +
        std::to_string(o.skip_periods + 2) + " whole periods in the " + std::to_string(u.size()) +
        " samples (skip_periods " + std::to_string(o.skip_periods) + ", then 2 to average)");
  }
  model::RealFft fft(p);
  const int bins = fft.bins();
  const VectorXd rect = VectorXd::Ones(p);
  const Index outs = y.cols();
  std::vector<cd> ub(bins), yb(bins);
  std::vector<cd> u_mean(bins, 0.0);
  MatrixXcd y_sum = MatrixXcd::Zero(bins, outs);
  MatrixXd y_sq = MatrixXd::Zero(bins, outs);  // sum |Y_m|^2
  for (Index k = 0; k < m; ++k) {
    const Index start = (o.skip_periods + k) * p;
    transform(fft, u.data(), start, rect, false, ub);
    for (int b = 0; b < bins; ++b) u_mean[b] += ub[b] / static_cast<double>(m);
    for (Index j = 0; j < outs; ++j) {
      transform(fft, y.col(j).data(), start, rect, false, yb);
      for (int b = 0; b < bins; ++b) {
        y_sum(b, j) += yb[b];
        y_sq(b, j) += std::norm(yb[b]);
      }
    }
  }
  double u_max = 0.0;
  for (int b = 1; b < bins; ++b) u_max = std::max(u_max, std::abs(u_mean[b]));
  if (!(u_max > 0.0)) throw std::invalid_argument("estimate_frf: the input is constant");
  // Excited lines: within 60 dB of the strongest (a multisine's lines are within a few dB).
  std::vector<int> excited;
  for (int b = 1; b < bins; ++b) {
    if (std::abs(u_mean[b]) > 1e-3 * u_max) excited.push_back(b);
  }
  FrfEstimate e;
  const auto lines = static_cast<Index>(excited.size());
  e.frequency_hz.resize(lines);
  e.response.resize(lines, outs);
  e.coherence.resize(lines, outs);
  e.std_dev.resize(lines, outs);
  e.unexcited_odd_rms = VectorXd::Zero(outs);
  e.unexcited_even_rms = VectorXd::Zero(outs);
  e.noise_rms = VectorXd::Zero(outs);
  const double md = static_cast<double>(m);
  for (Index j = 0; j < outs; ++j) {
    std::vector<char> is_excited(bins, 0);
    for (Index i = 0; i < lines; ++i) {
      const int b = excited[static_cast<std::size_t>(i)];
      is_excited[b] = 1;
      const cd y_mean = y_sum(b, j) / md;
      // Sample variance over periods, then the standard error of the mean.
      const double var = std::max(0.0, (y_sq(b, j) - md * std::norm(y_mean)) / (md - 1.0));
      const double se2 = var / md;
      e.frequency_hz(i) = b / (p * ts);
      e.response(i, j) = y_mean / u_mean[b];
      e.std_dev(i, j) = std::sqrt(se2) / std::abs(u_mean[b]);
      const double total = std::norm(y_mean) + se2;
      e.coherence(i, j) = total > 0.0 ? std::norm(y_mean) / total : 0.0;
      e.noise_rms(j) += se2;
    }
    // In output units: a sinusoid of amplitude A has |Y_k| = A P / 2.
    const double amplitude = 2.0 / p;
    if (lines > 0) {
      e.noise_rms(j) = amplitude * std::sqrt(e.noise_rms(j) / static_cast<double>(lines));
    }
    int odd = 0, even = 0;
    for (int b = 1; b < bins; ++b) {
      if (is_excited[b]) continue;
      const double a2 = std::norm(y_sum(b, j) / md);
      if (b % 2 == 1) {
        e.unexcited_odd_rms(j) += a2;
        ++odd;
      } else {
        e.unexcited_even_rms(j) += a2;
        ++even;
      }
    }
    if (odd > 0) e.unexcited_odd_rms(j) = amplitude * std::sqrt(e.unexcited_odd_rms(j) / odd);
    if (even > 0) {
      e.unexcited_even_rms(j) = amplitude * std::sqrt(e.unexcited_even_rms(j) / even);
    }
  }
  e.averages = static_cast<int>(m);
  e.segment_length = p;
  e.window = "rectangular";
  e.method = "periodic (Y/U averaged over " + std::to_string(m) + " periods)";
  return e;
}

constexpr int kMaxUnknowns = 20, kMaxWindow = 41;

// The local polynomial method on the whole record. With a reference, the loop's input and the
// outputs are all regressed on the reference (G_ru, G_ry: the noise the loop feeds back into u
// is independent of r), and the plant is G_ry / G_ru.
FrfEstimate local_polynomial(const Eigen::Ref<const VectorXd>& u,
                             const Eigen::Ref<const MatrixXd>& y, double ts, const FrfOptions& o,
                             const VectorXd* r) {
  const bool rational = o.method == FrfMethod::kLocalRational;
  const int degree = o.lpm_degree;
  // Unknowns: G's numerator (degree + 1), the transient's (degree + 1), the denominator's
  // (degree, its constant is 1). The default width leaves 3 degrees of freedom (or 4: odd).
  const int unknowns = 2 * (degree + 1) + (rational ? degree : 0);
  const int half = o.lpm_half_width > 0 ? o.lpm_half_width : (unknowns + 3) / 2;
  const int width = 2 * half + 1;
  if (unknowns > kMaxUnknowns || width > kMaxWindow) {
    throw std::invalid_argument("estimate_frf: lpm_degree " + std::to_string(degree) +
                                " and lpm_half_width " + std::to_string(half) + ": at most " +
                                std::to_string(kMaxUnknowns) + " unknowns and " +
                                std::to_string(kMaxWindow) + " bins per window");
  }
  if (degree < 0 || width - unknowns < 1) {
    throw std::invalid_argument("estimate_frf: lpm_degree " + std::to_string(degree) +
                                " and lpm_half_width " + std::to_string(half) +
                                ": expected degree >= 0 and 2 half_width + 1 > 2 (degree + 1) "
                                "(bins beyond the unknowns, for the noise)");
  }
  const Index n = u.size();
  const Index last = (n - 1) / 2;  // bins 1 .. last: inside (0, Nyquist)
  if (last < width) {
    throw std::invalid_argument("estimate_frf: the local polynomial method needs " +
                                std::to_string(2 * width + 2) + " samples or more (" +
                                std::to_string(width) + " bins), the data have " +
                                std::to_string(n));
  }
  model::RealFft fft(static_cast<int>(n));
  const VectorXd rect = VectorXd::Ones(n);
  std::vector<cd> buf;
  const auto spectrum = [&](const double* x) {
    transform(fft, x, 0, rect, true, buf);
    return Eigen::Map<const Eigen::VectorXcd>(buf.data(), static_cast<Index>(buf.size())).eval();
  };
  const Eigen::VectorXcd x = spectrum(r ? r->data() : u.data());
  // Regressed signals: (u if a reference), then the outputs.
  const Index outs = y.cols(), regressed = outs + (r ? 1 : 0);
  MatrixXcd z(x.size(), regressed);
  if (r) z.col(0) = spectrum(u.data());
  for (Index j = 0; j < outs; ++j) z.col(j + (r ? 1 : 0)) = spectrum(y.col(j).data());

  FrfEstimate e;
  e.frequency_hz.resize(last);
  e.response.resize(last, outs);
  e.coherence.resize(last, outs);
  e.std_dev.resize(last, outs);
  // Fixed-capacity matrices: the per-bin problems live on the stack (no allocation per bin).
  using Window = Eigen::Matrix<cd, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxWindow, kMaxUnknowns>;
  using Square = Eigen::Matrix<cd, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxUnknowns, kMaxUnknowns>;
  using WindowVector = Eigen::Matrix<cd, Eigen::Dynamic, 1, 0, kMaxWindow, 1>;
  using UnknownVector = Eigen::Matrix<cd, Eigen::Dynamic, 1, 0, kMaxUnknowns, 1>;
  Window k(width, unknowns);
  const double q = width - unknowns;
  double coherence_sum = 0.0;
  Eigen::VectorXcd g(regressed);
  VectorXd var(regressed), g2(regressed);
  Square minv(unknowns, unknowns), m(unknowns, unknowns);
  const Square identity = Square::Identity(unknowns, unknowns);
  WindowVector zj(width);
  UnknownVector theta(unknowns);
  double factor = 0.0;
  // Normal equations of the small problem (unknowns x unknowns, Hermitian): far cheaper than a
  // pivoted QR of the window; the regressor's offsets are scaled into [-1, 1]. Once per bin for
  // the local polynomial method (its regressor is the same for every output), per output for
  // the rational one (its regressor holds the output).
  // False where the window is singular: the input does not excite it (a PRBS held H samples
  // has nulls at multiples of 1 / (H T)).
  const auto solve_window = [&]() {
    m.noalias() = k.adjoint() * k;
    const Eigen::LDLT<Square> ldlt(m);
    minv = ldlt.solve(identity);
    factor = minv(0, 0).real();
    return ldlt.info() == Eigen::Success && factor > 0.0 && std::isfinite(factor) &&
           minv.allFinite();
  };
  Index unexcited = 0;
  double first_unexcited_hz = 0.0;
  for (Index b = 1; b <= last; ++b) {
    // The window of bins around b, shifted inside 1 .. last at the ends.
    const Index lo = std::clamp<Index>(b - half, 1, last - width + 1);
    for (int i = 0; i < width; ++i) {
      const double off = static_cast<double>(lo + i - b) / half;
      double p = 1.0;
      for (int s = 0; s <= degree; ++s, p *= off) {
        k(i, s) = x(lo + i) * p;
        k(i, degree + 1 + s) = p;
      }
    }
    bool bin_ok = true;
    for (Index j = 0; j < regressed; ++j) {
      zj = z.col(j).segment(lo, width);
      // The rational method's denominator terms: -Z(k + r) r^s, s = 1 .. degree.
      if (rational) {
        for (int i = 0; i < width; ++i) {
          const double off = static_cast<double>(lo + i - b) / half;
          double p = off;
          for (int s = 1; s <= degree; ++s, p *= off) k(i, 2 * (degree + 1) + s - 1) = -zj(i) * p;
        }
      }
      if ((rational || j == 0) && !solve_window()) {
        bin_ok = false;
        break;
      }
      theta.noalias() = minv * (k.adjoint() * zj);
      const double noise = (zj - k * theta).squaredNorm() / q;
      g(j) = theta(0);
      var(j) = noise * factor;
      const double signal = std::norm(theta(0) * x(b));
      g2(j) = signal + noise > 0.0 ? signal / (signal + noise) : 0.0;
    }
    const Index i = b - 1;
    e.frequency_hz(i) = static_cast<double>(b) / (static_cast<double>(n) * ts);
    if (!bin_ok) {
      // Left out: no estimate, no weight (ident::frequency_data gives such lines none).
      if (unexcited++ == 0) first_unexcited_hz = e.frequency_hz(i);
      e.response.row(i).setZero();
      e.coherence.row(i).setZero();
      e.std_dev.row(i).setConstant(std::numeric_limits<double>::infinity());
      continue;
    }
    for (Index j = 0; j < outs; ++j) {
      if (r) {
        const cd gry = g(j + 1), gru = g(0);
        const cd plant = gry / gru;
        e.response(i, j) = plant;
        e.std_dev(i, j) =
            std::abs(plant) * std::sqrt(var(j + 1) / std::max(std::norm(gry), 1e-300) +
                                        var(0) / std::max(std::norm(gru), 1e-300));
        e.coherence(i, j) = std::min(g2(j + 1), g2(0));
      } else {
        e.response(i, j) = g(j);
        e.std_dev(i, j) = std::sqrt(var(j));
        e.coherence(i, j) = g2(j);
      }
      coherence_sum += e.coherence(i, j);
    }
  }
  e.averages = 1;
  e.segment_length = static_cast<int>(n);
  e.window = "rectangular";
  e.method = std::string(rational ? "local rational" : "local polynomial") + " (degree " +
             std::to_string(degree) + ", " + std::to_string(width) + " bins)" +
             (r ? ", reference as instrument (G_ry/G_ru)" : "");
  if (unexcited > 0) {
    e.warnings.push_back(std::to_string(unexcited) + " bin(s) from " +
                         std::to_string(first_unexcited_hz) + " Hz on left out: the " +
                         (r ? "reference" : "input") +
                         " does not excite them (response 0, coherence 0, std_dev inf)");
  }
  if (unexcited == last) {
    throw std::invalid_argument(std::string("estimate_frf: the ") + (r ? "reference" : "input") +
                                " excites no bin (a constant or empty signal?)");
  }
  if (coherence_sum / static_cast<double>(last * outs) < 0.5) {
    e.warnings.push_back(std::string("mean coherence below 0.5: the ") +
                         (r ? "reference" : "input") +
                         " explains less than half of the output's power over the band (noise, "
                         "nonlinearity, or too little excitation)");
  }
  return e;
}

}  // namespace

FrfEstimate estimate_frf(const Eigen::Ref<const VectorXd>& u, const Eigen::Ref<const MatrixXd>& y,
                         double ts, const FrfOptions& o, const VectorXd* r) {
  check_inputs(u, y, ts, r);
  if (o.period_samples > 0 && o.method != FrfMethod::kWelch) {
    throw std::invalid_argument(
        "estimate_frf: period_samples with a local method: a periodic input is averaged over "
        "its periods (method Welch, the default); the local methods are for non-periodic "
        "records");
  }
  if (o.period_samples > 0) {
    if (r) {
      throw std::invalid_argument(
          "estimate_frf: periodic mode takes no reference (average the closed loop's periods "
          "and divide, or use Welch with the reference)");
    }
    return periodic(u, y, ts, o);
  }
  if (o.period_samples < 0)
    throw std::invalid_argument("estimate_frf: period_samples must be >= 0");
  if (o.method != FrfMethod::kWelch) return local_polynomial(u, y, ts, o, r);
  const Index n = u.size();
  const int len =
      o.segment_length > 0 ? o.segment_length : fast_fft_size(static_cast<int>(2 * n / 9));
  if (len < 8 || len > n) {
    throw std::invalid_argument("estimate_frf: segment_length " + std::to_string(len) +
                                ": expected 8 .. " + std::to_string(n) + " (the samples)");
  }
  if (!(o.overlap >= 0.0 && o.overlap < 1.0)) {
    throw std::invalid_argument("estimate_frf: overlap " + std::to_string(o.overlap) +
                                ": expected a fraction in [0, 1)");
  }
  const VectorXd w = make_window(o.window, len);
  const int step = std::max(1, len - static_cast<int>(std::lround(o.overlap * len)));
  const auto segments = static_cast<int>(1 + (n - len) / step);
  model::RealFft fft(len);
  const int bins = fft.bins(), first = o.detrend ? 1 : 0;
  const Index outs = y.cols();
  std::vector<cd> ub, rb, yb;
  VectorXd s_uu = VectorXd::Zero(bins), s_rr = VectorXd::Zero(bins);
  Eigen::VectorXcd s_ru = Eigen::VectorXcd::Zero(bins);
  MatrixXcd s_uy = MatrixXcd::Zero(bins, outs), s_ry = MatrixXcd::Zero(bins, outs);
  MatrixXd s_yy = MatrixXd::Zero(bins, outs);
  for (int k = 0; k < segments; ++k) {
    const Index start = static_cast<Index>(k) * step;
    transform(fft, u.data(), start, w, o.detrend, ub);
    if (r) transform(fft, r->data(), start, w, o.detrend, rb);
    for (int b = 0; b < bins; ++b) {
      s_uu(b) += std::norm(ub[b]);
      if (r) {
        s_rr(b) += std::norm(rb[b]);
        s_ru(b) += std::conj(rb[b]) * ub[b];
      }
    }
    for (Index j = 0; j < outs; ++j) {
      transform(fft, y.col(j).data(), start, w, o.detrend, yb);
      for (int b = 0; b < bins; ++b) {
        s_uy(b, j) += std::conj(ub[b]) * yb[b];
        s_yy(b, j) += std::norm(yb[b]);
        if (r) s_ry(b, j) += std::conj(rb[b]) * yb[b];
      }
    }
  }
  FrfEstimate e;
  const Index count = bins - first;
  e.frequency_hz.resize(count);
  e.response.resize(count, outs);
  e.coherence.resize(count, outs);
  e.std_dev.resize(count, outs);
  const double two_n = 2.0 * segments;
  const double tiny = std::numeric_limits<double>::min();
  // Relative standard deviation of a spectral ratio from its coherence (Bendat and Piersol).
  const auto rel_var = [&](double g2) {
    return g2 > 0.0 ? (1.0 - g2) / (two_n * g2) : std::numeric_limits<double>::infinity();
  };
  double coherence_sum = 0.0;
  for (Index i = 0; i < count; ++i) {
    const int b = static_cast<int>(i) + first;
    e.frequency_hz(i) = b / (len * ts);
    for (Index j = 0; j < outs; ++j) {
      cd g;
      double g2, rv;
      if (r) {
        g = s_ry(b, j) / (s_ru(b) + tiny);
        g2 = std::norm(s_ry(b, j)) / std::max(tiny, s_rr(b) * s_yy(b, j));
        const double g2_ru = std::norm(s_ru(b)) / std::max(tiny, s_rr(b) * s_uu(b));
        rv = rel_var(g2) + rel_var(g2_ru);
      } else {
        g2 = std::norm(s_uy(b, j)) / std::max(tiny, s_uu(b) * s_yy(b, j));
        g = o.estimator == FrfEstimator::kH1 ? s_uy(b, j) / std::max(tiny, s_uu(b))
                                             : s_yy(b, j) / (std::conj(s_uy(b, j)) + tiny);
        rv = rel_var(g2);
      }
      e.response(i, j) = g;
      e.coherence(i, j) = std::clamp(g2, 0.0, 1.0);
      e.std_dev(i, j) = std::abs(g) * std::sqrt(rv);
      coherence_sum += e.coherence(i, j);
    }
  }
  e.averages = segments;
  e.segment_length = len;
  e.overlap = o.overlap;
  e.window = o.window;
  e.method = r                                  ? "reference as instrument (S_ry/S_ru)"
             : o.estimator == FrfEstimator::kH1 ? "H1 (S_uy/S_uu)"
                                                : "H2 (S_yy/S_yu)";
  if (segments < 4) {
    e.warnings.push_back("only " + std::to_string(segments) +
                         " segment(s) averaged: the coherence is biased towards 1 and the "
                         "standard deviations are rough (shorter segments average more)");
  }
  if (count > 0 && coherence_sum / static_cast<double>(count * outs) < 0.5) {
    e.warnings.push_back(std::string("mean coherence below 0.5: the ") +
                         (r ? "reference" : "input") +
                         " explains less than half of the output's power over the band (noise, "
                         "nonlinearity, or too little excitation)");
  }
  return e;
}

std::vector<FrfPeak> pick_frf_peaks(const FrfEstimate& frf, int output, double prominence_db,
                                    double min_coherence, int max_peaks) {
  if (output < 0 || output >= frf.response.cols()) {
    throw std::invalid_argument("pick_frf_peaks: output " + std::to_string(output) +
                                " of an FRF with " + std::to_string(frf.response.cols()) +
                                " output(s)");
  }
  const Index n = frf.response.rows();
  VectorXd mag(n), db(n);
  for (Index i = 0; i < n; ++i) {
    mag(i) = std::abs(frf.response(i, output));
    db(i) = 20.0 * std::log10(std::max(mag(i), 1e-300));
  }
  struct Candidate {
    Index i;
    double prominence;
  };
  std::vector<Candidate> found;
  for (Index i = 1; i + 1 < n; ++i) {
    if (!(mag(i) > mag(i - 1) && mag(i) >= mag(i + 1))) continue;
    // Topographic prominence: down to the lowest point before a higher peak on each side.
    double left = db(i), right = db(i);
    for (Index k = i - 1; k >= 0 && db(k) <= db(i); --k) left = std::min(left, db(k));
    for (Index k = i + 1; k < n && db(k) <= db(i); ++k) right = std::min(right, db(k));
    const double prominence = db(i) - std::max(left, right);
    if (prominence >= prominence_db && frf.coherence(i, output) >= min_coherence) {
      found.push_back({i, prominence});
    }
  }
  std::sort(found.begin(), found.end(),
            [](const Candidate& a, const Candidate& b) { return a.prominence > b.prominence; });
  if (static_cast<int>(found.size()) > max_peaks) found.resize(static_cast<std::size_t>(max_peaks));
  std::sort(found.begin(), found.end(),
            [](const Candidate& a, const Candidate& b) { return a.i < b.i; });
  std::vector<FrfPeak> peaks;
  const Eigen::VectorXd& f = frf.frequency_hz;
  for (const Candidate& c : found) {
    FrfPeak p;
    p.frequency_hz = f(c.i);
    p.magnitude = mag(c.i);
    p.coherence = frf.coherence(c.i, output);
    const double half = mag(c.i) / std::sqrt(2.0);
    // The -3 dB crossings on either side, linearly interpolated between bins.
    double f1 = std::numeric_limits<double>::quiet_NaN(), f2 = f1;
    for (Index k = c.i; k > 0; --k) {
      if (mag(k - 1) < half) {
        f1 = f(k - 1) + (half - mag(k - 1)) / (mag(k) - mag(k - 1)) * (f(k) - f(k - 1));
        break;
      }
    }
    for (Index k = c.i; k + 1 < n; ++k) {
      if (mag(k + 1) < half) {
        f2 = f(k) + (mag(k) - half) / (mag(k) - mag(k + 1)) * (f(k + 1) - f(k));
        break;
      }
    }
    p.damping_ratio = (f2 - f1) / (2.0 * p.frequency_hz);
    const double bin = n > 1 ? (f(n - 1) - f(0)) / static_cast<double>(n - 1) : 0.0;
    // A band of a few bins is the window's own width (a Hann line alone spans ~4 bins at
    // -3 dB once leakage of a random excitation is in): 5 bins before the width means damping.
    p.damping_resolved = std::isfinite(p.damping_ratio) && f2 - f1 >= 5.0 * bin;
    peaks.push_back(p);
  }
  return peaks;
}

}  // namespace flexid::ident
