// Modal parameters: LSCF (common-denominator least squares in the unit-circle basis) at each
// order, the stabilization diagram and the persistent poles as modes with their residues.
#include "flexid/ident/modal.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "flexid/model/fft.hpp"
#include "flexid/model/polynomial.hpp"

namespace flexid::ident {
namespace {

using cd = std::complex<double>;
using Eigen::Index;
using Eigen::MatrixXcd;
using Eigen::MatrixXd;
using Eigen::VectorXcd;
using Eigen::VectorXd;

constexpr double kPi = 3.14159265358979323846;

void check_data(const FrequencyData& d, const char* who) {
  const std::string w = who;
  if (!(d.sample_period_s > 0.0) || !std::isfinite(d.sample_period_s)) {
    throw std::invalid_argument(w + ": sample_period_s must be > 0 s");
  }
  const Index f = d.frequency_hz.size();
  if (d.input.size() != f || d.output.rows() != f || d.weight.rows() != f ||
      d.weight.cols() != d.output.cols()) {
    throw std::invalid_argument(w + ": frequency data of " + std::to_string(f) +
                                " lines: input, output and weight must have as many rows, and "
                                "weight one column per output");
  }
  if (d.output.cols() < 1) throw std::invalid_argument(w + ": no output column");
  const double nyquist = 0.5 / d.sample_period_s;
  for (Index k = 0; k < f; ++k) {
    const double fk = d.frequency_hz(k);
    if (!(fk > 0.0 && fk < nyquist) || (k > 0 && !(fk > d.frequency_hz(k - 1)))) {
      throw std::invalid_argument(w + ": frequency_hz must ascend strictly inside (0, " +
                                  std::to_string(nyquist) + ") Hz (line " + std::to_string(k) +
                                  ")");
    }
  }
  if (!d.input.allFinite() || !d.output.allFinite() || !d.weight.allFinite() ||
      (d.weight.array() < 0.0).any()) {
    throw std::invalid_argument(w + ": non-finite spectra or negative weights");
  }
}

// The lag sums of one output, for lags -n .. n (index l + n): the entries of the LSCF normal
// equations are Toeplitz in (column power - row power), so every order's equations come from
// these 6 sequences (O(F n) once, instead of O(F n^2) per order).
struct LagSums {
  int n = 0;
  // ru: sum w^2 |U|^2 W^l; rc: sum w^2 conj(U) W^l; r1: sum w^2 W^l;
  // suy: sum w^2 conj(U) Y W^l; sy: sum w^2 Y W^l; ty: sum w^2 |Y|^2 W^l (W = Omega).
  VectorXcd ru, rc, r1, suy, sy, ty;
  cd at(const VectorXcd& v, int lag) const { return v(lag + n); }
};

std::vector<LagSums> lag_sums(const FrequencyData& d, int n) {
  const Index f = d.frequency_hz.size();
  std::vector<LagSums> out(static_cast<std::size_t>(d.output.cols()));
  for (auto& s : out) {
    s.n = n;
    for (VectorXcd* v : {&s.ru, &s.rc, &s.r1, &s.suy, &s.sy, &s.ty}) v->setZero(2 * n + 1);
  }
  std::vector<cd> pw(static_cast<std::size_t>(2 * n + 1));
  for (Index k = 0; k < f; ++k) {
    const cd w1 = std::polar(1.0, -2.0 * kPi * d.frequency_hz(k) * d.sample_period_s);
    cd p = 1.0;
    for (int l = 0; l <= n; ++l) {
      pw[static_cast<std::size_t>(n + l)] = p;
      pw[static_cast<std::size_t>(n - l)] = std::conj(p);
      p *= w1;
    }
    const cd u = d.input(k);
    for (Index o = 0; o < d.output.cols(); ++o) {
      const double w2 = d.weight(k, o) * d.weight(k, o);
      if (w2 == 0.0) continue;
      const cd y = d.output(k, o);
      const double uu = w2 * std::norm(u), yy = w2 * std::norm(y);
      const cd uc = w2 * std::conj(u), uy = w2 * std::conj(u) * y, wy = w2 * y;
      LagSums& s = out[static_cast<std::size_t>(o)];
      for (int l = 0; l <= 2 * n; ++l) {
        const cd q = pw[static_cast<std::size_t>(l)];
        s.ru(l) += uu * q;
        s.rc(l) += uc * q;
        s.r1(l) += w2 * q;
        s.suy(l) += uy * q;
        s.sy(l) += wy * q;
        s.ty(l) += yy * q;
      }
    }
  }
  return out;
}

struct OutputEquations {
  MatrixXd r, s;  // numerator (and transient) block, its coupling to the denominator
  Eigen::LDLT<MatrixXd> r_ldlt;
};

// For one output at order n: R (numerator b, then transient i), S (against denominator a) and T,
// from the lag sums. Entry (row power i, column power j) of each block is Re sum(...) W^(j - i).
OutputEquations output_equations(const LagSums& s, int n, bool transient, MatrixXd& t_block) {
  const int nb = n + 1, ni = transient ? n : 0, p = nb + ni;
  OutputEquations e;
  e.r.resize(p, p);
  e.s.resize(p, n + 1);
  t_block.resize(n + 1, n + 1);
  for (int i = 0; i < nb; ++i) {
    for (int j = 0; j < nb; ++j) e.r(i, j) = s.at(s.ru, j - i).real();
    for (int j = 0; j < ni; ++j) e.r(i, nb + j) = s.at(s.rc, j - i).real();
    for (int j = 0; j <= n; ++j) e.s(i, j) = -s.at(s.suy, j - i).real();
  }
  for (int i = 0; i < ni; ++i) {
    for (int j = 0; j < nb; ++j) e.r(nb + i, j) = e.r(j, nb + i);
    for (int j = 0; j < ni; ++j) e.r(nb + i, nb + j) = s.at(s.r1, j - i).real();
    for (int j = 0; j <= n; ++j) e.s(nb + i, j) = -s.at(s.sy, j - i).real();
  }
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; j <= n; ++j) t_block(i, j) = s.at(s.ty, j - i).real();
  }
  e.r_ldlt.compute(e.r);
  return e;
}

