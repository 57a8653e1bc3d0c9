// Closed-loop identification under the joint PD loop: the plant recovered exactly from the exact
// closed loop of a known plant (built here by hand, independently of the library's algebra), the
// indirect and direct estimates on a simulated closed-loop log of the ist-rig link against each
// other and against the true modes, the excitation warning, and bad input.
#include "flexid/ident/closed_loop.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <functional>
#include <iostream>
#include <numbers>
#include <vector>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/joint_loop.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/lsim.hpp"
#include "flexid/model/params.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

constexpr double kTs = 1e-3;
constexpr double kPi = std::numbers::pi;
// The ist-rig encoder: 2000 lines, x4 quadrature (model/sensors.hpp).
constexpr double kEncoderRad = 2.0 * kPi / 8000.0;

// The ist-rig link (one beam element: the rigid mode and two flexible modes), torque -> hub
// angle, tip and first gauge, ZOH at 1 kHz.
model::LinearModel ist_plant() {
  using model::OutputChannel;
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 1);
  return model::c2d(
      link.state_space({OutputChannel::kHub, OutputChannel::kTip, OutputChannel::kGauge1}), kTs);
}

// The closed loop r -> outputs written out from the loop's two remembered values, the last angle
// and the last velocity estimate (state [x; theta_{k-1}; v_{k-1}], not the library's one-state
// form): with c = (1 - a) / Ts,
//   v_k = a v_{k-1} + c (theta_k - theta_{k-1}),  tau_k = kp (r_k - theta_k) - kv v_k.
model::LinearModel hand_closed_loop(const model::LinearModel& g, const model::JointPdGains& k) {
  const double a = model::velocity_filter_pole(k.velocity_filter_hz, kTs), c = (1.0 - a) / kTs;
  const double kp = k.kp_n_m_per_rad, kv = k.kv_n_m_s_per_rad;
  const Eigen::Index n = g.states(), p = g.outputs();
  const Eigen::RowVectorXd ct = g.c().row(0);
  // tau_k = kp r - (kp + kv c) theta_k + kv c theta_{k-1} - kv a v_{k-1} = K X + kp r
  Eigen::RowVectorXd kx(n + 2);
  kx << -(kp + kv * c) * ct, kv * c, -kv * a;
  Eigen::MatrixXd acl = Eigen::MatrixXd::Zero(n + 2, n + 2);
  acl.topLeftCorner(n, n) = g.a();
  acl.topRows(n) += g.b() * kx;
  acl.block(n, 0, 1, n) = ct;          // theta_{k} becomes the last angle
  acl.block(n + 1, 0, 1, n) = c * ct;  // v_k = a v_{k-1} + c theta_k
  acl(n + 1, n) = -c;                  //       - c theta_{k-1}
  acl(n + 1, n + 1) = a;
  Eigen::MatrixXd bcl = Eigen::MatrixXd::Zero(n + 2, 1);
  bcl.topRows(n) = kp * g.b();
  Eigen::MatrixXd ccl = Eigen::MatrixXd::Zero(p, n + 2);
  ccl.leftCols(n) = g.c();
  ccl += g.d() * kx;
  return model::LinearModel(acl, bcl, ccl, kp * g.d(), kTs);
}

// The largest distance from a pole of `truth` to its partner in `est` (greedy one-to-one).
double worst_pole_error(const Eigen::VectorXcd& est, const Eigen::VectorXcd& truth) {
  if (est.size() != truth.size()) return std::numeric_limits<double>::infinity();
  std::vector<bool> used(static_cast<std::size_t>(est.size()), false);
  double worst = 0.0;
  for (Eigen::Index i = 0; i < truth.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    Eigen::Index bj = -1;
    for (Eigen::Index j = 0; j < est.size(); ++j) {
      if (!used[static_cast<std::size_t>(j)] && std::abs(est(j) - truth(i)) < best) {
        best = std::abs(est(j) - truth(i));
        bj = j;
      }
    }
    used[static_cast<std::size_t>(bj)] = true;
    worst = std::max(worst, best);
  }
  return worst;
}

const model::JointPdGains kGains{45.0, 1.0, 200.0};

