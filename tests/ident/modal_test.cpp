// Modal parameters against closed forms: the poles and residues of a known sampled system
// recovered exactly from its own noise-free record and from its exact FRF, the IST rig's first
// two modes from a 20 s PRBS log with encoder quantization and gauge noise (issue 17's
// acceptance: 0.5 % in frequency, 10 % in damping), and a stabilization diagram whose
// noise-fitting poles do not persist.
#include "flexid/ident/modal.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <functional>
#include <iostream>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/lsim.hpp"
#include "flexid/model/params.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

using cd = std::complex<double>;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using sim::gaussian;
using sim::random_binary;

constexpr double kPi = 3.14159265358979323846;
constexpr double kTs = 1e-3;

// sim::two_modes_continuous, ZOH-sampled.
model::LinearModel two_modes() { return model::c2d(sim::two_modes_continuous(), kTs); }

// Exact residues of C (zI - A)^-1 B at each eigenvalue z_r: (C v_r)(w_r B), as continuous
// residues rho / (z_r Ts) (see Mode::residues).
struct ExactMode {
  double f_hz, zeta;
  Eigen::VectorXcd residue;
};
std::vector<ExactMode> exact_modes(const model::LinearModel& g) {
  Eigen::EigenSolver<MatrixXd> es(g.a());
  const Eigen::MatrixXcd v = es.eigenvectors(), w = v.inverse();
  std::vector<ExactMode> out;
  for (Eigen::Index r = 0; r < v.cols(); ++r) {
    const cd z = es.eigenvalues()(r);
    const cd s = std::log(z) / kTs;
    if (!(s.imag() > 0)) continue;
    const Eigen::VectorXcd rho = (g.c().cast<cd>() * v.col(r)) * (w.row(r) * g.b().cast<cd>())(0);
    out.push_back({std::abs(s) / (2 * kPi), -s.real() / std::abs(s), rho / (z * kTs)});
  }
  std::sort(out.begin(), out.end(), [](auto& x, auto& y) { return x.f_hz < y.f_hz; });
  return out;
}

TEST(FitModes, RecoversPolesAndResiduesExactlyFromANoiseFreeRecordWithItsTransient) {
  const model::LinearModel g = two_modes();
  const VectorXd u = random_binary(8000, 1.0, 3, 4);
  // The record starts and ends mid-response: the transient term absorbs both ends exactly.
  const MatrixXd y = model::lsim(g, u).y;
  const FrequencyData d = record_spectra(u, y, kTs, 0.5, 100.0);
  EXPECT_TRUE(d.transient);
  ModalOptions o;
  o.max_order = 12;
  const ModalFit fit = fit_modes(d, o);
  const auto truth = exact_modes(g);
  // Exact up to the rounding of normal equations whose basis, powers of Omega on the band's
  // arc of the unit circle (a tenth of it), has a Gram matrix of condition ~1e8.
  ASSERT_EQ(fit.modes.size(), 2u);
  for (std::size_t r = 0; r < 2; ++r) {
    const Mode& m = fit.modes[r];
    EXPECT_NEAR(m.frequency_hz / truth[r].f_hz, 1.0, 1e-6) << r;
    EXPECT_NEAR(m.damping_ratio / truth[r].zeta, 1.0, 1e-4) << r;
    for (Eigen::Index q = 0; q < 2; ++q) {
      EXPECT_LT(std::abs(m.residues(q) / truth[r].residue(q) - 1.0), 1e-3) << r << " " << q;
    }
    EXPECT_LT(m.complexity, 1e-3);
  }
  // Mode shapes: output 1 / output 0 is 0.5 for the first mode, -1.5 for the second.
  EXPECT_NEAR(fit.modes[0].shape(1) / fit.modes[0].shape(0), 0.5, 1e-3);
  EXPECT_NEAR(fit.modes[1].shape(0) / fit.modes[1].shape(1), -2.0 / 3.0, 1e-3);
  EXPECT_DOUBLE_EQ(fit.modes[1].shape.cwiseAbs().maxCoeff(), 1.0);
}

