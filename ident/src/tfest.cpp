// tfest: a continuous transfer function fitted to an FRF by weighted nonlinear least squares,
// started from the LSCF modes.
#include "flexid/ident/tfest.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <stdexcept>

#include "ceres_support.hpp"
#include "flexid/model/polynomial.hpp"

namespace flexid::ident {
namespace {

using cd = std::complex<double>;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

constexpr double kPi = 3.14159265358979323846;

struct Layout {
  int nz = 0, integrators = 0, pairs = 0, reals = 0;
  int size() const { return nz + 1 + 2 * pairs + reals; }
  int pair(int i) const { return nz + 1 + 2 * i; }
  int real(int j) const { return nz + 1 + 2 * pairs + j; }
};

// One FRF line: w (H - N / (s^k D)) at s = j x (x = w / w_ref), real and imaginary parts, with
// the complex arithmetic written out so Ceres' jets can run through it.
struct LineResidual {
  double x, hr, hi, w;
  Layout l;
  template <typename T>
  bool operator()(T const* const* p, T* r) const {
    const T* th = p[0];
    T nr(0.0), ni(0.0);
    for (int i = 0; i <= l.nz; ++i) {  // Horner: acc = acc * j x + n_i
      const T tr = -ni * x, ti = nr * x;
      nr = tr + th[i];
      ni = ti;
    }
    T dr(1.0), di(0.0);
    const auto times = [&](const T& fr, const T& fi) {
      const T tr = dr * fr - di * fi, ti = dr * fi + di * fr;
      dr = tr;
      di = ti;
    };
    for (int k = 0; k < l.integrators; ++k) times(T(0.0), T(x));
    for (int i = 0; i < l.pairs; ++i) {
      const T om = exp(th[l.pair(i)]), zeta = th[l.pair(i) + 1];
      times(om * om - x * x, 2.0 * zeta * om * x);
    }
    for (int j = 0; j < l.reals; ++j) times(th[l.real(j)], T(x));
    const T d2 = dr * dr + di * di;
    r[0] = w * (hr - (nr * dr + ni * di) / d2);
    r[1] = w * (hi - (ni * dr - nr * di) / d2);
    return true;
  }
};

// s^k D(s) at s = j x for the layout's denominator parameters.
cd denominator_at(const Layout& l, const VectorXd& th, double x) {
  cd d = std::pow(cd(0.0, x), l.integrators);
  for (int i = 0; i < l.pairs; ++i) {
    const double om = std::exp(th(l.pair(i))), zeta = th(l.pair(i) + 1);
    d *= cd(om * om - x * x, 2.0 * zeta * om * x);
  }
  for (int j = 0; j < l.reals; ++j) d *= cd(th(l.real(j)), x);
  return d;
}

}  // namespace

TfestFit fit_tfest(const FrequencyData& data, const TfestOptions& o) {
  if (o.poles < 1 || o.zeros < 0 || o.integrators < 0) {
    throw std::invalid_argument("fit_tfest: poles " + std::to_string(o.poles) + ", zeros " +
                                std::to_string(o.zeros) + ", integrators " +
                                std::to_string(o.integrators) +
                                ": expected poles >= 1, zeros >= 0, integrators >= 0");
  }
  if (o.zeros > o.poles + o.integrators) {
    throw std::invalid_argument("fit_tfest: " + std::to_string(o.zeros) + " zeros and " +
                                std::to_string(o.poles + o.integrators) +
                                " poles: expected zeros <= poles + integrators (a proper model)");
  }
  if (o.output < 0 || o.output >= data.output.cols()) {
    throw std::invalid_argument("fit_tfest: output " + std::to_string(o.output) +
                                ": expected 0 .. " + std::to_string(data.output.cols() - 1));
  }
  if (o.max_iterations < 1) throw std::invalid_argument("fit_tfest: max_iterations must be >= 1");
  FrequencyData one = data;
  one.output = data.output.col(o.output);
  one.weight = data.weight.col(o.output);
  if (one.output_names.size() > static_cast<std::size_t>(o.output)) {
    one.output_names = {data.output_names[static_cast<std::size_t>(o.output)]};
  }
  std::vector<Index> lines;
  for (Index k = 0; k < one.frequency_hz.size(); ++k) {
    if (one.weight(k, 0) > 0.0) lines.push_back(k);
  }
  Layout l;
  l.nz = o.zeros;
  l.integrators = o.integrators;
  l.pairs = o.poles / 2;
  l.reals = o.poles % 2;
  const Index f = static_cast<Index>(lines.size());
  if (2 * f <= l.size()) {
    throw std::invalid_argument("fit_tfest: " + std::to_string(f) + " weighted lines for " +
                                std::to_string(l.size()) +
                                " parameters: expected more than half as many lines");
  }
  const double f_lo = one.frequency_hz(lines.front()), f_hi = one.frequency_hz(lines.back());
  const double w_ref = 2.0 * kPi * f_hi;

  TfestFit out;
  // The start: the most persistent LSCF modes as the pairs, of s^k H (the integrators taken
  // out: a double integrator's 40 dB/decade slope would otherwise dwarf the resonances).
  ModalOptions mo = o.start;
  mo.modes = 0;
  // The diagram needs orders well above the pairs sought (computational poles take the noise
  // and the modes out of band), not the 40 a modal survey uses: 4 per pair + 8.
  if (mo.max_order <= 0) mo.max_order = std::max(12, 4 * (o.poles / 2) + 8);
  FrequencyData flat = one;
  for (Index k = 0; k < flat.frequency_hz.size(); ++k) {
    const cd sk = std::pow(cd(0.0, 2.0 * kPi * flat.frequency_hz(k)), o.integrators);
    flat.output(k, 0) *= sk;
    flat.weight(k, 0) /= std::abs(sk);
  }
  const ModalFit modal = fit_modes(flat, mo);
  std::vector<Mode> modes = modal.modes;
  // Most persistent first, ties by frequency (std::sort with a total order: see fit_modes on
  // std::stable_sort under AddressSanitizer).
  std::sort(modes.begin(), modes.end(), [](const auto& a, const auto& b) {
    return a.stable_orders != b.stable_orders ? a.stable_orders > b.stable_orders
                                              : a.frequency_hz < b.frequency_hz;
  });
  if (static_cast<int>(modes.size()) > l.pairs) modes.resize(static_cast<std::size_t>(l.pairs));
  const int found = static_cast<int>(modes.size());
  std::sort(modes.begin(), modes.end(),
            [](const auto& a, const auto& b) { return a.frequency_hz < b.frequency_hz; });
  // Fewer stable modes than pairs: the most prominent peaks of |s^k H| that are not modes yet
  // (prominence: |H| over the geometric mean of |H| at 0.8 f and 1.25 f).
  std::vector<std::pair<double, double>> starts;  // (frequency, damping)
  for (const auto& m : modes) starts.push_back({m.frequency_hz, m.damping_ratio});
  if (static_cast<int>(starts.size()) < l.pairs) {
    const auto mag_at = [&](double fq) {
      Index best = lines.front();
      for (Index k : lines) {
        if (std::abs(flat.frequency_hz(k) - fq) < std::abs(flat.frequency_hz(best) - fq)) best = k;
      }
      return std::abs(flat.output(best, 0));
    };
    std::vector<std::pair<double, double>> peaks;  // (prominence, frequency)
    for (std::size_t i = 1; i + 1 < lines.size(); ++i) {
      const double m0 = std::abs(flat.output(lines[i - 1], 0)),
                   m1 = std::abs(flat.output(lines[i], 0)),
                   m2 = std::abs(flat.output(lines[i + 1], 0));
      if (!(m1 > m0 && m1 >= m2)) continue;
      const double fq = flat.frequency_hz(lines[i]);
      peaks.push_back({m1 / std::sqrt(mag_at(0.8 * fq) * mag_at(1.25 * fq)), fq});
    }
    std::sort(peaks.begin(), peaks.end(), [](auto& a, auto& b) { return a.first > b.first; });
    for (const auto& [prominence, fq] : peaks) {
      if (static_cast<int>(starts.size()) >= l.pairs) break;
      const bool taken = std::any_of(starts.begin(), starts.end(),
                                     [&](auto& st) { return std::abs(st.first / fq - 1.0) < 0.1; });
      if (!taken) starts.push_back({fq, 0.02});
    }
  }
  const int peaks_used = static_cast<int>(starts.size()) - found;
  std::sort(starts.begin(), starts.end());
  VectorXd th = VectorXd::Zero(l.size());
  for (int i = 0; i < l.pairs; ++i) {
    double fi = 0.0, zi = 0.05;
    if (i < static_cast<int>(starts.size())) {
      fi = starts[static_cast<std::size_t>(i)].first;
      zi = starts[static_cast<std::size_t>(i)].second;
    } else {  // log-evenly over the band
      const int n = static_cast<int>(starts.size());
      fi = f_lo * std::pow(f_hi / f_lo, (i - n + 1.0) / (l.pairs - n + 1.0));
    }
    th(l.pair(i)) = std::log(2.0 * kPi * fi / w_ref);
    th(l.pair(i) + 1) = zi;
  }
  for (int j = 0; j < l.reals; ++j) th(l.real(j)) = 1.0;
  out.start = "LSCF: " + std::to_string(found) + " of " + std::to_string(l.pairs) +
              " pole pairs from stable modes" +
              (peaks_used > 0 ? ", " + std::to_string(peaks_used) + " from peaks of |H|" : "") +
              (found + peaks_used < l.pairs ? " (the rest spread over the band)" : "");
  if (found < l.pairs) {
    out.warnings.push_back(
        std::to_string(l.pairs) +
        " pole pairs asked for, the stabilization "
        "diagram shows " +
        std::to_string(found) + " modes: " + std::to_string(peaks_used) +
        " started at peaks of |H|" +
        (found + peaks_used < l.pairs ? ", the rest log-evenly over the band" : ""));
  }
  // The numerator for that denominator: linear least squares.
  {
    MatrixXd a(2 * f, l.nz + 1);
    VectorXd b(2 * f);
    for (Index r = 0; r < f; ++r) {
      const Index k = lines[static_cast<std::size_t>(r)];
      const double x = 2.0 * kPi * one.frequency_hz(k) / w_ref, w = one.weight(k, 0);
      const cd d = denominator_at(l, th, x);
      for (int i = 0; i <= l.nz; ++i) {
        const cd c = w * std::pow(cd(0.0, x), l.nz - i) / d;
        a(2 * r, i) = c.real();
        a(2 * r + 1, i) = c.imag();
      }
      const cd h = w * one.output(k, 0);
      b(2 * r) = h.real();
      b(2 * r + 1) = h.imag();
    }
    th.head(l.nz + 1) = a.colPivHouseholderQr().solve(b);
  }

  ceres::Problem problem;
  for (Index r = 0; r < f; ++r) {
    const Index k = lines[static_cast<std::size_t>(r)];
    auto* cost = new ceres::DynamicAutoDiffCostFunction<LineResidual, 8>(
        new LineResidual{2.0 * kPi * one.frequency_hz(k) / w_ref, one.output(k, 0).real(),
                         one.output(k, 0).imag(), one.weight(k, 0), l});
    cost->AddParameterBlock(l.size());
    cost->SetNumResiduals(2);
    problem.AddResidualBlock(cost, nullptr, th.data());
  }
  ceres::Solver::Options so = detail::dense_lm_options(o.max_iterations, 1e-12, 1e-12, 1e-14);
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  out.report.method = "tfest (frequency-domain NLS, LM)";
  out.report.structure = std::to_string(o.poles + o.integrators) + " poles (" +
                         std::to_string(o.integrators) + " at s = 0), " + std::to_string(o.zeros) +
                         " zeros";
  out.report.termination =
      detail::termination_from_ceres(summary.termination_type, summary.message);
  out.report.message = summary.message;
  out.report.iterations = static_cast<int>(summary.iterations.size()) - 1;
  out.report.initial_cost = summary.initial_cost;
  out.report.final_cost = summary.final_cost;
  out.report.samples = static_cast<int>(f);
  out.report.parameters = l.size();

  // Covariance: sigma^2 (J'J)^-1 with sigma^2 the residual variance.
  {
    double cost = 0.0;
    ceres::CRSMatrix crs;
    problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, &crs);
    MatrixXd j = MatrixXd::Zero(crs.num_rows, crs.num_cols);
    for (int r = 0; r < crs.num_rows; ++r) {
      for (int c = crs.rows[r]; c < crs.rows[r + 1]; ++c) j(r, crs.cols[c]) = crs.values[c];
    }
    const double sigma2 = 2.0 * cost / std::max(1.0, static_cast<double>(2 * f - l.size()));
    Eigen::JacobiSVD<MatrixXd> svd(j, Eigen::ComputeThinV);
    const VectorXd sv = svd.singularValues();
    const double tol = sv(0) * 1e-12 * static_cast<double>(j.cols());
    out.parameter_std.resize(l.size());
    for (int p = 0; p < l.size(); ++p) {
      double v = 0.0;
      bool singular = false;
      for (int q = 0; q < sv.size(); ++q) {
        const double vq = svd.matrixV()(p, q);
        if (sv(q) <= tol) {
          if (std::abs(vq) > 1e-9) singular = true;
          continue;
        }
        v += vq * vq / (sv(q) * sv(q));
      }
      out.parameter_std(p) =
          singular ? std::numeric_limits<double>::infinity() : std::sqrt(sigma2 * v);
    }
  }
  out.parameters = th;
  for (int i = 0; i <= l.nz; ++i) out.parameter_names.push_back("n" + std::to_string(i));
  for (int i = 0; i < l.pairs; ++i) {
    out.parameter_names.push_back("log_w" + std::to_string(i + 1));
    out.parameter_names.push_back("zeta" + std::to_string(i + 1));
  }
  for (int j = 0; j < l.reals; ++j) out.parameter_names.push_back("p" + std::to_string(j + 1));