struct ReducedEquations {
  MatrixXd m;  // a' M a: the cost of denominator a with the best numerators for it
  std::vector<OutputEquations> outputs;
};

ReducedEquations reduced_equations(const FrequencyData& d, const std::vector<LagSums>& sums,
                                   int n) {
  ReducedEquations r;
  r.m.setZero(n + 1, n + 1);
  MatrixXd t;
  r.outputs.reserve(static_cast<std::size_t>(d.output.cols()));
  for (Index o = 0; o < d.output.cols(); ++o) {
    r.outputs.push_back(output_equations(sums[static_cast<std::size_t>(o)], n, d.transient, t));
    const OutputEquations& e = r.outputs.back();
    r.m += t - e.s.transpose() * e.r_ldlt.solve(e.s);
  }
  r.m = 0.5 * (r.m + r.m.transpose());
  return r;
}

LscfFit solve_order(const FrequencyData& d, const ReducedEquations& red, int n) {
  const Index m = d.output.cols();
  const MatrixXd& mtot = red.m;
  const std::vector<OutputEquations>& eqs = red.outputs;
  // a_0 = 1 (monic in z): minimize [1 a']' M [1 a'].
  VectorXd a(n + 1);
  a(0) = 1.0;
  a.tail(n) = mtot.bottomRightCorner(n, n).ldlt().solve(-mtot.col(0).tail(n));
  LscfFit fit;
  fit.order = n;
  fit.denominator = a;
  fit.cost = a.dot(mtot * a);
  fit.numerators.resize(n + 1, m);
  if (d.transient) fit.transients.resize(n, m);
  for (Index o = 0; o < m; ++o) {
    const OutputEquations& e = eqs[static_cast<std::size_t>(o)];
    const VectorXd theta = -e.r_ldlt.solve(e.s * a);
    fit.numerators.col(o) = theta.head(n + 1);
    if (d.transient) fit.transients.col(o) = theta.tail(n);
  }
  if (!a.allFinite() || !fit.numerators.allFinite()) {
    throw std::invalid_argument("fit_lscf: order " + std::to_string(n) +
                                ": the normal equations are singular (too few independent "
                                "lines or an input that excites none of them)");
  }
  fit.poles_z = model::poly_roots(a);
  fit.poles_s.resize(fit.poles_z.size());
  for (Index k = 0; k < fit.poles_z.size(); ++k) {
    fit.poles_s(k) = std::log(fit.poles_z(k)) / d.sample_period_s;
  }
  return fit;
}

