#include "flexid/model/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "energy_drift.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid_test/finite_difference.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::model {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

PhysicalParams frictionless_undamped() { return preset("ist"); }

// A beam 10^4 times stiffer (first mode ~5 krad/s) with strong structural damping: after a
// few milliseconds the link moves as one rigid body of inertia rigid_inertia_kg_m2(), which
// gives closed forms for the joint friction.
PhysicalParams rigid_like(PhysicalParams p) {
  p.youngs_modulus_pa *= 1e4;
  p.damping_model = DampingModel::kModal;
  p.modal_damping_ratios = {0.3};
  return p;
}

VectorXd random_state(int n, unsigned seed, double scale_w) {
  std::srand(seed);
  VectorXd y = VectorXd::Random(2 * n);
  y(0) *= 0.5;
  y.segment(1, n - 1) *= scale_w;
  y(n) *= 3.0;
  y.tail(n - 1) *= 20 * scale_w;
  return y;
}

TEST(Simulator, AnalyticJacobianMatchesFiniteDifferences) {
  for (int elements : {1, 2, 3}) {
    PhysicalParams p = preset("ist-rig");
    p.tip_mass_kg = 0.05;
    p.tip_inertia_kg_m2 = 2e-5;
    SimulatorOptions o;
    o.elements = elements;
    Simulator sim(p, o);
    const int n = sim.link().dofs();
    for (unsigned seed : {1u, 2u, 3u}) {
      VectorXd y = random_state(n, seed, 0.01);
      y(n) = 2.0 + seed;  // slipping forward
      sim.reset({y.head(n), y.tail(n), 0.0});
      auto f = [&](const VectorXd& x) { return sim.rhs(x, 0.3); };
      EXPECT_TRUE(test::jacobian_matches_finite_differences(f, sim.jacobian(y, 0.3), y, 1e-5, 1e-4))
          << "elements " << elements << " seed " << seed;
    }
  }
}

TEST(Simulator, LinearOptionReproducesStateSpaceModelExactly) {
  PhysicalParams p = preset("ist-rig");
  p.joint_coulomb_friction_n_m = 0.0;
  p.joint_static_friction_n_m = 0.0;
  SimulatorOptions o;
  o.nonlinear = false;
  o.elements = 2;
  Simulator sim(p, o);
  const LinearModel d = c2d(sim.link().state_space({OutputChannel::kTip}), o.sample_period_s);
  VectorXd x = VectorXd::Zero(d.states());
  double worst = 0.0, scale = 0.0;
  for (int k = 0; k < 500; ++k) {
    const double u = (k / 50) % 2 ? -0.05 : 0.08;
    sim.step(u);
    x = d.a() * x + d.b() * u;
    worst = std::max(worst, std::abs(sim.tip_displacement_m() - (d.c() * x)(0)));
    scale = std::max(scale, std::abs((d.c() * x)(0)));
  }
  EXPECT_LT(worst, 1e-6 * scale);
}

TEST(Simulator, SmallMotionMatchesLinearModelToOneInTenThousand) {
  for (int elements : {1, 2}) {
    PhysicalParams p = preset("ist-rig");
    p.joint_coulomb_friction_n_m = 0.0;
    p.joint_static_friction_n_m = 0.0;
    SimulatorOptions o;
    o.elements = elements;
    Simulator sim(p, o);
    const LinearModel d =
        c2d(sim.link().state_space({OutputChannel::kTip, OutputChannel::kGauge1}), 1e-3);
    VectorXd x = VectorXd::Zero(d.states());
    double worst_tip = 0, scale_tip = 0, worst_g = 0, scale_g = 0;
    for (int k = 0; k < 1000; ++k) {
      const double u = 1e-3 * std::sin(2 * M_PI * 3.0 * k * 1e-3) + ((k / 100) % 2 ? 5e-4 : 0.0);
      sim.step(u);
      x = d.a() * x + d.b() * u;
      const VectorXd yl = d.c() * x;
      worst_tip = std::max(worst_tip, std::abs(sim.tip_displacement_m() - yl(0)));
      scale_tip = std::max(scale_tip, std::abs(yl(0)));
      worst_g = std::max(worst_g, std::abs(sim.curvature_per_m(p.gauge_positions_m[0]) - yl(1)));
      scale_g = std::max(scale_g, std::abs(yl(1)));
    }
    EXPECT_LT(worst_tip, 1e-4 * scale_tip) << "elements " << elements;
    EXPECT_LT(worst_g, 1e-4 * scale_g) << "elements " << elements;
  }
}

