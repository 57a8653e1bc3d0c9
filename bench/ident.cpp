// Identification speed: RLS updates (the 1 kHz loop's budget is 1 ms) and ARMAX(6,6,4,1) by the
// prediction-error method (seed ch. 5 structure).
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "flexid/ident/frf.hpp"
#include "flexid/ident/grey_box.hpp"
#include "flexid/ident/grey_box_zoh.hpp"
#include "flexid/ident/live_rls.hpp"
#include "flexid/ident/modal.hpp"
#include "flexid/ident/pem.hpp"
#include "flexid/ident/rls.hpp"
#include "flexid/ident/subspace.hpp"
#include "flexid/ident/tfest.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/params.hpp"
#include "flexid/model/polynomial.hpp"
#include "pem_internal.hpp"  // detail::gram_update (ident/src is on this target's path)

namespace {

using namespace flexid;

// The update alone: regressors and outputs precomputed (4096 samples, cycled), so that the
// two transcendental calls that made them (~30 ns) are not timed with it.
void BM_RlsStructured3x7(benchmark::State& state) {
  ident::GreyBoxRls rls;
  constexpr int kSamples = 4096;
  std::vector<Eigen::Matrix<double, 7, 1>> phi(kSamples);
  std::vector<Eigen::Vector3d> y(kSamples);
  for (int t = 0; t < kSamples; ++t) {
    const double s = std::sin(1e-3 * t), c = std::cos(0.7 * t);
    phi[t] << s, c, s * c, 0.5 * s, c - s, 1.0, (t & 1) ? 1.0 : -1.0;
    y[t] << s + c, c - 2.0 * s, 0.3 * s;
  }
  long t = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(rls.update(phi[t & (kSamples - 1)], y[t & (kSamples - 1)]));
    ++t;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RlsStructured3x7);

// The live default: the ZOH-exact discrete grey-box regression, regressor built from q_k, q_k-1,
// tau_k, tau_k-1 and one Rls<8, 3> update (what LiveRls::push does per sample).
void BM_RlsZohGreyBox3x8(benchmark::State& state) {
  ident::ZohGreyBoxOptions o;
  o.rls.initial_covariance = 1e14;
  ident::ZohGreyBoxRls rls(o.rls);
  Eigen::Vector3d q(0.0, 0.0, 0.0), qp = q, qn;
  double tau_prev = 0.0;
  long t = 0;
  for (auto _ : state) {
    const double tau = std::sin(0.37 * t) + ((t / 20) & 1 ? 0.5 : -0.5);
    qn << q(0) + 1e-3 * std::sin(1e-3 * t), 1e-3 * std::cos(0.05 * t), 1e-2 * std::sin(0.2 * t);
    const ident::ZohGreyBoxRegressor phi =
        ident::zoh_grey_box_regressor(q, qp, tau, tau_prev, 1e-3, o);
    benchmark::DoNotOptimize(rls.update(phi, ident::zoh_grey_box_output(qn, q)));
    qp = q;
    q = qn;
    tau_prev = tau;
    ++t;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RlsZohGreyBox3x8);

// The whole per-sample cost of the live estimator in the rig's writer thread: gauge -> w
// reconstruction, 50 Hz prefilter, the Rls<8, 3> update and the recursive-IV sums.
// Arg: 1 with the IV (default), 0 least squares only.
void BM_LiveRlsPush(benchmark::State& state) {
  ident::LiveRlsOptions o;
  o.instrument_delay = state.range(0) ? 3 : 0;
  ident::LiveRls live(model::preset("ist-rig"), 1e-3, o);
  long t = 0;
  for (auto _ : state) {
    const double theta = 0.005 * std::sin(2e-3 * t) + ((t / 20) & 1 ? 1e-3 : -1e-3);
    const std::array<double, 3> kappa = {0.1 * std::sin(0.049 * t), 0.05 * std::sin(0.23 * t),
                                         0.02 * std::cos(0.05 * t)};
    live.push(theta, kappa, 0.1 * std::sin(0.37 * t));
    ++t;
  }
  benchmark::DoNotOptimize(live.updates());
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_LiveRlsPush)->Arg(1)->Arg(0);

void BM_RlsArx16(benchmark::State& state) {
  ident::Rls<16, 1> rls;
  Eigen::Matrix<double, 16, 1> phi = Eigen::Matrix<double, 16, 1>::Zero();
  Eigen::Matrix<double, 1, 1> y;
  long t = 0;
  for (auto _ : state) {
    // Shift register of past outputs/inputs, like an ARX(8,8) regressor.
    for (int i = 7; i > 0; --i) {
      phi(i) = phi(i - 1);
      phi(8 + i) = phi(8 + i - 1);
    }
    phi(8) = std::sin(0.37 * t) + std::cos(1.1 * t);
    phi(0) = -0.5 * phi(1) + phi(9);
    y(0) = -phi(0) * 0.9 + phi(8);
    benchmark::DoNotOptimize(rls.update(phi, y));
    ++t;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RlsArx16);

void BM_RlsDynamicArx16(benchmark::State& state) {
  ident::RlsXd rls(16, 1);
  Eigen::VectorXd phi = Eigen::VectorXd::Zero(16), y(1);
  long t = 0;
  for (auto _ : state) {
    phi(t % 16) = std::sin(0.37 * t) + std::cos(1.1 * t);
    y(0) = phi.sum();
    benchmark::DoNotOptimize(rls.update(phi, y));
    ++t;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RlsDynamicArx16);

struct ArmaxData {
  Eigen::VectorXd u, y;
};

ArmaxData armax_6641_data(int n) {
  // Flexible-arm-like ARMAX(6,6,4,1): three resonant pole pairs, a noise model with two pairs.
  const auto pairs = [](std::initializer_list<std::pair<double, double>> ma) {
    Eigen::VectorXcd r(2 * ma.size());
    int k = 0;
    for (auto [m, a] : ma) {
      r(k++) = std::polar(m, a);
      r(k++) = std::polar(m, -a);
    }
    return model::poly_from_roots(r);
  };
  const Eigen::VectorXd a = pairs({{0.95, 0.3}, {0.9, 0.9}, {0.8, 1.8}});
  const Eigen::VectorXd c = pairs({{0.6, 0.5}, {0.5, 2.2}});
  Eigen::VectorXd b(7);
  b << 0.0, 0.5, -0.3, 0.25, 0.1, -0.05, 0.02;
  std::mt19937_64 g(1);
  std::normal_distribution<double> nd(0.0, 0.05);
  ArmaxData d{Eigen::VectorXd(n), Eigen::VectorXd(n)};
  Eigen::VectorXd e(n);
  for (int i = 0; i < n; ++i) {
    d.u(i) = (g() & 1u) ? 1.0 : -1.0;
    e(i) = nd(g);
  }
  d.y = ident::filter(b, a, d.u) + ident::filter(c, a, e);
  return d;
}

void BM_Armax6641(benchmark::State& state) {
  const ArmaxData d = armax_6641_data(static_cast<int>(state.range(0)));
  ident::ArmaxOptions o;
  o.na = 6;
  o.nb = 6;
  o.nc = 4;
  o.nk = 1;
  int iterations = 0;
  bool converged = true;
  for (auto _ : state) {
    const ident::ArmaxFit fit = ident::fit_armax(d.u, d.y, 1e-3, o);
    iterations = fit.report.iterations;
    converged = converged && fit.report.termination == ident::Termination::kConverged;
    benchmark::DoNotOptimize(fit.model.a.data());
  }
  state.counters["lm_iterations"] = iterations;
  state.counters["converged"] = converged ? 1 : 0;
}
BENCHMARK(BM_Armax6641)->Arg(1024)->Arg(64000)->Unit(benchmark::kMillisecond);

// ARX(6,6) least squares on the same data (issue 16: numpy lstsq takes 9.6 ms at 64 k).
// Second argument 0: without the report's residual tests (the least-squares solve and the fit's
// prediction and simulation only).
void BM_Arx66(benchmark::State& state) {
  const ArmaxData d = armax_6641_data(static_cast<int>(state.range(0)));
  ident::ArxOptions o;
  o.na = 6;
  o.nb = 6;
  o.nk = 1;
  o.residual_tests = state.range(1) != 0;
  for (auto _ : state) {
    const ident::ArxFit fit = ident::fit_arx(d.u, d.y, 1e-3, o);
    benchmark::DoNotOptimize(fit.model.a.data());
  }
}
BENCHMARK(BM_Arx66)->Args({64000, 1})->Args({64000, 0})->Unit(benchmark::kMillisecond);

// G += J^T J on one 2048-row chunk of the prediction-error normal equations, d columns (16: an
// ARMAX(6,6,4) linearization; 40: the Hannan-Rissanen ARX(20,20)). Arg 1: the blocked kernel
// ident uses (its AVX2 + FMA clone where the CPU has them); arg 0: Eigen's rankUpdate, the
// baseline, in the same run.
void BM_GramChunk(benchmark::State& state) {
  const Eigen::Index d = state.range(0), m = 2048;
  const Eigen::MatrixXd j = Eigen::MatrixXd::Random(m, d);
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(d, d);
  for (auto _ : state) {
    if (state.range(1)) {
      flexid::ident::detail::gram_update(j, g);
    } else {
      g.selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
    }
    benchmark::DoNotOptimize(g.data());
  }
}
BENCHMARK(BM_GramChunk)->Args({16, 0})->Args({16, 1})->Args({40, 0})->Args({40, 1});

// Frequency response of a 1 M-sample log (issue 17: target < 100 ms), white torque through a
// lightly damped mode: Welch H1 with the default eight 50 %-overlapping Hann segments (233 k
// samples each, a non-power-of-2 FFTW size), and with 16 384-sample segments (127 averages).
void BM_EstimateFrf1M(benchmark::State& state) {
  const Eigen::Index n = 1 << 20;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::VectorXd u(n);
  Eigen::MatrixXd y = Eigen::MatrixXd::Zero(n, 1);
  for (auto& v : u) v = g(rng);
  const double r = 0.999, c = 2 * r * std::cos(2 * 3.14159265358979 * 8e-3);
  for (Eigen::Index t = 2; t < n; ++t) y(t, 0) = c * y(t - 1, 0) - r * r * y(t - 2, 0) + u(t - 1);
  ident::FrfOptions o;
  o.segment_length = static_cast<int>(state.range(0));
  for (auto _ : state) {
    const ident::FrfEstimate e = ident::estimate_frf(u, y, 1e-3, o);
    benchmark::DoNotOptimize(e.response.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(n) * state.iterations());
}
BENCHMARK(BM_EstimateFrf1M)->Arg(0)->Arg(16384)->Unit(benchmark::kMillisecond);

// A 1 M-sample log through a lightly damped mode, for the FRF estimators.
struct ModeLog {
  Eigen::VectorXd u;
  Eigen::MatrixXd y;
};
ModeLog mode_log(Eigen::Index n) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  ModeLog d{Eigen::VectorXd(n), Eigen::MatrixXd::Zero(n, 1)};
  for (auto& v : d.u) v = g(rng);
  const double r = 0.999, c = 2 * r * std::cos(2 * 3.14159265358979 * 8e-3);
  for (Eigen::Index t = 2; t < n; ++t) {
    d.y(t, 0) = c * d.y(t - 1, 0) - r * r * d.y(t - 2, 0) + d.u(t - 1) + 0.01 * g(rng);
  }
  return d;
}

// The local polynomial (0) and local rational (1) FRF of a 20 s and a 1 M-sample log: one
// small complex least-squares problem per bin.
void BM_EstimateFrfLocal(benchmark::State& state) {
  const ModeLog d = mode_log(state.range(1));
  ident::FrfOptions o;
  o.method =
      state.range(0) == 0 ? ident::FrfMethod::kLocalPolynomial : ident::FrfMethod::kLocalRational;
  for (auto _ : state) {
    const ident::FrfEstimate e = ident::estimate_frf(d.u, d.y, 1e-3, o);
    benchmark::DoNotOptimize(e.response.data());
  }
  state.SetItemsProcessed(state.range(1) * state.iterations());
}
BENCHMARK(BM_EstimateFrfLocal)
    ->Args({0, 20000})
    ->Args({1, 20000})
    ->Args({0, 1 << 20})
    ->Args({1, 1 << 20})
    ->Unit(benchmark::kMillisecond);

// The IST rig's linear model (4 elements), 20 s of PRBS torque, hub and three gauges: the
// record's spectra over 1-60 Hz (1 180 lines) and LSCF at orders 2 .. 40 with 5
// Sanathanan-Koerner passes each (frf --modes' default).
void BM_FitModes(benchmark::State& state) {
  using model::OutputChannel;
  const model::LinearModel g =
      model::c2d(model::FlexibleLinkModel(model::preset("ist-rig"), 4)
                     .state_space({OutputChannel::kHub, OutputChannel::kGauge1,
                                   OutputChannel::kGauge2, OutputChannel::kGauge3}),
                 1e-3);
  const int n = 20000;
  std::mt19937_64 rng(11);
  Eigen::VectorXd u(n);
  for (int t = 0; t < n; ++t) u(t) = (t % 5 == 0 ? ((rng() & 1) ? 0.02 : -0.02) : u(t - 1));
  Eigen::MatrixXd y(n, 4);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(g.a().rows());
  std::normal_distribution<double> noise(0.0, 1e-3);
  for (int t = 0; t < n; ++t) {
    y.row(t) = (g.c() * x).transpose();
    for (int j = 1; j < 4; ++j) y(t, j) += noise(rng);
    x = g.a() * x + g.b() * u(t);
  }
  ident::ModalOptions o;
  o.max_order = static_cast<int>(state.range(0));
  for (auto _ : state) {
    const ident::FrequencyData d = ident::record_spectra(u, y, 1e-3, 1.0, 60.0);
    const ident::ModalFit fit = ident::fit_modes(d, o);
    benchmark::DoNotOptimize(fit.modes.data());
  }
}
BENCHMARK(BM_FitModes)->Arg(40)->Arg(20)->Unit(benchmark::kMillisecond);

// tfest on 500 FRF lines (issue 17: target < 50 ms): two modes, 4 poles and 2 zeros, from the
// exact response with 2 % noise, start included.
void BM_FitTfest500Lines(benchmark::State& state) {
  const auto block = [](double f_hz, double zeta) {
    const double w = 2 * 3.14159265358979 * f_hz;
    Eigen::Matrix2d a;
    a << 0.0, 1.0, -w * w, -2.0 * zeta * w;
    return a;
  };
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(4, 4);
  a.topLeftCorner(2, 2) = block(6.0, 0.02);
  a.bottomRightCorner(2, 2) = block(31.0, 0.04);
  Eigen::MatrixXd b(4, 1), c(1, 4);
  b << 0.0, 1.0, 0.0, 1.0;
  c << 1.0, 0.0, 2.0, 0.0;
  const model::LinearModel sys(a, b, c, Eigen::MatrixXd::Zero(1, 1));
  ident::FrequencyData d;
  d.sample_period_s = 1e-3;
  d.frequency_hz = Eigen::VectorXd::LinSpaced(500, 0.5, 80.0);
  d.input = Eigen::VectorXcd::Ones(500);
  d.output.resize(500, 1);
  d.weight.resize(500, 1);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> e(0.0, 1.0);
  for (int k = 0; k < 500; ++k) {
    const std::complex<double> h =
        sys.frequency_response(2 * 3.14159265358979 * d.frequency_hz(k))(0, 0);
    const double sigma = 0.02 * std::abs(h);
    d.output(k, 0) = h + sigma / std::sqrt(2.0) * std::complex<double>(e(rng), e(rng));
    d.weight(k, 0) = 1.0 / sigma;
  }
  ident::TfestOptions o;
  o.poles = 4;
  o.zeros = 2;
  for (auto _ : state) {
    const ident::TfestFit fit = ident::fit_tfest(d, o);
    benchmark::DoNotOptimize(fit.tf.den.data());
  }
}
BENCHMARK(BM_FitTfest500Lines)->Unit(benchmark::kMillisecond);

// n4sid on 64 k samples, one input, five outputs (issue 17: target < 200 ms), order 6.
void BM_FitN4sid64k(benchmark::State& state) {
  using model::OutputChannel;
  const model::LinearModel g =
      model::c2d(model::FlexibleLinkModel(model::preset("ist-rig"), 2)
                     .state_space({OutputChannel::kTip, OutputChannel::kHub, OutputChannel::kGauge1,
                                   OutputChannel::kGauge2, OutputChannel::kGauge3}),
                 1e-3);
  const int n = 64000;
  std::mt19937_64 rng(13);
  std::normal_distribution<double> noise(0.0, 1.0);
  Eigen::MatrixXd u(n, 1);
  for (int t = 0; t < n; ++t) u(t, 0) = (t % 3 == 0 ? ((rng() & 1) ? 0.05 : -0.05) : u(t - 1, 0));
  Eigen::MatrixXd y(n, 5);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(g.a().rows());
  for (int t = 0; t < n; ++t) {
    y.row(t) = (g.c() * x + g.d() * u(t, 0)).transpose();
    x = g.a() * x + g.b() * u(t, 0);
  }
  for (int j = 0; j < 5; ++j) {
    const double rms = y.col(j).norm() / std::sqrt(static_cast<double>(n));
    for (int t = 0; t < n; ++t) y(t, j) += 0.01 * rms * noise(rng);
  }
  ident::N4sidOptions o;
  o.order = 6;
  o.horizon = static_cast<int>(state.range(0));
  for (auto _ : state) {
    const ident::N4sidFit fit = ident::fit_n4sid(u, y, 1e-3, o);
    benchmark::DoNotOptimize(fit.A.data());
  }
}
BENCHMARK(BM_FitN4sid64k)->Arg(0)->Arg(10)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