// |A(Omega_k)| of a monic denominator (descending powers of z = ascending powers of Omega).
VectorXd denominator_magnitude(const FrequencyData& d, const VectorXd& a) {
  VectorXd m(d.frequency_hz.size());
  for (Index k = 0; k < m.size(); ++k) {
    const cd w1 = std::polar(1.0, -2.0 * kPi * d.frequency_hz(k) * d.sample_period_s);
    cd acc = 0.0, p = 1.0;
    for (Index i = 0; i < a.size(); ++i, p *= w1) acc += a(i) * p;
    m(k) = std::abs(acc);
  }
  return m;
}

// sum w^2 |Y - (B U + I) / A|^2, evaluated directly (the reduced normal equations' a' M a
// cancels to rounding noise when the fit is near exact, so it cannot rank such fits).
double output_error_cost(const FrequencyData& d, const LscfFit& fit) {
  const Index n = fit.order;
  double cost = 0.0;
  for (Index k = 0; k < d.frequency_hz.size(); ++k) {
    const cd w1 = std::polar(1.0, -2.0 * kPi * d.frequency_hz(k) * d.sample_period_s);
    cd a = 0.0, p = 1.0;
    for (Index i = 0; i <= n; ++i, p *= w1) a += fit.denominator(i) * p;
    for (Index o = 0; o < d.output.cols(); ++o) {
      cd b = 0.0, t = 0.0;
      p = 1.0;
      for (Index i = 0; i <= n; ++i, p *= w1) {
        b += fit.numerators(i, o) * p;
        if (d.transient && i < n) t += fit.transients(i, o) * p;
      }
      cost +=
          d.weight(k, o) * d.weight(k, o) * std::norm(d.output(k, o) - (b * d.input(k) + t) / a);
    }
  }
  return cost;
}

// Sanathanan-Koerner: the equation error A Y - B U - I divided by the previous iteration's
// |A| is the output error Y - (B U + I) / A to first order, so a few reweighted linear solves
// remove the equation error's bias (its weighting by |A|, which is smallest at the resonances:
// noise there pulls the damping). Returns the iterate with the lowest output-error cost.
LscfFit refine_sk(const FrequencyData& d, LscfFit fit, int iterations) {
  FrequencyData dw = d;
  double best_cost = std::numeric_limits<double>::infinity();
  LscfFit best = fit;
  for (int it = 0; it < iterations; ++it) {
    VectorXd mag = denominator_magnitude(d, fit.denominator);
    const double scale = mag.norm() / std::sqrt(static_cast<double>(mag.size()));
    if (!(scale > 0.0) || !mag.allFinite() || (mag.array() <= 0.0).any()) break;
    mag /= scale;
    for (Index o = 0; o < d.output.cols(); ++o) {
      dw.weight.col(o) = d.weight.col(o).cwiseQuotient(mag);
    }
    // The output-error cost of the current fit: its equation error under these weights.
    const std::vector<LagSums> sums = lag_sums(dw, fit.order);
    const double oe_cost = output_error_cost(d, fit);
    LscfFit next = solve_order(dw, reduced_equations(dw, sums, fit.order), fit.order);
    if (oe_cost < best_cost) best_cost = oe_cost, best = fit;
    fit = std::move(next);
  }
  const double last = output_error_cost(d, fit);
  if (last < best_cost) best_cost = last, best = fit;
  best.cost = best_cost;
  return best;
}

