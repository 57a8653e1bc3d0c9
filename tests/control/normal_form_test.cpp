#include "flexid/control/normal_form.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <map>
#include <random>

#include "flexid/control/closed_loop.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/polynomial.hpp"
#include "flexid/model/simulator.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::control {
namespace {

using flexid::test::roots_near;

model::LinearModel ist_model(const char* preset = "ist") {
  using model::OutputChannel;
  return model::FlexibleLinkModel(model::preset(preset), 1)
      .state_space({OutputChannel::kTip, OutputChannel::kHub, OutputChannel::kGauge1,
                    OutputChannel::kGauge2, OutputChannel::kGauge3});
}

InversionTask task(double tf, double yf) {
  InversionTask t;
  t.tf_s = tf;
  t.yf = yf;
  return t;
}

double max_abs_diff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

TEST(PlannedTrajectory, ClosedFormEqualsFineRk4ReplayOnIstModel) {
  const model::LinearModel g = ist_model();
  const InversionPlan plan = plan_stable_inversion(g, task(2.7, -0.35), 0, 0);
  const int samples = 4000;
  const PlannedTrajectory cf = planned_trajectory(plan, g, 1e-3, samples);
  ASSERT_TRUE(cf.closed_form);
  EXPECT_LT(cf.dropped_unstable_part, 1e-8);
  const Eigen::MatrixXd rk = simulate_continuous(
      g, [&](double t) { return plan.input(t); }, 1e-3, samples, 50);
  const double scale = rk.cwiseAbs().maxCoeff();
  // The replay carries the plan's own rounding (condition number ~3e7): 1e-7 relative.
  EXPECT_LE(max_abs_diff(cf.x, rk), 1e-7 * scale);
  EXPECT_LE(max_abs_diff(cf.u, plan.tabulate_input(1e-3, (samples - 1) * 1e-3)), 0.0);
  // The tip output of the closed-form state is the plan, during and after the motion.
  for (int k = 0; k < samples; k += 7) {
    EXPECT_NEAR(g.c().row(0).dot(cf.x.row(k)), plan.output(k * 1e-3), 1e-9 * 0.35) << k;
  }
}

TEST(PlannedTrajectory, ClosedFormEqualsReplayOnRandomNonminimumPhaseSystems) {
  std::mt19937 rng(17);
  std::normal_distribution<double> nd(0, 1);
  for (int trial = 0; trial < 8; ++trial) {
    const int n = 3 + trial % 4, m = 1 + trial % (n - 1);
    Eigen::VectorXcd zeros(m), poles(n);
    for (int i = 0; i < m; ++i) zeros(i) = (i % 2 ? 1.0 : -1.0) * (1.0 + 3.0 * std::abs(nd(rng)));
    for (int i = 0; i < n; ++i) poles(i) = -0.5 - 2.0 * std::abs(nd(rng));
    model::TransferFunction tf{model::poly_from_roots(zeros), model::poly_from_roots(poles)};
    const model::LinearModel g = model::LinearModel::from_transfer_function(tf);
    const InversionPlan plan = plan_stable_inversion(g, task(3.0, 1.0), 0, 0);
    const int samples = 5000;
    const PlannedTrajectory cf = planned_trajectory(plan, g, 1e-3, samples);
    ASSERT_TRUE(cf.closed_form) << trial;
    const Eigen::MatrixXd rk = simulate_continuous(
        g, [&](double t) { return plan.input(t); }, 1e-3, samples, 40);
    // Both agree to the plan's own accuracy: compare with how well the replay tracks y_d.
    double replay_err = 0, cf_err = 0;
    for (int k = 0; k < samples; ++k) {
      replay_err =
          std::max(replay_err, std::abs(g.c().row(0).dot(rk.row(k)) - plan.output(k * 1e-3)));
      cf_err = std::max(cf_err, std::abs(g.c().row(0).dot(cf.x.row(k)) - plan.output(k * 1e-3)));
    }
    EXPECT_LE(cf_err, 1e-9) << trial;
    EXPECT_LE(max_abs_diff(cf.x, rk), 1e-6 * rk.cwiseAbs().maxCoeff() + 100 * replay_err)
        << trial << " cond " << plan.condition_number << " replay error " << replay_err;
  }
}

TEST(PlannedTrajectory, ClosedFormEqualsReplayOnManyModePlansInSpecialCoordinates) {
  // 8-element beam truncated to 4, 5 and 7 flexible modes (special-coordinate plans, fast zeros
  // replaced at 7). Evaluated on monomials, the zero dynamics' polynomial lost 1e-5 absolute
  // (a quarter of the top mode's state) just before tf at 7 modes; on the Bernstein basis the
  // closed form agrees with the replay to the replay's own drift (measured 2e-11, 2.2e-8, 2.0e-7).
  const model::FlexibleLinkModel beam(model::preset("ist-rig"), 8);
  for (int modes : {4, 5, 7}) {
    const model::LinearModel g = beam.modal_state_space({model::OutputChannel::kTip}, modes).model;
    const InversionPlan plan = plan_stable_inversion(g, task(1.5, 0.3), 0, 0);
    const int samples = 4001;
    const PlannedTrajectory cf = planned_trajectory(plan, g, 1e-3, samples);
    ASSERT_TRUE(cf.closed_form) << modes;
    const Eigen::MatrixXd rk = simulate_continuous(
        g, [&](double t) { return plan.input(t); }, 1e-3, samples, 50);
    EXPECT_LE(max_abs_diff(cf.x, rk), 1e-5 * rk.cwiseAbs().maxCoeff()) << modes;
    for (int k = 0; k < samples; k += 13) {
      EXPECT_NEAR(g.c().row(0).dot(cf.x.row(k)), plan.output(k * 1e-3), 1e-8 * 0.3)
          << modes << " " << k;
    }
  }
}

TEST(PlannedTrajectory, RowsOfTheTrajectoryEqualTheRowsOfItsFullStateInClosedFormAndReplay) {
  // planned_trajectory_rows forms rows x_d(kT) chunk by chunk (256 samples) without the state
  // trajectory; across chunk borders and the motion's end it must equal rows x of the full one,
  // for the closed form (IST plan) and the replay fallback (seed eq. 3.20's set).
  const model::LinearModel g = ist_model();
  Eigen::MatrixXd rows(2, g.states());
  rows.row(0) = g.c().row(1);
  rows.row(1) = g.c().row(1) * g.a();
  for (const InversionPlan& plan : {plan_stable_inversion(g, task(2.7, -0.35), 0, 0),
                                    plan_stable_inversion(g, seed_eq320_task(2.7, -0.35), 0, 0)}) {
    const int samples = 3701;  // 14 full chunks and a partial one; tf falls inside chunk 10
    const PlannedTrajectory full = planned_trajectory(plan, g, 1e-3, samples);
    const PlannedTrajectory part = planned_trajectory_rows(plan, g, rows, 1e-3, samples);
    EXPECT_EQ(part.closed_form, full.closed_form);
    EXPECT_EQ(part.x.size(), 0);
    EXPECT_EQ(part.u.size(), 0);
    ASSERT_EQ(part.projected.rows(), 2);
    ASSERT_EQ(part.projected.cols(), samples);
    const Eigen::MatrixXd expect = rows * full.x.transpose();
    EXPECT_LE(max_abs_diff(part.projected, expect), 1e-12 * expect.cwiseAbs().maxCoeff())
        << "closed form " << full.closed_form;
    EXPECT_EQ(part.dropped_unstable_part, full.dropped_unstable_part);
  }
  EXPECT_THROW(planned_trajectory_rows(plan_stable_inversion(g, task(2.7, -0.35), 0, 0), g,
                                       Eigen::MatrixXd::Ones(1, 3), 1e-3, 10),
               std::invalid_argument);
}

TEST(PlannedTrajectory, SeedConstraintSetIsNotExactFromRestAndFallsBackToReplay) {
  const model::LinearModel g = ist_model();
  const InversionPlan plan = plan_stable_inversion(g, seed_eq320_task(2.7, -0.35), 0, 0);
  const PlannedTrajectory cf = planned_trajectory(plan, g, 1e-3, 100);
  EXPECT_FALSE(cf.closed_form);
  EXPECT_TRUE(cf.x.allFinite());
}

TEST(Inversion, ClosedFormTablesMatchTheRk4TablesOfTheReplay) {
  const model::LinearModel g = ist_model();
  InversionDesignOptions o;
  o.task = task(2.7, -0.35);
  const InversionDesign d = design_inversion(g, o);
  const Eigen::MatrixXd rk = simulate_continuous(
      g, [&](double t) { return d.plan.input(t); }, 1e-3, static_cast<int>(d.u_table.size()), 50);
  const int hub = find_output(g, "hub");
  const Eigen::VectorXd theta = rk * g.c().row(hub).transpose();
  const Eigen::VectorXd rate = rk * (g.c().row(hub) * g.a()).transpose();
  EXPECT_LE(max_abs_diff(d.theta_table, theta), 1e-7 * theta.cwiseAbs().maxCoeff());
  EXPECT_LE(max_abs_diff(d.theta_rate_table, rate), 1e-7 * rate.cwiseAbs().maxCoeff());
}

// Seed ch. 5 joint-angle -> tip model, the kind identification delivers: a discrete transfer
// function (Tustin of the continuous one at 1 ms) turned back into continuous time by d2c.
TEST(Inversion, JointReferencePlanFromAnIdentifiedStyleTustinModel) {
  Eigen::VectorXd num(6), den(7);
  num << 0.9422, -1481, -4.955e6, 7.761e9, -9.703e10, 9.118e12;
  den << 1, 1625, 7.281e5, 2.544e8, 3.918e10, 1.168e11, 1.603e13;
  // Realized in milliseconds (s = 1000 s'), A = 1000 A', B = 1000 B': the companion form in
  // seconds has entries up to 1.6e13 and its Markov parameters drown in rounding.
  const double k = 1000.0;
  Eigen::VectorXd ns(6), ds(7);
  for (int i = 0; i < 6; ++i) ns(i) = num(i) / std::pow(k, i + 1);
  for (int i = 0; i < 7; ++i) ds(i) = den(i) / std::pow(k, i);
  const model::LinearModel ms = model::LinearModel::from_transfer_function({ns, ds});
  const model::LinearModel cont(ms.a() * k, ms.b() * k, ms.c(), ms.d());
  model::DiscretizationOptions tustin;
  tustin.method = model::DiscretizationMethod::kTustin;
  // What identification hands over: the discrete transfer function, realized and mapped back.
  const model::TransferFunction dtf = model::c2d(cont, 1e-3, tustin).transfer_function();
  const model::LinearModel disc = model::LinearModel::from_transfer_function(dtf);
  const model::LinearModel ident = model::d2c(disc, tustin);
  EXPECT_GT(disc.sample_period_s(), 0.0);
  // Static gain: tip displacement per joint radian (about the link length).
  EXPECT_NEAR(ident.dc_gain(), 9.118e12 / 1.603e13, 1e-6);
  EXPECT_TRUE(roots_near(ident.poles(), cont.poles(), 1e-6, 1e-6));
  InversionTask t = task(1.5, 0.2);
  const InversionPlan plan = plan_stable_inversion(ident, t, 0, 0);
  std::cout << "Tustin/d2c model: " << plan.conditions << " conditions, cond "
            << plan.condition_number << ", unstable-mode residual " << plan.unstable_mode_residual
            << "\n";
  int unstable = 0;
  for (bool u : plan.zero_unstable) unstable += u;
  EXPECT_GE(unstable, 1);
  EXPECT_LT(plan.unstable_mode_residual, 1e-8);
  // The planned joint reference theta_r(t) drives the identified model exactly onto y_d.
  const int samples = 2500;
  const PlannedTrajectory tr = planned_trajectory(plan, ident, 1e-3, samples);
  EXPECT_TRUE(tr.closed_form);
  double err = 0, umax = 0;
  for (int k = 0; k < samples; ++k) {
    const double y = ident.c().row(0).dot(tr.x.row(k)) + ident.d()(0, 0) * tr.u(k);
    err = std::max(err, std::abs(y - plan.output(k * 1e-3)));
    umax = std::max(umax, std::abs(tr.u(k)));
  }
  EXPECT_LE(err, 1e-6 * 0.2);
  EXPECT_TRUE(std::isfinite(umax));
  EXPECT_NEAR(tr.u(samples - 1), 0.2 / ident.dc_gain(), 1e-3);
}

TEST(NormalForm, ClosedLoopPolesAreTheChainPolesAndTheStabilizedZeroDynamics) {
  const model::LinearModel g = ist_model();
  NormalFormDesignOptions o;
  o.task = task(2.7, -0.35);
  const NormalFormDesign d = design_pf_normal(g, o);
  ASSERT_EQ(d.unstable_zeros, 2);
  EXPECT_EQ(d.scb.relative_degree, 2);
  // u = -K x + ...: K from the controller's chain rows.
  const int r = 2, n = g.states();
  const Eigen::RowVectorXd ctil = g.c().row(0) + d.f * d.scb.t.topRows(n - r);
  Eigen::RowVectorXd k = ctil * g.a() * g.a() + d.k_c(1) * ctil * g.a() + d.k_c(0) * ctil;
  k /= d.scb.beta;
  const Eigen::VectorXcd cl = Eigen::EigenSolver<Eigen::MatrixXd>(g.a() - g.b() * k).eigenvalues();
  Eigen::VectorXcd expected(n);
  expected << d.zero_dynamics_poles, -120.0, -120.0;
  // Double roots (stable zero and mirrored unstable zero coincide for the beam's +-a pairs):
  // sqrt(eps)-level splitting.
  EXPECT_TRUE(roots_near(cl, expected, 1e-5, 1e-3));
  // The unstable zeros are mirrored, the stable ones stay.
  Eigen::VectorXcd z = g.zeros(0, 0);
  for (Eigen::Index i = 0; i < z.size(); ++i) z(i) = {-std::abs(z(i).real()), z(i).imag()};
  EXPECT_TRUE(roots_near(d.zero_dynamics_poles, z, 1e-5, 1e-3));
  // Sampled zero dynamics (seed eq. 4.35).
  Eigen::VectorXcd ez(n - r);
  const Eigen::VectorXcd lz = Eigen::EigenSolver<Eigen::MatrixXd>(d.scb.a_aa).eigenvalues();
  for (Eigen::Index i = 0; i < lz.size(); ++i) ez(i) = std::exp(lz(i) * 1e-3);
  EXPECT_TRUE(roots_near(Eigen::EigenSolver<Eigen::MatrixXd>(d.a_zd).eigenvalues(), ez, 1e-10));
}

struct PfRun {
  ClosedLoopReport r;
  double max_zu = 0, min_rate = 1e9, final_gamma = 0, gamma_end = 0;
};

PfRun run_pf_normal(const NormalFormDesign& d, model::Simulator& sim, double duration,
                    std::function<double(double)> dist = {}) {
  ClosedLoopOptions co;
  co.duration_s = duration;
  co.motion_end_s = d.plan.tf_s;
  co.disturbance_torque = std::move(dist);
  PfRun out;
  out.r = run_closed_loop(*d.controller, sim, co);
  out.gamma_end = (d.path_table.rows() - 1) * d.gamma_step;
  // gamma' > 0 while the leader moves: gamma strictly increasing until its end.
  for (Eigen::Index k = 1; k < out.r.log.rows(); ++k) {
    const double g0 = out.r.log(k - 1, kLoopGamma), g1 = out.r.log(k, kLoopGamma);
    if (g0 < out.gamma_end - 1e-12) out.min_rate = std::min(out.min_rate, (g1 - g0) / 1e-3);
  }
  out.final_gamma = out.r.final_gamma;
  return out;
}

TEST(NormalForm, TracksThePlanExactlyOnTheLinearModelWithTheTrueState) {
  const model::LinearModel g = ist_model();
  NormalFormDesignOptions o;
  o.task = task(2.7, -0.35);
  const NormalFormDesign d = design_pf_normal(g, o);
  model::SimulatorOptions so;
  so.nonlinear = false;
  so.friction = false;
  model::Simulator sim(model::preset("ist"), so);
  const PfRun p = run_pf_normal(d, sim, 4.0);
  std::cout << "pf-normal, linear IST model: max error " << p.r.peak_error_m
            << " m, residual vibration " << p.r.residual_vibration_m << " m, peak torque "
            << p.r.peak_torque_n_m << " N m, final gamma " << p.final_gamma << "\n";
  EXPECT_TRUE(p.r.log.allFinite());
  EXPECT_LT(p.r.peak_error_m, 2e-3);
  EXPECT_LT(p.r.stationary_error_m, 1e-4);
  EXPECT_GT(p.min_rate, 0.0);
  EXPECT_NEAR(p.final_gamma, p.gamma_end, 1e-9);
}

// The desired path variable the rig logs (ctrl_gamma_ref_1) is the nominal timing t / tf, held
// at the path table's end, whatever the leader does to gamma itself.
TEST(NormalForm, DesiredPathVariableIsTheNominalTimingHeldAtTheEnd) {
  NormalFormDesignOptions o;
  o.task = task(2.7, -0.35);
  const NormalFormDesign d = design_pf_normal(ist_model(), o);
  const double gamma_end = (d.path_table.rows() - 1) * d.gamma_step;
  auto ws = d.controller->make_workspace();
  Measurement m;
  d.controller->reset(m, *ws);
  EXPECT_EQ(ws->gamma_ref_1, 0.0);
  for (int k = 0; k <= 5000; ++k) {
    m.time_s = k * 1e-3;
    d.controller->update(m, *ws);
    if (k == 1000) EXPECT_NEAR(ws->gamma_ref_1, 1.0 / 2.7, 1e-12);
  }
  EXPECT_NEAR(ws->gamma_ref_1, std::min(5.0 / 2.7, gamma_end), 1e-12);
}

TEST(NormalForm, NonlinearRigWithDisturbancesKeepsErrorAndZeroDynamicsBounded) {
  const model::LinearModel g = ist_model("ist-rig");
  NormalFormDesignOptions o;
  o.task = task(2.7, -0.35);
  const NormalFormDesign d = design_pf_normal(g, o);
  model::Simulator sim(model::preset("ist-rig"), {});
  const PfRun p =
      run_pf_normal(d, sim, 6.0, [](double t) { return (t > 1.0 && t < 1.5) ? 0.5 : 0.0; });
  std::cout << "pf-normal, nonlinear ist-rig, 0.5 N m pulse 1-1.5 s: max error " << p.r.peak_error_m
            << " m, stationary " << p.r.stationary_error_m << " m, residual vibration "
            << p.r.residual_vibration_m << " m, peak torque " << p.r.peak_torque_n_m
            << " N m, min gamma' " << p.min_rate << "\n";
  EXPECT_TRUE(p.r.log.allFinite());
  EXPECT_LT(p.r.peak_error_m, 0.05);
  EXPECT_LT(p.r.stationary_error_m, 2e-3);
  EXPECT_GT(p.min_rate, 0.0);
}

}  // namespace
}  // namespace flexid::control