TEST(Simulator, EnergyDriftBelowOnePpmOverTenSecondsWithoutDampingFrictionOrTorque) {
  for (int elements : {1, 2}) {
    SimulatorOptions o;
    o.elements = elements;
    const test::EnergyDrift d = test::energy_drift_of_a_spinning_release(o);
    EXPECT_LT(d.worst_relative, 1e-6) << "elements " << elements;
    EXPECT_GT(std::abs(d.final_hub_angle_rad), 20.0);  // it really did spin
  }
}

// Angular momentum about the joint: d/dt (dT/dtheta') = tau - b theta' holds exactly for the
// nonlinear model without structural damping, so p(t) = tau t - b theta(t) from rest.
TEST(Simulator, PureViscousJointSatisfiesMomentumBalanceExactly) {
  PhysicalParams p = preset("ist");
  p.joint_viscous_friction_n_m_s_per_rad = 0.01;
  SimulatorOptions o;
  o.structural_damping = false;
  Simulator sim(p, o);
  const MatrixXd& m = sim.link().mass();
  const int ne = sim.link().dofs() - 1;
  MatrixXd g = sim.link().elastic_mass() -
               sim.link().geometric_stiffness_per_rate2().bottomRightCorner(ne, ne);
  const double tau = 0.05;
  for (int k = 0; k < 2000; ++k) {
    sim.step(tau);
    const auto& s = sim.state();
    const VectorXd w = s.q.tail(ne);
    const double momentum = m.row(0).dot(s.qdot) + w.dot(g * w) * s.qdot(0);
    const double expected = tau * s.time_s - p.joint_viscous_friction_n_m_s_per_rad * s.q(0);
    ASSERT_NEAR(momentum, expected, 1e-7 * std::abs(tau * s.time_s) + 1e-12) << "t " << s.time_s;
  }
}

TEST(Simulator, PureViscousRigidLimitMatchesFirstOrderClosedForm) {
  PhysicalParams p = rigid_like(preset("ist"));
  const double b = 0.02, tau = 0.03;
  p.joint_viscous_friction_n_m_s_per_rad = b;
  Simulator sim(p);
  const double j = p.rigid_inertia_kg_m2();
  for (int k = 0; k < 3000; ++k) {
    sim.step(tau);
    const double t = sim.time_s();
    if (t < 0.05) continue;  // the stiff beam's start-up transient has decayed by then
    const double rate = tau / b * (1.0 - std::exp(-b * t / j));
    const double angle = tau / b * (t - j / b * (1.0 - std::exp(-b * t / j)));
    ASSERT_NEAR(sim.hub_rate_rad_s(), rate, 1e-4 * rate) << "t " << t;
    // The hub leads the rigid body by the beam's quasi-static bending under acceleration
    // (~tau / (J omega_1^2) ~ 1e-7 rad here): an absolute allowance.
    ASSERT_NEAR(sim.hub_angle_rad(), angle, 1e-4 * angle + 2e-6) << "t " << t;
  }
}