TEST(ClosedLoop, HandBuiltLoopIsTheJointPdLoopRunOnThePlant) {
  // The test's own closed loop against model::JointPdLoop stepped on the plant.
  const model::LinearModel g = ist_plant();
  const model::LinearModel cl = hand_closed_loop(g, kGains);
  const Eigen::VectorXd r = sim::random_binary(3000, 0.02, 5, 10);
  const model::JointPdLoop loop(kGains, kTs);
  model::JointPdState s;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(g.states());
  Eigen::MatrixXd y(r.size(), g.outputs());
  for (Eigen::Index k = 0; k < r.size(); ++k) {
    const double theta = (g.c().row(0) * x)(0);
    if (k == 0) loop.reset(s, theta);
    const double tau = loop.update(s, theta, r(k));
    y.row(k) = (g.c() * x + g.d() * tau).transpose();
    x = g.a() * x + g.b() * tau;
  }
  const Eigen::MatrixXd yh = model::lsim(cl, r).y;
  EXPECT_LT((y - yh).cwiseAbs().maxCoeff(), 1e-12 * y.cwiseAbs().maxCoeff());
  // The library's one-state form is the same loop.
  const model::LinearModel lib = close_joint_loop(g, 0, kGains);
  EXPECT_EQ(lib.states(), g.states() + 1);
  const Eigen::MatrixXd yl = model::lsim(lib, r).y;
  EXPECT_LT((y - yl).cwiseAbs().maxCoeff(), 1e-12 * y.cwiseAbs().maxCoeff());
}

// The plant's frequency response against the truth's, worst relative error over the outputs
// and the frequencies.
double worst_relative_frf_error(const model::LinearModel& est, const model::LinearModel& truth,
                                const std::vector<double>& f_hz) {
  double worst = 0.0;
  for (const double f : f_hz) {
    const Eigen::MatrixXcd gt = truth.frequency_response(2 * kPi * f);
    const Eigen::MatrixXcd ge = est.frequency_response(2 * kPi * f);
    for (Eigen::Index i = 0; i < gt.rows(); ++i)
      worst = std::max(worst, std::abs(ge(i, 0) - gt(i, 0)) / std::abs(gt(i, 0)));
  }
  return worst;
}

const std::vector<double> kCheckHz = {1.0, 3.0, 7.8, 12.0, 20.0, 37.0, 60.0, 100.0, 250.0, 450.0};

// The realistic loops (kp = 45 as the shipped joint-loop logs, the experiments' 200 Hz velocity
// filter, a slower one, none): the closed loop is built by hand with two controller states
// (n + 2, one of them redundant), the inversion adds one (n + 3), and the minimal realization
// must come back to the plant's n states with its poles and frequency response.
TEST(RecoverPlant, RecoversAKnownPlantExactlyFromItsExactClosedLoop) {
  const model::LinearModel g = ist_plant();
  for (const double filter_hz : {200.0, 50.0, 0.0}) {
    const model::JointPdGains k{45.0, 1.0, filter_hz};
    const model::LinearModel cl = hand_closed_loop(g, k);
    const PlantRecovery rec = recover_plant(cl, 0, k);
    ASSERT_EQ(rec.plant.states(), g.states()) << rec.notes[0];
    EXPECT_EQ(rec.augmented_states, g.states() + 3);
    EXPECT_EQ(rec.minimal.uncontrollable_removed + rec.minimal.unobservable_removed, 3);
    EXPECT_EQ(rec.truncated, 0);  // nothing left for balanced truncation: the cancellation is exact
    // The rank decisions were clear: the neglected singular values sit at the rounding level.
    EXPECT_LT(rec.minimal.largest_dropped_relative, 1e-11);
    EXPECT_GT(rec.minimal.smallest_kept_relative, 1e-4);
    const double pole_error = worst_pole_error(rec.plant.poles(), g.poles());
    const double frf_error = worst_relative_frf_error(rec.plant, g, kCheckHz);
    std::cout << "velocity filter " << filter_hz << " Hz: worst pole error " << pole_error
              << " (z), worst relative FRF error (1-450 Hz) " << frf_error << "\n  " << rec.notes[0]
              << "\n";
    // Measured 1.7e-10 / 7.9e-10 (200 Hz), 4.8e-11 / 2.2e-10 (50 Hz), 2.5e-10 / 1.2e-9 (none):
    // the rounding of A - B (kp + kv c) c_theta in the closed loop itself (kp + kv c = 761 N m/rad
    // at 200 Hz) amplified by the rigid pair's eigenvalue condition (z = 1 and 0.99982).
    EXPECT_LT(pole_error, 1e-9) << rec.plant.poles().transpose();
    EXPECT_LT(frf_error, 1e-8);
  }
  // The library's own one-state loop: one state fewer to remove.
  const PlantRecovery lib = recover_plant(close_joint_loop(g, 0, kGains), 0, kGains);
  EXPECT_EQ(lib.plant.states(), g.states());
  EXPECT_EQ(lib.minimal.uncontrollable_removed, 1);
  EXPECT_EQ(lib.minimal.unobservable_removed, 1);
  EXPECT_LT(worst_pole_error(lib.plant.poles(), g.poles()), 1e-9);
}