void check_order(const FrequencyData& d, int n, const char* who) {
  if (n < 1) {
    throw std::invalid_argument(std::string(who) + ": order " + std::to_string(n) +
                                ": expected >= 1");
  }
  const Index unknowns = (n + 1) + (n + 1 + (d.transient ? n : 0));
  // Two real equations per line of each output: the smallest output must carry the per-output
  // unknowns, all of them the denominator as well.
  const Index lines = d.frequency_hz.size();
  if (2 * lines < unknowns + 1) {
    throw std::invalid_argument(std::string(who) + ": order " + std::to_string(n) + " needs " +
                                std::to_string((unknowns + 2) / 2) +
                                " frequency lines or more, the data have " + std::to_string(lines));
  }
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t k = v.size() / 2;
  return v.size() % 2 ? v[k] : 0.5 * (v[k - 1] + v[k]);
}

double robust_spread(const std::vector<double>& v, double med) {
  std::vector<double> dev;
  dev.reserve(v.size());
  for (double x : v) dev.push_back(std::abs(x - med));
  return 1.4826 * median(dev);
}

// Residue of num / den at the simple root z of den, as a continuous-time residue (see Mode).
cd residue_at(const VectorXd& num, const VectorXd& den, cd z, double ts) {
  const Index n = den.size() - 1;
  VectorXd dd(n);
  for (Index i = 0; i < n; ++i) dd(i) = den(i) * static_cast<double>(n - i);
  const cd rho = model::poly_eval(num, z) / model::poly_eval(dd, z);
  return rho / (z * ts);
}

}  // namespace

FrequencyData frequency_data(const FrfEstimate& frf, double sample_period_s, double min_coherence,
                             double min_hz, double max_hz) {
  FrequencyData d;
  d.sample_period_s = sample_period_s;
  const Index f = frf.frequency_hz.size(), m = frf.response.cols();
  if (frf.std_dev.rows() != f || frf.std_dev.cols() != m || frf.coherence.rows() != f ||
      frf.coherence.cols() != m || frf.response.rows() != f) {
    throw std::invalid_argument(
        "frequency_data: the FRF's response, coherence and std_dev "
        "must all have one row per frequency and one column per output");
  }
  // The band's lines strictly inside (0, Nyquist): an FRF's last bin may be the Nyquist
  // frequency, where a real signal's spectrum holds no phase.
  const double nyquist = 0.5 / sample_period_s;
  std::vector<Index> keep;
  for (Index k = 0; k < f; ++k) {
    const double fk = frf.frequency_hz(k);
    if (fk > 0.0 && fk < nyquist && fk >= min_hz && (max_hz <= 0.0 || fk <= max_hz)) {
      keep.push_back(k);
    }
  }
  const Index fk = static_cast<Index>(keep.size());
  d.frequency_hz.resize(fk);
  d.input = VectorXcd::Ones(fk);
  d.output.resize(fk, m);
  d.weight.setZero(fk, m);
  for (Index o = 0; o < m; ++o) {
    double largest = 0.0;
    for (Index k = 0; k < f; ++k) {
      const double s = frf.std_dev(k, o);
      if (s > 0.0 && std::isfinite(s)) largest = std::max(largest, 1.0 / s);
    }
    if (largest == 0.0) largest = 1.0;
    for (Index i = 0; i < fk; ++i) {
      const Index k = keep[static_cast<std::size_t>(i)];
      d.frequency_hz(i) = frf.frequency_hz(k);
      d.output(i, o) = frf.response(k, o);
      const double s = frf.std_dev(k, o);
      d.weight(i, o) = (s > 0.0 && std::isfinite(s)) ? 1.0 / s : largest;
      if (!(frf.coherence(k, o) >= min_coherence)) d.weight(i, o) = 0.0;
      if (!std::isfinite(std::abs(d.output(i, o)))) {
        d.output(i, o) = 0.0;
        d.weight(i, o) = 0.0;
      }
    }
  }
  return d;
}