TEST(FitModes, RecoversTheModesFromTheExactFrequencyResponse) {
  const model::LinearModel g = two_modes();
  FrfEstimate frf;
  const int lines = 300;
  frf.frequency_hz = VectorXd::LinSpaced(lines, 0.5, 80.0);
  frf.response.resize(lines, 2);
  for (int k = 0; k < lines; ++k) {
    frf.response.row(k) = g.frequency_response(2 * kPi * frf.frequency_hz(k)).col(0).transpose();
  }
  frf.coherence = MatrixXd::Ones(lines, 2);
  frf.std_dev = MatrixXd::Constant(lines, 2, 1e-3);
  const FrequencyData d = frequency_data(frf, kTs);
  EXPECT_FALSE(d.transient);
  const ModalFit fit = fit_modes(d, ModalOptions{.max_order = 10});
  const auto truth = exact_modes(g);
  ASSERT_EQ(fit.modes.size(), 2u);
  for (std::size_t r = 0; r < 2; ++r) {
    EXPECT_NEAR(fit.modes[r].frequency_hz / truth[r].f_hz, 1.0, 1e-6);
    EXPECT_NEAR(fit.modes[r].damping_ratio / truth[r].zeta, 1.0, 1e-4);
  }
  // The LSCF of order 4 is the exact model: its denominator is the characteristic polynomial.
  const LscfFit four = fit_lscf(d, 4);
  const VectorXd exact = model::poly_from_roots(g.poles());
  EXPECT_LT((four.denominator - exact).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(FitModes, FindsTheIstRigsFirstTwoModesFromA20sPrbsLogWithQuantizationAndGaugeNoise) {
  using model::OutputChannel;
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 4);
  const model::LinearModel gc = link.state_space({OutputChannel::kHub, OutputChannel::kGauge1,
                                                  OutputChannel::kGauge2, OutputChannel::kGauge3});
  const model::LinearModel g = model::c2d(gc, kTs);
  // The shipped ist-prbs log's excitation: 0.02 N m, held 5 ms; 20 s.
  const int n = 20000;
  const VectorXd u = random_binary(n, 0.02, 11, 5);
  MatrixXd y = model::lsim(g, u).y;
  // Encoder of 8 000 counts per revolution; gauges with 1e-3 1/m noise (the shipped log's).
  const double count = 2 * kPi / 8000;
  for (Eigen::Index t = 0; t < n; ++t) y(t, 0) = count * std::round(y(t, 0) / count);
  for (Eigen::Index j = 1; j < 4; ++j) y.col(j) += gaussian(n, 1e-3, 50 + j);
  // The true flexible modes: the continuous model's poles.
  const auto truth = sim::continuous_modes(gc);
  ASSERT_GE(truth.size(), 2u);

  FrequencyData d = record_spectra(u, y, kTs, 1.0, 60.0);
  const ModalFit fit = fit_modes(d, ModalOptions{.max_order = 40});
  ASSERT_GE(fit.modes.size(), 2u);
  for (std::size_t r = 0; r < 2; ++r) {
    const Mode& m = fit.modes[r];
    std::cout << "mode " << r + 1 << ": " << m.frequency_hz << " Hz (true " << truth[r].first
              << "), zeta " << m.damping_ratio << " (true " << truth[r].second << "), stable at "
              << m.stable_orders << " orders\n";
    EXPECT_NEAR(m.frequency_hz / truth[r].first, 1.0, 0.005) << r;
    EXPECT_NEAR(m.damping_ratio / truth[r].second, 1.0, 0.10) << r;
  }
  // Every returned mode in the band is a true one (no noise mode persists).
  for (const Mode& m : fit.modes) {
    const bool real = std::any_of(truth.begin(), truth.end(), [&](auto& t) {
      return std::abs(m.frequency_hz / t.first - 1.0) < 0.01;
    });
    EXPECT_TRUE(real) << m.frequency_hz << " Hz";
  }
}

// Under the PD joint loop (seed eq. 3.22) the quantized encoder's noise feeds back into the
// torque. The local polynomial FRF with the reference as instrument (G_ry / G_ru, ident/frf.hpp)
// is the open-loop plant, leakage-free at the record's resolution, and its modes are the
// plant's; the FRF's own sigma weights the fit.
TEST(FitModes, FindsThePlantsModesFromClosedLoopDataThroughTheReferenceInstrumentedFrf) {
  using model::OutputChannel;
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 4);
  const model::LinearModel gc =
      link.state_space({OutputChannel::kHub, OutputChannel::kGauge1, OutputChannel::kGauge2});
  const model::LinearModel g = model::c2d(gc, kTs);
  const model::JointPdLoop loop(
      {.kp_n_m_per_rad = 45.0, .kv_n_m_s_per_rad = 1.0, .velocity_filter_hz = 200.0}, kTs);
  const int n = 20000;
  const VectorXd r = random_binary(n, 0.02, 17, 10);
  const VectorXd gauge_noise = gaussian(2 * n, 1e-3, 91);
  const double count = 2 * kPi / 8000;
  VectorXd u(n);
  MatrixXd y(n, 3);  // hub (quantized), gauge1, gauge2 (noisy)
  VectorXd x = VectorXd::Zero(g.a().rows());
  model::JointPdState state;
  for (int t = 0; t < n; ++t) {
    const VectorXd out = g.c() * x;
    const double hub = count * std::round(out(0) / count);
    if (t == 0) loop.reset(state, hub);
    u(t) = loop.update(state, hub, r(t));
    y(t, 0) = hub;
    y(t, 1) = out(1) + gauge_noise(2 * t);
    y(t, 2) = out(2) + gauge_noise(2 * t + 1);
    x = g.a() * x + g.b() * u(t);
  }
  const auto truth = sim::continuous_modes(gc);
  FrfOptions fo;
  fo.method = FrfMethod::kLocalPolynomial;
  const FrfEstimate e = estimate_frf(u, y, kTs, fo, &r);
  EXPECT_EQ(e.method, "local polynomial (degree 2, 9 bins), reference as instrument (G_ry/G_ru)");
  const FrequencyData d = frequency_data(e, kTs, 0.0, 1.0, 60.0);
  const ModalFit fit = fit_modes(d, ModalOptions{.max_order = 40, .modes = 2});
  ASSERT_EQ(fit.modes.size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    const Mode& m = fit.modes[k];
    std::cout << "closed loop, plant mode " << k + 1 << ": " << m.frequency_hz << " Hz (true "
              << truth[k].first << "), zeta " << m.damping_ratio << " (true " << truth[k].second
              << ")\n";
    EXPECT_NEAR(m.frequency_hz / truth[k].first, 1.0, 0.005) << k;
    EXPECT_NEAR(m.damping_ratio / truth[k].second, 1.0, 0.10) << k;
  }
}