TEST(RecoverPlant, AStiffUnfilteredLoopLosesOnlyWhatItsOwnRoundingHolds) {
  // The seed's kp = 600, kv = 8 without a velocity filter: kp + kv / Ts = 8600 N m/rad in
  // A - B K c_theta, 11x the loop above; the rounding of that product is the information the
  // closed loop keeps about the rigid pair, measured 1.3e-8 in z and 6e-8 in the response from
  // 1 Hz (6e-7 at 0.3 Hz, where the torque a slow reference needs is 1/10^4 of kp times it).
  const model::LinearModel g = ist_plant();
  const model::JointPdGains k{600.0, 8.0, 0.0};
  const PlantRecovery rec = recover_plant(hand_closed_loop(g, k), 0, k);
  ASSERT_EQ(rec.plant.states(), g.states()) << rec.notes[0];
  const double pole_error = worst_pole_error(rec.plant.poles(), g.poles());
  const double frf_error = worst_relative_frf_error(rec.plant, g, kCheckHz);
  std::cout << "kp 600, kv 8, unfiltered: worst pole error " << pole_error
            << " (z), worst relative FRF error (1-450 Hz) " << frf_error << "\n";
  EXPECT_LT(pole_error, 5e-8);
  EXPECT_LT(frf_error, 5e-7);
}

TEST(RecoverPlant, TheFrequencyResponseLevelInversionGivesThePlantsResponse) {
  const model::LinearModel g = ist_plant();
  const model::LinearModel cl = hand_closed_loop(g, kGains);
  Eigen::VectorXd f(kCheckHz.size());
  Eigen::MatrixXcd t(f.size(), cl.outputs());
  for (Eigen::Index i = 0; i < f.size(); ++i) {
    f(i) = kCheckHz[static_cast<std::size_t>(i)];
    t.row(i) = cl.frequency_response(2 * kPi * f(i)).col(0).transpose();
  }
  const Eigen::MatrixXcd gp = plant_frf_from_closed_loop(f, t, 0, kGains, kTs);
  double worst = 0.0;
  for (Eigen::Index i = 0; i < f.size(); ++i) {
    const Eigen::MatrixXcd gt = g.frequency_response(2 * kPi * f(i));
    for (Eigen::Index j = 0; j < gt.rows(); ++j)
      worst = std::max(worst, std::abs(gp(i, j) - gt(j, 0)) / std::abs(gt(j, 0)));
  }
  std::cout << "FRF-level inversion: worst relative error " << worst << "\n";
  EXPECT_LT(worst, 1e-9);
  EXPECT_THROW(plant_frf_from_closed_loop(f, t, 3, kGains, kTs), std::invalid_argument);
  EXPECT_THROW(plant_frf_from_closed_loop(f.head(3), t, 0, kGains, kTs), std::invalid_argument);
}