FrequencyData record_spectra(const Eigen::Ref<const VectorXd>& u,
                             const Eigen::Ref<const MatrixXd>& y, double ts, double min_hz,
                             double max_hz) {
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    throw std::invalid_argument("record_spectra: sample period ts must be > 0 s");
  }
  if (y.rows() != u.size() || y.cols() < 1) {
    throw std::invalid_argument("record_spectra: y has " + std::to_string(y.rows()) +
                                " samples and " + std::to_string(y.cols()) + " columns, u " +
                                std::to_string(u.size()) +
                                " samples (expected as many samples, one column or more)");
  }
  if (!u.allFinite() || !y.allFinite()) {
    throw std::invalid_argument("record_spectra: non-finite samples (NaN or inf) in the data");
  }
  const double nyquist = 0.5 / ts;
  if (max_hz <= 0.0) max_hz = 0.9 * nyquist;
  if (!(min_hz >= 0.0) || !(max_hz > min_hz) || max_hz >= nyquist) {
    throw std::invalid_argument("record_spectra: band [" + std::to_string(min_hz) + ", " +
                                std::to_string(max_hz) + "] Hz: expected 0 <= min < max < " +
                                std::to_string(nyquist) + " Hz (Nyquist)");
  }
  const Index n = u.size();
  const double df = 1.0 / (static_cast<double>(n) * ts);
  const Index k0 = std::max<Index>(1, static_cast<Index>(std::ceil(min_hz / df)));
  const Index k1 =
      std::min<Index>(n / 2 - (n % 2 == 0 ? 1 : 0), static_cast<Index>(std::floor(max_hz / df)));
  if (k1 - k0 + 1 < 8) {
    throw std::invalid_argument("record_spectra: the band holds " +
                                std::to_string(std::max<Index>(0, k1 - k0 + 1)) +
                                " DFT bins of the " + std::to_string(n) +
                                "-sample record: expected 8 or more (a longer record or a wider "
                                "band)");
  }
  const Index f = k1 - k0 + 1;
  FrequencyData d;
  d.sample_period_s = ts;
  d.transient = true;
  d.frequency_hz.resize(f);
  for (Index k = 0; k < f; ++k) d.frequency_hz(k) = static_cast<double>(k0 + k) * df;
  model::RealFft fft(static_cast<int>(n));
  const auto spectrum = [&](const auto& x) {
    const double mean = x.mean();
    for (Index t = 0; t < n; ++t) fft.input()[t] = x(t) - mean;
    fft.execute();
    return Eigen::Map<const VectorXcd>(fft.output() + k0, f).eval();
  };
  d.input = spectrum(u);
  d.output.resize(f, y.cols());
  d.weight.resize(f, y.cols());
  for (Index o = 0; o < y.cols(); ++o) {
    d.output.col(o) = spectrum(y.col(o));
    const double rms = d.output.col(o).norm() / std::sqrt(static_cast<double>(f));
    d.weight.col(o).setConstant(rms > 0.0 ? 1.0 / rms : 0.0);
  }
  return d;
}

LscfFit fit_lscf(const FrequencyData& data, int order, int sk_iterations) {
  check_data(data, "fit_lscf");
  check_order(data, order, "fit_lscf");
  LscfFit fit = solve_order(data, reduced_equations(data, lag_sums(data, order), order), order);
  return sk_iterations > 0 ? refine_sk(data, std::move(fit), sk_iterations) : fit;
}