  // The model in s: monic denominator, numerator rescaled (see the header).
  const int order = o.poles + o.integrators;
  VectorXd den = VectorXd::Ones(1);
  std::vector<cd> poles;
  for (int k = 0; k < l.integrators; ++k) {
    den = model::poly_mul(den, (VectorXd(2) << 1.0, 0.0).finished());
    poles.push_back(0.0);
  }
  for (int i = 0; i < l.pairs; ++i) {
    const double wn = std::exp(th(l.pair(i))) * w_ref, zeta = th(l.pair(i) + 1);
    den = model::poly_mul(den, (VectorXd(3) << 1.0, 2.0 * zeta * wn, wn * wn).finished());
    const cd disc = std::sqrt(cd(zeta * zeta - 1.0, 0.0));
    poles.push_back(wn * (-zeta + disc));
    poles.push_back(wn * (-zeta - disc));
    out.frequency_hz.push_back(wn / (2.0 * kPi));
    out.damping_ratio.push_back(zeta);
    out.frequency_std_hz.push_back(wn / (2.0 * kPi) * out.parameter_std(l.pair(i)));
    out.damping_std.push_back(out.parameter_std(l.pair(i) + 1));
    if (zeta <= 0.0) {
      out.warnings.push_back("pole pair at " + std::to_string(wn / (2.0 * kPi)) +
                             " Hz has damping " + std::to_string(zeta) + " <= 0 (unstable)");
    }
  }
  for (int j = 0; j < l.reals; ++j) {
    const double p = th(l.real(j)) * w_ref;
    den = model::poly_mul(den, (VectorXd(2) << 1.0, p).finished());
    poles.push_back(-p);
    if (p <= 0.0) out.warnings.push_back("real pole at s = " + std::to_string(-p) + " (unstable)");
  }
  VectorXd num(l.nz + 1);
  for (int i = 0; i <= l.nz; ++i) {
    num(i) = th(i) * std::pow(w_ref, static_cast<double>(order - (l.nz - i)));
  }
  out.tf.num = num;
  out.tf.den = den;
  out.tf.sample_period_s = 0.0;
  out.poles = Eigen::Map<const Eigen::VectorXcd>(poles.data(), static_cast<Index>(poles.size()));
  out.zeros = model::poly_roots(num);
  // Sorted pairs for reports.
  std::vector<std::size_t> idx(out.frequency_hz.size());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::sort(idx.begin(), idx.end(),
            [&](auto a, auto b) { return out.frequency_hz[a] < out.frequency_hz[b]; });
  const auto reorder = [&](std::vector<double>& v) {
    std::vector<double> r;
    for (auto i : idx) r.push_back(v[i]);
    v = r;
  };
  reorder(out.frequency_hz);
  reorder(out.damping_ratio);
  reorder(out.frequency_std_hz);
  reorder(out.damping_std);