TEST(Simulator, HubStaysStillBelowBreakawayTorqueAndMovesAbove) {
  PhysicalParams p = preset("ist-rig");  // Coulomb 5e-3, stiction 6e-3 N m
  Simulator sim(p);
  for (int k = 0; k < 500; ++k) {
    const SimStep s = sim.step(5.5e-3);  // between Coulomb and break-away
    ASSERT_TRUE(s.stuck);
    ASSERT_EQ(sim.hub_angle_rad(), 0.0);
    ASSERT_NEAR(s.friction_torque_n_m, -5.5e-3, 1e-12);
  }
  // The beam may still vibrate while the hub is held: here it stays at rest too.
  EXPECT_EQ(sim.tip_displacement_m(), 0.0);
  const SimStep s = sim.step(6.5e-3);
  EXPECT_FALSE(s.stuck);
  EXPECT_EQ(s.friction_switches, 0);  // break-away decided at the sample instant
  for (int k = 0; k < 100; ++k) sim.step(6.5e-3);
  EXPECT_GT(sim.hub_angle_rad(), 0.0);
}

// A hub coasting against Coulomb + viscous friction stops at t = J/b ln(1 + b w0 / Fc) (rigid
// limit) and then stays stuck.
TEST(Simulator, CoastingHubStopsAtClosedFormTimeAndSticks) {
  PhysicalParams p = rigid_like(preset("ist"));
  const double fc = 0.01, b = 0.005, w0 = 2.0;
  p.joint_coulomb_friction_n_m = fc;
  p.joint_static_friction_n_m = 0.012;
  p.joint_viscous_friction_n_m_s_per_rad = b;
  Simulator sim(p);
  VectorXd q = VectorXd::Zero(3), qd = VectorXd::Zero(3);
  qd(0) = w0;
  sim.reset({q, qd, 0.0});
  const double j = p.rigid_inertia_kg_m2();
  const double t_stop = j / b * std::log(1.0 + b * w0 / fc);
  const double angle_stop = (j * w0 - fc * t_stop) / b;  // momentum balance
  double t_stuck = -1.0;
  for (int k = 0; k < 2000; ++k) {
    const SimStep s = sim.step(0.0);
    if (s.stuck && t_stuck < 0) t_stuck = s.time_s;
  }
  ASSERT_GT(t_stuck, 0.0);
  EXPECT_NEAR(t_stuck, t_stop, 1e-3 + 1e-9);  // first sample instant after the stop
  EXPECT_TRUE(sim.stuck());
  EXPECT_EQ(sim.hub_rate_rad_s(), 0.0);
  EXPECT_NEAR(sim.hub_angle_rad(), angle_stop, 1e-4 * angle_stop);
}

TEST(Simulator, TorqueLimitIsRespectedAndSaturationReported) {
  PhysicalParams p = preset("ist-rig");
  Simulator a(p), b(p);
  const double lim = p.torque_limit_n_m;
  SimStep s = a.step(10.0);
  b.step(lim);
  EXPECT_TRUE(s.saturated);
  EXPECT_EQ(s.applied_torque_n_m, lim);
  EXPECT_EQ(s.commanded_torque_n_m, 10.0);
  EXPECT_TRUE(test::matrices_near(a.state().q, b.state().q, 1e-12, 1e-15));
  s = a.step(-7.0);
  EXPECT_EQ(s.applied_torque_n_m, -lim);
  s = a.step(0.5 * lim);
  EXPECT_FALSE(s.saturated);
  EXPECT_EQ(s.applied_torque_n_m, 0.5 * lim);
}

TEST(Simulator, ValidityWatchStopsLargeDeflectionWithClearMessage) {
  PhysicalParams p = preset("ist");
  Simulator sim(p);
  bool thrown = false;
  for (int k = 0; k < 2000 && !thrown; ++k) {
    try {
      sim.step(2.0);
    } catch (const ValidityError& e) {
      thrown = true;
      const std::string msg = e.what();
      EXPECT_NE(msg.find("tip deflection"), std::string::npos) << msg;
      EXPECT_NE(msg.find("quadratic"), std::string::npos) << msg;
      // The last valid state is kept.
      EXPECT_LE(std::abs(sim.tip_deflection_m()), 0.1 * p.beam_length_m);
    }
  }
  EXPECT_TRUE(thrown);
  // reset() brings it back.
  sim.reset();
  EXPECT_NO_THROW(sim.step(0.01));
}