TEST(MinimalRealization, RemovesAnUncontrollableAndAnUnobservableModeHiddenByARotation) {
  // A two-mode system with a third mode that the input cannot reach and a fourth the output
  // cannot see, all mixed by a random orthogonal change of basis.
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(6, 6);
  a.topLeftCorner(2, 2) << 0.98, -0.1, 0.1, 0.98;
  a.block(2, 2, 2, 2) << 0.9, -0.3, 0.3, 0.9;
  a(4, 4) = 0.5;  // uncontrollable: nothing drives it, yet it drives mode 1 and the output sees it
  a(0, 4) = 0.2;
  a(5, 5) = 0.7;  // unobservable: the input drives it, and it drives nothing the output sees
  Eigen::MatrixXd b(6, 1), c(1, 6);
  b << 1.0, 0.0, 0.5, 0.5, 0.0, 1.0;
  c << 1.0, 0.3, 0.0, 1.0, 1.0, 0.0;
  const Eigen::MatrixXd q =
      Eigen::HouseholderQR<Eigen::MatrixXd>(Eigen::MatrixXd::Random(6, 6)).householderQ();
  const model::LinearModel m(q.transpose() * a * q, q.transpose() * b, c * q,
                             Eigen::MatrixXd::Zero(1, 1), kTs);
  const MinimalRealization r = minimal_realization(m);
  EXPECT_EQ(r.uncontrollable_removed, 1);
  EXPECT_EQ(r.unobservable_removed, 1);
  ASSERT_EQ(r.model.states(), 4);
  const model::LinearModel truth(a.topLeftCorner(4, 4), b.topRows(4), c.leftCols(4),
                                 Eigen::MatrixXd::Zero(1, 1), kTs);
  EXPECT_LT(worst_pole_error(r.model.poles(), truth.poles()), 1e-12);
  EXPECT_LT(worst_relative_frf_error(r.model, truth, {1.0, 10.0, 100.0, 400.0}), 1e-12);
  EXPECT_LT(r.largest_dropped_relative, 1e-14);
  EXPECT_THROW(minimal_realization(m, 0.0), std::invalid_argument);
}

TEST(ModalSummary, TheIstLinksModesAreThoseOfItsContinuousModel) {
  // flexid model --preset ist-rig --elements 1: -0.878749 +- 49.0104j, -4.79081 +- 232.932j,
  // and the rigid poles 0 and -0.177836 rad/s.
  const ModalSummary s = modal_summary(ist_plant());
  ASSERT_EQ(s.flexible.size(), 2u);
  EXPECT_NEAR(s.flexible[0].pole_s.real(), -0.878749, 1e-5);
  EXPECT_NEAR(s.flexible[0].pole_s.imag(), 49.0104, 1e-4);
  EXPECT_NEAR(s.flexible[0].frequency_hz, std::hypot(0.878749, 49.0104) / (2 * kPi), 1e-5);
  EXPECT_NEAR(s.flexible[1].pole_s.imag(), 232.932, 1e-3);
  ASSERT_EQ(s.rigid_poles_s.size(), 2u);
  EXPECT_NEAR(s.rigid_poles_s[0].real(), 0.0, 1e-9);
  EXPECT_NEAR(s.rigid_poles_s[1].real(), -0.177836, 1e-5);
  EXPECT_TRUE(s.other_poles_s.empty());
  EXPECT_THROW(modal_summary(ist_plant(), 1.5), std::invalid_argument);
  EXPECT_THROW(modal_summary(model::d2c(ist_plant())), std::invalid_argument);
}

// A closed-loop log of the ist-rig link under the PD joint loop: the encoder truncates the angle
// the loop feeds back to whole counts (7.85e-4 rad), the tip and gauge carry white noise.
struct ClosedLoopLog {
  Eigen::VectorXd r, tau;
  Eigen::MatrixXd y;  ///< hub (encoder), tip, gauge 1
};
ClosedLoopLog simulate_log(const model::LinearModel& g, const Eigen::VectorXd& r,
                           const model::JointPdGains& k, std::uint64_t seed) {
  ClosedLoopLog log;
  log.r = r;
  log.tau.resize(r.size());
  log.y.resize(r.size(), g.outputs());
  const Eigen::VectorXd tip_noise = sim::gaussian(static_cast<int>(r.size()), 1e-5, seed);
  const Eigen::VectorXd gauge_noise = sim::gaussian(static_cast<int>(r.size()), 1e-3, seed + 1);
  const model::JointPdLoop loop(k, kTs);
  model::JointPdState s;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(g.states());
  for (Eigen::Index t = 0; t < r.size(); ++t) {
    const Eigen::VectorXd y = g.c() * x;
    const double theta = std::floor(y(0) / kEncoderRad) * kEncoderRad;
    if (t == 0) loop.reset(s, theta);
    const double tau = loop.update(s, theta, r(t));
    log.tau(t) = tau;
    log.y.row(t) << theta, y(1) + tip_noise(t), y(2) + gauge_noise(t);
    x = g.a() * x + g.b() * tau;
  }
  return log;
}