  double err = 0.0, ref = 0.0;
  for (Index r = 0; r < f; ++r) {
    const Index k = lines[static_cast<std::size_t>(r)];
    const double w = one.weight(k, 0);
    const cd g = out.tf.evaluate(cd(0.0, 2.0 * kPi * one.frequency_hz(k)));
    err += w * w * std::norm(one.output(k, 0) - g);
    ref += w * w * std::norm(one.output(k, 0));
  }
  out.fit_percent = ref > 0.0 ? 100.0 * (1.0 - std::sqrt(err / ref)) : 0.0;
  return out;
}

datasets::ModelFile tfest_model_file(const TfestFit& fit, const std::string& input,
                                     const std::string& output) {
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kStateSpace;
  f.method = "tfest";
  f.structure = "continuous transfer function, " + fit.report.structure;
  f.sample_period_s = 0.0;
  f.inputs = {input};
  f.outputs = {output};
  f.state_space = model::balance(model::LinearModel::from_transfer_function(fit.tf));
  f.state_space.input_names = {input};
  f.state_space.output_names = {datasets::channel_of_column(output)};
  for (int i = 0; i < f.state_space.states(); ++i) {
    f.state_space.state_names.push_back("x" + std::to_string(i + 1));
  }
  f.fit_percent = fit.fit_percent;
  f.fit_kind = "frequency response (weighted by 1/sigma)";
  f.fit_data = "estimation";
  f.warnings = fit.warnings;
  f.estimate.names = fit.parameter_names;
  f.estimate.values = fit.parameters;
  f.estimate.standard_deviations = fit.parameter_std;
  auto& d = f.details;
  const auto row = [](const std::vector<double>& v) {
    return Eigen::MatrixXd(
        Eigen::Map<const Eigen::RowVectorXd>(v.data(), static_cast<Index>(v.size())));
  };
  d.emplace_back("termination", to_string(fit.report.termination));
  d.emplace_back("iterations", static_cast<double>(fit.report.iterations));
  d.emplace_back("start", fit.start);
  d.emplace_back("num", Eigen::MatrixXd(fit.tf.num.transpose()));
  d.emplace_back("den", Eigen::MatrixXd(fit.tf.den.transpose()));
  d.emplace_back("poles", datasets::complex_rows(fit.poles));
  d.emplace_back("zeros", datasets::complex_rows(fit.zeros));
  d.emplace_back("mode_frequency_hz", row(fit.frequency_hz));
  d.emplace_back("mode_frequency_std_hz", row(fit.frequency_std_hz));
  d.emplace_back("mode_damping_ratio", row(fit.damping_ratio));
  d.emplace_back("mode_damping_std", row(fit.damping_std));
  return f;
}

}  // namespace flexid::ident