TEST(Simulator, ValidityWatchRejectsMassMatrixLosingDefiniteness) {
  // Geometric stiffness dominates w^T G w for a bent beam; a high determinant margin makes the
  // watch trigger before the deflection limit.
  PhysicalParams p = preset("ist");
  SimulatorOptions o;
  o.min_mass_determinant_ratio = 0.999999;
  o.max_tip_deflection_fraction = 0.5;
  Simulator sim(p, o);
  VectorXd q = VectorXd::Zero(3);
  q(1) = 0.05;
  q(2) = 0.15;
  try {
    sim.reset({q, VectorXd(), 0.0});
    ADD_FAILURE() << "expected ValidityError";
  } catch (const ValidityError& e) {
    EXPECT_NE(std::string(e.what()).find("positive definiteness"), std::string::npos) << e.what();
  }
}

TEST(Simulator, RejectsBadOptionsAndStatesNamingThem) {
  SimulatorOptions o;
  o.sample_period_s = 0.0;
  try {
    Simulator sim(preset("ist"), o);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sample_period_s"), std::string::npos);
  }
  Simulator sim(preset("ist"));
  EXPECT_THROW(sim.reset({VectorXd::Zero(5), VectorXd(), 0.0}), std::invalid_argument);
  EXPECT_THROW(sim.step(std::nan("")), std::invalid_argument);
}

// Linearized about steady rotation Omega with w = 0, the elastic equations become
// b theta'' + M_ee w'' + (K_ee - Omega^2 G) w = 0 with the hub free (its equation is unchanged
// to first order), so the bending frequencies are the nonzero generalized eigenvalues of
// (blkdiag(0, K_ee - Omega^2 G), M). The simulated tip oscillation must ring at that frequency.
TEST(Simulator, CentrifugalStiffeningRaisesFirstBendingFrequencyAsPredicted) {
  PhysicalParams p = preset("ist");
  SimulatorOptions o;
  o.structural_damping = false;
  o.friction = false;
  Simulator sim(p, o);
  const auto& link = sim.link();
  const int n = link.dofs(), ne = n - 1;
  const double omega = 40.0;  // rad/s hub speed, comparable to the first bending frequency
  MatrixXd g = link.elastic_mass() - link.geometric_stiffness_per_rate2().bottomRightCorner(ne, ne);
  MatrixXd k_omega = link.stiffness();
  k_omega.bottomRightCorner(ne, ne) -= omega * omega * g;
  Eigen::GeneralizedSelfAdjointEigenSolver<MatrixXd> es(k_omega, link.mass());
  const double predicted = std::sqrt(es.eigenvalues()(1));
  const double at_rest = link.natural_frequencies_rad_s()(0);
  ASSERT_GT(predicted, at_rest * 1.02);  // the effect is well above the test's resolution

  // Excite the first rotating mode only: q = eps * phi_1, on top of the steady spin.
  VectorXd phi = es.eigenvectors().col(1);
  phi /= link.deflection_row(p.beam_length_m).dot(phi);
  VectorXd q = 1e-3 * phi, qd = VectorXd::Zero(n);
  qd(0) = omega;
  sim.reset({q, qd, 0.0});
  std::vector<double> crossings;
  double prev = sim.tip_deflection_m();
  for (int k = 0; k < 2000; ++k) {
    sim.step(0.0);
    const double now = sim.tip_deflection_m();
    if ((prev < 0) != (now < 0)) crossings.push_back(sim.time_s() - 1e-3 * now / (now - prev));
    prev = now;
  }
  ASSERT_GE(crossings.size(), 20u);
  const double half_period = (crossings.back() - crossings.front()) / (crossings.size() - 1);
  const double measured = M_PI / half_period;
  EXPECT_NEAR(measured, predicted, 2e-3 * predicted) << "at rest " << at_rest;
}