void print(const ClosedLoopComparison& c, const ModalSummary& truth) {
  std::cout << "closed loop: order " << c.closed_loop.order << ", fit % "
            << c.closed_loop.fit_percent.transpose() << "\n  " << c.indirect.notes[0]
            << "\ndirect: " << c.direct_method << ", " << c.direct_report.brief() << "\n";
  for (std::size_t i = 0; i < c.modes.size(); ++i) {
    const ModeComparison& m = c.modes[i];
    const double f = i < truth.flexible.size() ? truth.flexible[i].frequency_hz : NAN;
    const double z = i < truth.flexible.size() ? truth.flexible[i].damping_ratio : NAN;
    std::printf(
        "mode %zu: truth %.4f Hz (zeta %.4f), indirect %.4f Hz (%.4f), direct %.4f Hz (%.4f): "
        "indirect-direct %.3f %%, indirect-truth %.3f %%, direct-truth %.3f %%, coherence %.3f\n",
        i + 1, f, z, m.indirect_hz, m.indirect_damping, m.direct_hz, m.direct_damping,
        m.frequency_disagreement_percent, 100 * std::abs(m.indirect_hz - f) / f,
        100 * std::abs(m.direct_hz - f) / f, m.coherence);
  }
  std::cout << c.verdict() << "; controller check " << c.controller_mismatch_percent << " %\n";
  for (const auto& w : c.warnings) std::cout << "warning: " << w << "\n";
}

bool has_warning(const ClosedLoopComparison& c, const std::string& part) {
  return std::any_of(c.warnings.begin(), c.warnings.end(),
                     [&](const std::string& w) { return w.find(part) != std::string::npos; });
}

// The acceptance test: 20 s of a PRBS joint reference (+-0.02 rad, 10 ms bits, as the
// shipped joint-loop log) under kp = 45, kv = 1 and the 200 Hz velocity filter, the encoder's
// quantization fed back. The closed loop of the 6-state link has 7 states.
TEST(IdentifyClosedLoop, IndirectAndDirectAgreeWithin2PercentAndWithTheTrueModesOnAPrbsLog) {
  const model::LinearModel g = ist_plant();
  const ClosedLoopLog log = simulate_log(g, sim::random_binary(20000, 0.02, 7, 10), kGains, 11);
  ClosedLoopOptions o;
  o.direct_output = 1;  // the tip, as flexid identify closed-loop chooses when the log has it
  // The closed loop's order chosen from the data: the gap (5 here) raised to 7, where the
  // inversion cancels the controller's two states.
  const ClosedLoopComparison c = identify_closed_loop(log.r, log.tau, log.y, 0, kTs, kGains, o);
  EXPECT_EQ(c.closed_loop.order, 7);
  EXPECT_EQ(c.closed_loop_order_choice, "cancellation");
  const ModalSummary truth = modal_summary(g);
  print(c, truth);
  EXPECT_TRUE(c.agree) << c.verdict();
  EXPECT_TRUE(c.excited);
  EXPECT_FALSE(has_warning(c, "does not excite"));
  EXPECT_LT(c.controller_mismatch_percent, 1e-9);  // the log ran the recorded loop exactly
  EXPECT_EQ(c.indirect.plant.states(), 6);
  EXPECT_EQ(c.indirect.truncated, 2);  // the controller's two states, cancelled only nearly
  ASSERT_EQ(c.modes.size(), truth.flexible.size());
  for (std::size_t i = 0; i < c.modes.size(); ++i) {
    const ModeComparison& m = c.modes[i];
    const double f = truth.flexible[i].frequency_hz, z = truth.flexible[i].damping_ratio;
    ASSERT_TRUE(m.matched);
    EXPECT_LT(m.frequency_disagreement_percent, 2.0);
    EXPECT_TRUE(m.excited);
    EXPECT_GT(m.coherence, 0.9);
    EXPECT_LT(std::abs(m.indirect_hz - f) / f, 0.01) << "indirect, mode " << i + 1;
    EXPECT_LT(std::abs(m.direct_hz - f) / f, 0.01) << "direct, mode " << i + 1;
    EXPECT_LT(std::abs(m.indirect_damping - z) / z, 0.15) << "indirect, mode " << i + 1;
    EXPECT_LT(std::abs(m.direct_damping - z) / z, 0.15) << "direct, mode " << i + 1;
  }
  // The rigid mode: slow poles of both, listed.
  EXPECT_FALSE(c.indirect_modes.rigid_poles_s.empty());
  EXPECT_FALSE(c.direct_modes.rigid_poles_s.empty());

  // The same log with the direct method n4sid on the torque (biased in closed loop; here, with
  // little noise, close).
  ClosedLoopOptions n = o;
  n.closed_loop_order = 7;
  n.direct = DirectMethod::kN4sid;
  const ClosedLoopComparison cn = identify_closed_loop(log.r, log.tau, log.y, 0, kTs, kGains, n);
  print(cn, truth);
  EXPECT_EQ(cn.modes.size(), truth.flexible.size());
  EXPECT_TRUE(cn.agree) << cn.verdict();
  // ARMAX on the quantized joint angle (the library's default output) as well.
  ClosedLoopOptions j = n;
  j.direct = DirectMethod::kArmax;
  j.direct_output = -1;
  const ClosedLoopComparison cj = identify_closed_loop(log.r, log.tau, log.y, 0, kTs, kGains, j);
  print(cj, truth);
  EXPECT_TRUE(cj.agree) << cj.verdict();
}