TEST(FitModes, AskingForMoreModesThanTheDataHoldIsAWarningNotAnError) {
  const model::LinearModel g = two_modes();
  const VectorXd u = random_binary(4000, 1.0, 5, 2);
  const FrequencyData d = record_spectra(u, model::lsim(g, u).y, kTs, 1.0, 100.0);
  const ModalFit fit = fit_modes(d, ModalOptions{.max_order = 12, .modes = 4});
  EXPECT_EQ(fit.modes.size(), 2u);
  ASSERT_FALSE(fit.warnings.empty());
  EXPECT_NE(fit.warnings[0].find("4 modes were asked for"), std::string::npos);
}

TEST(FitModes, BadOptionsAndDataAreRefusedNamingTheParameter) {
  const model::LinearModel g = two_modes();
  const VectorXd u = random_binary(2000, 1.0, 5, 2);
  const MatrixXd y = model::lsim(g, u).y;
  const auto message = sim::thrown;
  EXPECT_NE(message([&] { record_spectra(u, y, kTs, 10.0, 10.5); }).find("8 or more"),
            std::string::npos);
  EXPECT_NE(message([&] { record_spectra(u, y, kTs, 0.0, 600.0); }).find("Nyquist"),
            std::string::npos);
  EXPECT_NE(message([&] { record_spectra(u.head(10), y, kTs); }).find("as many samples"),
            std::string::npos);
  const FrequencyData d = record_spectra(u, y, kTs, 1.0, 100.0);
  EXPECT_NE(message([&] { fit_lscf(d, 0); }).find("expected >= 1"), std::string::npos);
  EXPECT_NE(message([&] { fit_lscf(d, 400); }).find("frequency lines or more"), std::string::npos);
  EXPECT_NE(message([&] {
              fit_modes(d, ModalOptions{.max_order = 2, .min_order = 4});
            }).find("min_order <= max_order"),
            std::string::npos);
  FrequencyData bad = d;
  bad.weight(3, 0) = -1.0;
  EXPECT_NE(message([&] { fit_lscf(bad, 4); }).find("negative weights"), std::string::npos);
}

}  // namespace
}  // namespace flexid::ident