// Southwell form for the in-plane (lead-lag) bending of a beam clamped to a hub turning at a
// constant rate: omega^2 = omega_0^2 + (K1 + (r/L) K2 - 1) Omega^2, where (first-order
// perturbation with the exact clamped-free mode phi, x = s/L)
//   K1 = int_0^1 (1 - x^2)/2 phi'^2 dx / int phi^2,  K2 = int_0^1 (1 - x) phi'^2 / int phi^2
// (flapwise coefficients; the -1 is the in-plane softening of the w^T M_nn w term). Computed here
// by Simpson's rule from the analytic mode shape, independently of the finite elements.
double southwell_coefficient(bool radius_term) {
  const double beta = 1.8751040687119611;
  const double sigma = (std::cosh(beta) + std::cos(beta)) / (std::sinh(beta) + std::sin(beta));
  auto phi = [&](double x) {
    return std::cosh(beta * x) - std::cos(beta * x) -
           sigma * (std::sinh(beta * x) - std::sin(beta * x));
  };
  auto dphi = [&](double x) {
    return beta * (std::sinh(beta * x) + std::sin(beta * x) -
                   sigma * (std::cosh(beta * x) - std::cos(beta * x)));
  };
  const int m = 2000;
  double num = 0, den = 0;
  for (int i = 0; i <= m; ++i) {
    const double x = static_cast<double>(i) / m;
    const double wgt = (i == 0 || i == m) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    const double axial = radius_term ? (1.0 - x) : 0.5 * (1.0 - x * x);
    num += wgt * axial * dphi(x) * dphi(x);
    den += wgt * phi(x) * phi(x);
  }
  return num / den;
}

TEST(Simulator, ClampedHubStiffeningMatchesSouthwellCoefficients) {
  PhysicalParams p = preset("ist");
  p.hub_inertia_kg_m2 = 1e9;  // the hub turns at a prescribed rate
  FlexibleLinkModel link(p, 8);
  const int ne = link.dofs() - 1;
  const MatrixXd mee = link.elastic_mass();
  const MatrixXd kee = link.stiffness().bottomRightCorner(ne, ne);
  const MatrixXd g = mee - link.geometric_stiffness_per_rate2().bottomRightCorner(ne, ne);
  auto first = [&](double omega) {
    Eigen::GeneralizedSelfAdjointEigenSolver<MatrixXd> es(kee - omega * omega * g, mee);
    return es.eigenvalues()(0);
  };
  const double w0sq = first(0.0);
  const double omega = 0.05 * std::sqrt(w0sq);
  const double k_measured = (first(omega) - w0sq) / (omega * omega);
  const double k1 = southwell_coefficient(false), k2 = southwell_coefficient(true);
  EXPECT_NEAR(k1, 1.193, 1e-3);  // the textbook value for the uniform cantilever
  const double k_southwell = k1 + p.hub_radius_m / p.beam_length_m * k2 - 1.0;
  EXPECT_NEAR(k_measured, k_southwell, 2e-3 * (1.0 + k_southwell));
}

TEST(Simulator, SameInputsGiveBitIdenticalTrajectories) {
  PhysicalParams p = preset("ist-rig");
  Simulator a(p), b(p);
  for (int k = 0; k < 300; ++k) {
    const double u = 0.05 * std::sin(0.05 * k) + (k % 37 == 0 ? 0.02 : 0.0);
    a.step(u);
    b.step(u);
  }
  EXPECT_EQ(a.state().q, b.state().q);
  EXPECT_EQ(a.state().qdot, b.state().qdot);
}

}  // namespace
}  // namespace flexid::model