// A 0.5 Hz sinusoid drives the loop at one frequency: around the modes the outputs hold only the
// encoder's counts and the sensor noise. With the band of the modes given (5-45 Hz) the
// coherence there says so; without, the estimates have no flexible mode to judge, which is said
// too. The PRBS log of the same loop passes the same band check.
TEST(IdentifyClosedLoop, WarnsThatASlowSinusoidalReferenceDoesNotExciteTheModesButPrbsDoes) {
  const model::LinearModel g = ist_plant();
  Eigen::VectorXd r(20000);
  for (Eigen::Index t = 0; t < r.size(); ++t) r(t) = 0.02 * std::sin(2 * kPi * 0.5 * t * kTs);
  const ClosedLoopLog sine = simulate_log(g, r, kGains, 13);
  ClosedLoopOptions o;
  o.closed_loop_order = 7;
  o.band_low_hz = 5.0;
  o.band_high_hz = 45.0;
  const ClosedLoopComparison c = identify_closed_loop(sine.r, sine.tau, sine.y, 0, kTs, kGains, o);
  print(c, modal_summary(g));
  std::cout << "sinusoid: coherence over 5-45 Hz " << c.band_coherence << "\n";
  EXPECT_FALSE(c.excited);
  EXPECT_LT(c.band_coherence, 0.5);
  EXPECT_TRUE(has_warning(c, "does not excite the band of interest 5.00..45.00 Hz")) << c.verdict();
  EXPECT_FALSE(c.agree);  // nothing the data support to judge
  for (const auto& m : c.modes) EXPECT_LT(m.coherence, 0.5);
  ClosedLoopOptions no_band = o;
  no_band.band_low_hz = no_band.band_high_hz = 0.0;
  const ClosedLoopComparison u =
      identify_closed_loop(sine.r, sine.tau, sine.y, 0, kTs, kGains, no_band);
  EXPECT_FALSE(u.excited);
  EXPECT_TRUE(has_warning(u, "does not excite")) << u.verdict();

  const ClosedLoopLog prbs = simulate_log(g, sim::random_binary(20000, 0.02, 7, 10), kGains, 11);
  const ClosedLoopComparison p = identify_closed_loop(prbs.r, prbs.tau, prbs.y, 0, kTs, kGains, o);
  std::cout << "PRBS: coherence over 5-45 Hz " << p.band_coherence << "\n";
  EXPECT_TRUE(p.excited);
  EXPECT_GT(p.band_coherence, 0.9);
  EXPECT_FALSE(has_warning(p, "does not excite"));
}