ModalFit fit_modes(const FrequencyData& data, const ModalOptions& o) {
  check_data(data, "fit_modes");
  if (o.min_order < 1 || o.max_order < o.min_order) {
    throw std::invalid_argument("fit_modes: orders " + std::to_string(o.min_order) + " .. " +
                                std::to_string(o.max_order) +
                                ": expected 1 <= min_order <= max_order");
  }
  if (o.sk_iterations < 0) {
    throw std::invalid_argument("fit_modes: sk_iterations must be >= 0 (0: plain LSCF)");
  }
  if (o.modes < 0) throw std::invalid_argument("fit_modes: modes must be >= 0 (0: automatic)");
  if (!(o.frequency_tolerance > 0.0) || !(o.damping_tolerance > 0.0) ||
      !(o.min_stable_fraction > 0.0 && o.min_stable_fraction <= 1.0) ||
      !(o.max_damping_ratio > 0.0)) {
    throw std::invalid_argument(
        "fit_modes: frequency_tolerance, damping_tolerance and "
        "max_damping_ratio must be > 0, min_stable_fraction in (0, 1]");
  }
  check_order(data, o.max_order, "fit_modes");
  const std::vector<LagSums> sums = lag_sums(data, o.max_order);
  const double f_lo = data.frequency_hz(0), f_hi = data.frequency_hz(data.frequency_hz.size() - 1);

  ModalFit out;
  out.output_names = data.output_names;
  std::vector<LscfFit> fits;
  // Orders step by 2 from min_order (a mode is a pair of poles).
  std::vector<StabilizationPole> previous;
  for (int n = o.min_order; n <= o.max_order; n += 2) {
    LscfFit fit = solve_order(data, reduced_equations(data, sums, n), n);
    if (o.sk_iterations > 0) fit = refine_sk(data, std::move(fit), o.sk_iterations);
    fits.push_back(std::move(fit));
    out.orders.push_back(n);
    const VectorXcd& ps = fits.back().poles_s;
    std::vector<StabilizationPole> current;
    for (Index k = 0; k < ps.size(); ++k) {
      const cd s = ps(k);
      if (!(s.imag() > 0.0)) continue;
      StabilizationPole p;
      p.order = n;
      p.frequency_hz = std::abs(s) / (2.0 * kPi);
      p.damping_ratio = -s.real() / std::abs(s);
      if (p.frequency_hz < f_lo || p.frequency_hz > f_hi) continue;
      double best = std::numeric_limits<double>::infinity();
      const StabilizationPole* near = nullptr;
      for (const auto& q : previous) {
        const double df = std::abs(q.frequency_hz - p.frequency_hz) / p.frequency_hz;
        if (df < best) best = df, near = &q;
      }
      if (near && best <= o.frequency_tolerance) {
        p.stable_frequency = true;
        p.stable = std::abs(near->damping_ratio - p.damping_ratio) <=
                   o.damping_tolerance * std::abs(p.damping_ratio);
      }
      current.push_back(p);
    }
    std::sort(current.begin(), current.end(),
              [](const auto& a, const auto& b) { return a.frequency_hz < b.frequency_hz; });
    out.diagram.insert(out.diagram.end(), current.begin(), current.end());
    previous = std::move(current);
  }

  // Clusters of stable physical poles, by frequency.
  std::vector<const StabilizationPole*> stable;
  for (const auto& p : out.diagram) {
    if (p.stable && p.damping_ratio > 0.0 && p.damping_ratio < o.max_damping_ratio) {
      stable.push_back(&p);
    }
  }
  std::sort(stable.begin(), stable.end(),
            [](const auto* a, const auto* b) { return a->frequency_hz < b->frequency_hz; });
  std::vector<std::vector<const StabilizationPole*>> clusters;
  for (const auto* p : stable) {
    if (clusters.empty() ||
        p->frequency_hz > clusters.back().back()->frequency_hz * (1.0 + o.frequency_tolerance)) {
      clusters.emplace_back();
    }
    clusters.back().push_back(p);
  }
  struct Candidate {
    Mode mode;
    double persistence;
  };
  std::vector<Candidate> candidates;
  for (auto& c : clusters) {
    // One pole per order: the one nearest the cluster's median frequency.
    std::vector<double> fs;
    for (const auto* p : c) fs.push_back(p->frequency_hz);
    const double fm = median(fs);
    std::vector<const StabilizationPole*> by_order;
    for (const auto* p : c) {
      auto it = std::find_if(by_order.begin(), by_order.end(),
                             [&](const auto* q) { return q->order == p->order; });
      if (it == by_order.end()) {
        by_order.push_back(p);
      } else if (std::abs(p->frequency_hz - fm) < std::abs((*it)->frequency_hz - fm)) {
        *it = p;
      }
    }
    std::sort(by_order.begin(), by_order.end(),
              [](const auto* a, const auto* b) { return a->order < b->order; });
    const int first = by_order.front()->order;
    const auto after =
        std::count_if(out.orders.begin(), out.orders.end(), [&](int n) { return n >= first; });
    const double fraction = static_cast<double>(by_order.size()) / static_cast<double>(after);
    if (by_order.size() < 3) continue;
    if (o.modes == 0 && fraction < o.min_stable_fraction) continue;
    std::vector<double> f, z;
    for (const auto* p : by_order) f.push_back(p->frequency_hz), z.push_back(p->damping_ratio);
    Candidate cand;
    Mode& m = cand.mode;
    m.frequency_hz = median(f);
    m.damping_ratio = median(z);
    m.frequency_spread_hz = robust_spread(f, m.frequency_hz);
    m.damping_spread = robust_spread(z, m.damping_ratio);
    m.stable_orders = static_cast<int>(by_order.size());
    m.first_order = first;
    m.order_used = by_order.back()->order;
    cand.persistence = static_cast<double>(by_order.size());
    candidates.push_back(std::move(cand));
  }
  if (o.modes > 0) {
    // Most persistent first, ties by frequency. std::sort with a total order, not
    // std::stable_sort: gcc 12's stable_sort buffer (operator new(nothrow), then free) trips
    // AddressSanitizer's alloc-dealloc-mismatch check.
    std::sort(candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
      return a.persistence != b.persistence ? a.persistence > b.persistence
                                            : a.mode.frequency_hz < b.mode.frequency_hz;
    });
    if (static_cast<int>(candidates.size()) < o.modes) {
      out.warnings.push_back(std::to_string(o.modes) + " modes were asked for, " +
                             std::to_string(candidates.size()) +
                             " are stable over 3 orders or more (raise max_order, or the data "
                             "do not show more)");
    } else {
      candidates.resize(static_cast<std::size_t>(o.modes));
    }
  }
  for (auto& c : candidates) {
    Mode& m = c.mode;
    const auto at = static_cast<std::size_t>(
        std::find(out.orders.begin(), out.orders.end(), m.order_used) - out.orders.begin());
    const LscfFit& fit = fits[at];
    const VectorXcd& ps = fit.poles_s;
    // The pole of that order nearest the mode.
    Index best = 0;
    double dist = std::numeric_limits<double>::infinity();
    for (Index k = 0; k < ps.size(); ++k) {
      if (!(ps(k).imag() > 0.0)) continue;
      const double dd = std::abs(std::abs(ps(k)) / (2.0 * kPi) - m.frequency_hz);
      if (dd < dist) dist = dd, best = k;
    }
    const cd z = std::exp(ps(best) * data.sample_period_s);
    m.residues.resize(data.output.cols());
    for (Index q = 0; q < data.output.cols(); ++q) {
      m.residues(q) = residue_at(fit.numerators.col(q), fit.denominator, z, data.sample_period_s);
    }
    Index big = 0;
    m.residues.cwiseAbs().maxCoeff(&big);
    const cd ref = m.residues(big);
    const VectorXcd rotated = m.residues / ref;
    m.shape = rotated.real();
    m.complexity = rotated.norm() > 0.0 ? rotated.imag().norm() / rotated.norm() : 0.0;
    out.modes.push_back(std::move(m));
  }
  std::sort(out.modes.begin(), out.modes.end(),
            [](const auto& a, const auto& b) { return a.frequency_hz < b.frequency_hz; });
  if (out.modes.empty()) {
    out.warnings.push_back(
        "no pole is stable over 3 orders or more in the band (raise "
        "max_order, widen the band, or excite the modes more)");
  }
  return out;
}

}  // namespace flexid::ident
