// The finite-element link at any number of elements: its modes against the continuum, its modal
// realization and truncation, and relative degree and zeros at 1..32 elements for every output.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <vector>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/params.hpp"

namespace flexid::model {
namespace {

using Complex = std::complex<double>;

// The pinned-hub continuum (independent of the finite elements): an Euler-Bernoulli beam of
// length L clamped at radius r to a hub of inertia J free to rotate, free tip. With the absolute
// displacement U(x) = a ch(bx) + b sh(bx) + c cos(bx) + d sin(bx), b^4 = rho A w^2 / EI, and the
// hub angle T: U(0) = r T, U'(0) = T, U''(L) = U'''(L) = 0, and the hub's balance from the
// variation of the Lagrangian, -w^2 J T - EI U''(0) + r EI U'''(0) = 0. The natural
// frequencies are the b where that 5 x 5 system is singular.
double pinned_hub_determinant(double beta, const PhysicalParams& p) {
  const double l = p.beam_length_m, r = p.hub_radius_m, ei = p.flexural_rigidity_n_m2();
  const double w2 = ei * std::pow(beta, 4) / p.mass_per_length_kg_m();
  const double x = beta * l;
  // The two tip rows divided by cosh(bL) (they grow like it).
  const double ch = 1.0, sh = std::tanh(x), cs = std::cos(x) / std::cosh(x),
               sn = std::sin(x) / std::cosh(x);
  Eigen::Matrix<double, 5, 5> m;
  m << 1, 0, 1, 0, -r,       // U(0) = r T
      0, beta, 0, beta, -1,  // U'(0) = T
      ch, sh, -cs, -sn, 0,   // U''(L) / b^2
      sh, ch, sn, -cs, 0,    // U'''(L) / b^3
      -ei * beta * beta, r * ei * std::pow(beta, 3), ei * beta * beta, -r * ei * std::pow(beta, 3),
      -w2 * p.hub_inertia_kg_m2;  // hub
  // Equilibrate the rows so the sign changes are those of the determinant, not of scale.
  for (int i = 0; i < 5; ++i) m.row(i) /= m.row(i).norm();
  return m.determinant();
}

std::vector<double> pinned_hub_frequencies(const PhysicalParams& p, int count) {
  std::vector<double> w;
  const double l = p.beam_length_m;
  const double to_w = std::sqrt(p.flexural_rigidity_n_m2() / p.mass_per_length_kg_m());
  double prev_x = 0.05, prev = pinned_hub_determinant(prev_x / l, p);
  for (double x = 0.06; w.size() < static_cast<std::size_t>(count) && x < 40.0; x += 0.01) {
    const double f = pinned_hub_determinant(x / l, p);
    if (std::signbit(f) != std::signbit(prev)) {
      double lo = prev_x, hi = x, flo = prev;
      for (int it = 0; it < 200; ++it) {
        const double mid = 0.5 * (lo + hi), fm = pinned_hub_determinant(mid / l, p);
        if (std::signbit(fm) == std::signbit(flo)) {
          lo = mid;
          flo = fm;
        } else {
          hi = mid;
        }
      }
      const double beta = 0.5 * (lo + hi) / l;
      w.push_back(beta * beta * to_w);
    }
    prev_x = x;
    prev = f;
  }
  return w;
}

PhysicalParams undamped_rig() {
  PhysicalParams p = preset("ist-rig");
  p.tip_mass_kg = 0.0;
  p.tip_inertia_kg_m2 = 0.0;
  return p;
}

TEST(FlexibleLinkModes, PinnedHubModesConvergeMonotonicallyToTheContinuumFrequencyEquation) {
  const PhysicalParams p = undamped_rig();
  const std::vector<double> exact = pinned_hub_frequencies(p, 3);
  ASSERT_EQ(exact.size(), 3u);
  // The continuum's first mode of the IST beam on its hub (about 7.8 Hz; flexid model prints the
  // one-element value 48.9 rad/s for this preset).
  EXPECT_NEAR(exact[0], 48.8, 1.0);
  double previous[3] = {INFINITY, INFINITY, INFINITY};
  for (int n : {1, 2, 4, 8, 16}) {  // nested meshes: Rayleigh-Ritz bounds that decrease
    const Eigen::VectorXd w = FlexibleLinkModel(p, n).natural_frequencies_rad_s();
    for (int i = 0; i < 3 && i < w.size(); ++i) {
      EXPECT_GE(w(i), exact[i] * (1 - 1e-9)) << "N=" << n << " mode " << i;
      EXPECT_LE(w(i), previous[i] * (1 + 1e-12)) << "N=" << n << " mode " << i;
      previous[i] = w(i);
      if (n >= 8) {
        EXPECT_NEAR(w(i), exact[i], 1e-3 * exact[i]) << "N=" << n << " mode " << i;
      }
    }
  }
}

TEST(FlexibleLinkModes, ModalRealizationWithEveryModeHasTheNodalFrequencyResponse) {
  for (int n : {1, 3, 8}) {
    const FlexibleLinkModel link(preset("ist-rig"), n);
    const std::vector<OutputChannel> all = {OutputChannel::kTip, OutputChannel::kHub,
                                            OutputChannel::kGauge1, OutputChannel::kGauge2,
                                            OutputChannel::kGauge3};
    const LinearModel nodal = link.state_space(all);
    const ModalModel modal = link.modal_state_space(all);
    EXPECT_EQ(modal.model.states(), nodal.states());
    EXPECT_EQ(modal.dropped_frequencies_rad_s.size(), 0);
    for (double w : {0.5, 20.0, 48.0, 150.0, 400.0, 2000.0}) {
      const Eigen::MatrixXcd g1 = nodal.frequency_response(w),
                             g2 = modal.model.frequency_response(w);
      for (int o = 0; o < 5; ++o) {
        EXPECT_LT(std::abs(g1(o, 0) - g2(o, 0)), 1e-8 * std::abs(g1(o, 0)))
            << "N=" << n << " output " << o << " w=" << w;
      }
    }
  }
}

TEST(FlexibleLinkModes, TruncationErrorIsTheDroppedModesAndStaysWithinItsReportedBounds) {
  PhysicalParams p = preset("ist-rig");
  p.joint_viscous_friction_n_m_s_per_rad = 0.0;  // modal damping only: the bound is rigorous
  const FlexibleLinkModel link(p, 8);
  const LinearModel full = link.modal_state_space({OutputChannel::kTip}).model;
  for (int k : {1, 2, 3}) {
    const ModalModel t = link.modal_state_space({OutputChannel::kTip}, k);
    ASSERT_EQ(t.model.states(), 2 * (k + 1));
    ASSERT_EQ(t.kept_frequencies_rad_s.size(), k);
    EXPECT_NEAR(t.kept_frequencies_rad_s(k - 1), link.natural_frequencies_rad_s()(k - 1), 1e-9);
    double worst = 0.0;
    for (double w = 0.1; w < 1e5; w *= 1.02) {
      worst = std::max(
          worst, std::abs(full.frequency_response(w)(0, 0) - t.model.frequency_response(w)(0, 0)));
    }
    EXPECT_LE(worst, t.hinf_error_bound(0) * (1 + 1e-6)) << k << " modes";
    EXPECT_GE(worst, 0.5 * std::abs(t.static_error(0))) << k << " modes";
    // Far below the dropped modes the error is their static gain (the rigid parts are equal).
    const Complex low = full.frequency_response(0.1)(0, 0) - t.model.frequency_response(0.1)(0, 0);
    EXPECT_NEAR(low.real(), t.static_error(0), 1e-3 * std::abs(t.static_error(0))) << k;
    if (k > 1) {
      EXPECT_LT(t.hinf_error_bound(0),
                link.modal_state_space({OutputChannel::kTip}, k - 1).hinf_error_bound(0));
    }
  }
  EXPECT_THROW(link.modal_state_space({OutputChannel::kTip}, link.dofs()), std::invalid_argument);
}

std::vector<Complex> sorted_by_modulus(const Eigen::VectorXcd& z) {
  std::vector<Complex> v(z.data(), z.data() + z.size());
  std::sort(v.begin(), v.end(), [](Complex a, Complex b) { return std::abs(a) < std::abs(b); });
  return v;
}

TEST(FlexibleLinkModes, RelativeDegreeAndZerosHoldFromOneToThirtyTwoElementsForEveryOutput) {
  const std::vector<OutputChannel> outputs = {OutputChannel::kTip, OutputChannel::kHub,
                                              OutputChannel::kGauge1, OutputChannel::kGauge2,
                                              OutputChannel::kGauge3};
  // The continuum-converged values (32 elements) of the two lowest zeros of each output.
  std::vector<std::vector<Complex>> reference(outputs.size());
  for (int n = 32; n >= 1; n = n > 8 ? n - 8 : n - 1) {
    const FlexibleLinkModel link(preset("ist-rig"), n);
    for (std::size_t o = 0; o < outputs.size(); ++o) {
      const std::string what = to_string(outputs[o]) + " N=" + std::to_string(n);
      for (const LinearModel& m :
           {link.state_space({outputs[o]}), link.modal_state_space({outputs[o]}).model}) {
        int r = 0;
        ASSERT_NO_THROW(r = m.relative_degree()) << what;
        // Position outputs: C B = 0 exactly; the hub's C A B = (M^-1)_00 > 0 at every N.
        EXPECT_GE(r, 2) << what;
        if (outputs[o] == OutputChannel::kHub) {
          EXPECT_EQ(r, 2) << what;
        }
      }
      const LinearModel modal = link.modal_state_space({outputs[o]}).model;
      const std::vector<Complex> z = sorted_by_modulus(modal.zeros());
      ASSERT_GE(z.size(), 4u) << what;
      for (const Complex& zi : z) EXPECT_TRUE(std::isfinite(zi.real())) << what;
      if (n == 32) {
        reference[o] = z;
        continue;
      }
      // The lowest zeros (past the gauges' zero pair at s = 0) agree with 32 elements' within
      // 0.1 %: from 8 elements for the tip and hub (positions), from 16 for the gauges, whose
      // curvature is a second derivative of the cubic shape functions (linear in each element,
      // an O(h^2) approximation: 2 % off at 8 elements for gauge2).
      const bool gauge = outputs[o] != OutputChannel::kTip && outputs[o] != OutputChannel::kHub;
      if (n < (gauge ? 16 : 8)) continue;
      int checked = 0;
      for (std::size_t i = 0; i < z.size() && checked < 2; ++i) {
        if (std::abs(z[i]) < 1.0) continue;  // the gauges' double zero at the origin
        const Complex ref = *std::min_element(
            reference[o].begin(), reference[o].end(),
            [&](Complex a, Complex b) { return std::abs(a - z[i]) < std::abs(b - z[i]); });
        EXPECT_LT(std::abs(z[i] - ref), 1e-3 * std::abs(ref)) << what << " zero " << z[i];
        ++checked;
      }
      EXPECT_EQ(checked, 2) << what;
    }
  }
  // The tip's non-minimum-phase zeros the inversion plans around (seed ch. 3), converged.
  const std::vector<Complex>& tip = reference[0];
  std::vector<double> nmp;
  for (const Complex& z : tip) {
    if (z.real() > 0 && std::abs(z.imag()) < 1e-6 * std::abs(z)) nmp.push_back(z.real());
  }
  ASSERT_GE(nmp.size(), 2u);
  EXPECT_NEAR(nmp[0], 54.57, 0.01);
  EXPECT_NEAR(nmp[1], 342.15, 0.05);
}

}  // namespace
}  // namespace flexid::model