TEST(IdentifyClosedLoop, WarnsWhenTheRecordedGainsDoNotReproduceTheLoggedTorque) {
  const model::LinearModel g = ist_plant();
  const ClosedLoopLog log = simulate_log(g, sim::random_binary(4000, 0.02, 7, 10), kGains, 17);
  ClosedLoopOptions o;
  o.closed_loop_order = 7;
  const model::JointPdGains wrong{50.0, 1.0, 200.0};
  const ClosedLoopComparison c = identify_closed_loop(log.r, log.tau, log.y, 0, kTs, wrong, o);
  std::cout << "kp 50 for a kp 45 log: controller check " << c.controller_mismatch_percent
            << " %\n";
  EXPECT_GT(c.controller_mismatch_percent, 1.0);
  EXPECT_TRUE(has_warning(c, "differs from the logged torque")) << c.verdict();
}

using sim::thrown;

TEST(IdentifyClosedLoop, BadInputThrowsNamingTheParameterAndWhatWasExpected) {
  const model::LinearModel g = ist_plant();
  const ClosedLoopLog log = simulate_log(g, sim::random_binary(2000, 0.02, 7, 10), kGains, 19);
  const auto contains = [](const std::string& m, const std::string& part) {
    return m.find(part) != std::string::npos;
  };
  std::string m =
      thrown([&] { identify_closed_loop(log.r.head(100), log.tau, log.y, 0, kTs, kGains); });
  EXPECT_TRUE(contains(m, "reference, torque and outputs") && contains(m, "same number")) << m;
  m = thrown([&] { identify_closed_loop(log.r, log.tau, log.y, 3, kTs, kGains); });
  EXPECT_TRUE(contains(m, "joint_output") && contains(m, "joint angle")) << m;
  m = thrown([&] {
    identify_closed_loop(Eigen::VectorXd::Constant(2000, 0.1), log.tau, log.y, 0, kTs, kGains);
  });
  EXPECT_TRUE(contains(m, "reference: expected a varying joint reference")) << m;
  Eigen::VectorXd tau = log.tau;
  tau(12) = NAN;
  m = thrown([&] { identify_closed_loop(log.r, tau, log.y, 0, kTs, kGains); });
  EXPECT_TRUE(contains(m, "torque: expected finite samples") && contains(m, "sample 12")) << m;
  m = thrown([&] { identify_closed_loop(log.r, log.tau, log.y, 0, kTs, {0.0, 1.0, 200.0}); });
  EXPECT_TRUE(contains(m, "kp must be > 0")) << m;
  m = thrown([&] { identify_closed_loop(log.r, log.tau, log.y, 0, kTs, {45.0, -1.0, 200.0}); });
  EXPECT_TRUE(contains(m, "kv")) << m;
  m = thrown([&] { identify_closed_loop(log.r, log.tau, log.y, 0, 0.0, kGains); });
  EXPECT_TRUE(contains(m, "ts: expected a sample period > 0")) << m;
  ClosedLoopOptions o;
  o.agreement_percent = 0.0;
  m = thrown([&] { identify_closed_loop(log.r, log.tau, log.y, 0, kTs, kGains, o); });
  EXPECT_TRUE(contains(m, "agreement_percent")) << m;
  o = {};
  o.direct_output = 5;
  m = thrown([&] { identify_closed_loop(log.r, log.tau, log.y, 0, kTs, kGains, o); });
  EXPECT_TRUE(contains(m, "direct_output")) << m;
  m = thrown([&] {
    identify_closed_loop(log.r.head(40), log.tau.head(40), log.y.topRows(40), 0, kTs, kGains);
  });
  EXPECT_TRUE(contains(m, "closed loop (n4sid of reference -> outputs)")) << m;
  // The algebra's own preconditions.
  const model::LinearModel cl = close_joint_loop(g, 0, kGains);
  m = thrown([&] { recover_plant(cl, 0, {0.0, 1.0, 200.0}); });
  EXPECT_TRUE(contains(m, "kp must be > 0")) << m;
  m = thrown([&] { recover_plant(model::d2c(cl), 0, kGains); });
  EXPECT_TRUE(contains(m, "closed_loop: expected a discrete model")) << m;
  Eigen::MatrixXd d = cl.d();
  d(0, 0) = 0.1;
  m = thrown([&] { recover_plant(cl.with_output(cl.c(), d), 0, kGains); });
  EXPECT_TRUE(contains(m, "feedthrough")) << m;
  m = thrown([&] { close_joint_loop(g, 7, kGains); });
  EXPECT_TRUE(contains(m, "joint_output: expected an output of the plant")) << m;
}

}  // namespace
}  // namespace flexid::ident
