#include "flexid/control/stable_inversion.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/polynomial.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::control {
namespace {

model::LinearModel ist_tip() {
  return model::FlexibleLinkModel(model::preset("ist"), 1).state_space();
}

// Max |y - y_d| of the linear model driven by u_ol (RK4, 10 us steps), during [0, tf] and after.
struct Replay {
  double during = 0, after = 0, u_after_max = 0;
};
Replay replay(const model::LinearModel& g, const InversionPlan& plan, double t_end,
              int substeps = 50) {
  const double ts = 1e-3;
  const int samples = static_cast<int>(t_end / ts) + 1;
  const Eigen::MatrixXd x = simulate_continuous(
      g, [&](double t) { return plan.input(t); }, ts, samples, substeps);
  Replay r;
  for (int k = 0; k < samples; ++k) {
    const double t = k * ts;
    const double y = (g.c().row(0) * x.row(k).transpose())(0);
    const double e = std::abs(y - plan.output(t));
    if (t <= plan.tf_s)
      r.during = std::max(r.during, e);
    else
      r.after = std::max(r.after, e);
    if (t > plan.tf_s) r.u_after_max = std::max(r.u_after_max, std::abs(plan.input(t)));
  }
  return r;
}

TEST(StableInversion, SeedSection311ExampleMatchesClosedForm) {
  // u' - alpha u = y (seed eq. 3.11): y/u = s - alpha, y_d = a1 + a2 t (eq. 3.12).
  const double alpha = 3.0, y0 = 0.4, u0 = -0.2;
  model::TransferFunction g{Eigen::Vector2d(1.0, -alpha), Eigen::VectorXd::Ones(1)};
  InversionTask task;
  task.tf_s = 1.0;
  task.y0 = y0;
  task.initial_output_conditions = 1;
  task.final_output_conditions = 0;
  task.initial_input_derivatives = {u0};
  task.hold_after_tf = false;
  const InversionPlan plan = plan_stable_inversion(g, task);
  ASSERT_EQ(plan.output_coefficients.size(), 2);
  // Seed eq. (3.15) (with A_1 = u0 + a1/alpha + a2/alpha^2, eq. 3.13; eq. 3.15 misprints alpha).
  const double a1 = y0, a2 = alpha * alpha * (-u0 - y0 / alpha);
  EXPECT_NEAR(plan.output_coefficients(0), a1, 1e-12);
  EXPECT_NEAR(plan.output_coefficients(1), a2, 1e-12);
  // Seed eq. (3.14).
  EXPECT_NEAR(plan.particular_coefficients(0), -(a1 / alpha + a2 / (alpha * alpha)), 1e-12);
  EXPECT_NEAR(plan.particular_coefficients(1), -a2 / alpha, 1e-12);
  EXPECT_NEAR(std::abs(plan.transient_coefficients(0)), 0.0, 1e-12);
  // u(t) = B1 + B2 t exactly, u(0) = u0.
  EXPECT_NEAR(plan.input(0.0), u0, 1e-12);
  EXPECT_NEAR(plan.input(0.7), -(a1 / alpha + a2 / (alpha * alpha)) - a2 / alpha * 0.7, 1e-12);
}

TEST(StableInversion, IstPlanCancelsUnstableModesAndReplaysExactly) {
  const model::LinearModel g = ist_tip();
  InversionTask task;
  task.tf_s = 2.7;
  task.yf = -0.35;
  const InversionPlan plan = plan_stable_inversion(g, task);
  EXPECT_EQ(plan.conditions, 16);
  EXPECT_LE(plan.unstable_mode_residual, 1e-9);
  EXPECT_LE(plan.post_unstable_mode_residual, 1e-9);
  // Bernstein basis in normalized time vs. monomials of t (seed eq. 3.19).
  EXPECT_LT(plan.condition_number, 1e8);
  EXPECT_GT(plan.monomial_condition_number, 1e4 * plan.condition_number);
  // The 12 conditions of seed eq. (3.20).
  for (int k = 0; k <= 3; ++k)
    EXPECT_NEAR(plan.output(1e-12, k) * 0 + plan.output_coefficients(k), 0.0, 1e-12);
  EXPECT_NEAR(plan.output(2.7 - 1e-9), -0.35, 1e-9);
  for (int k = 1; k <= 5; ++k) {
    const double scale = 0.35 / std::pow(2.7, k);
    EXPECT_NEAR(plan.output(2.7 - 1e-12, k), 0.0, 1e-6 * scale) << k;
  }
  const Replay r = replay(g, plan, 4.0);
  EXPECT_LE(r.during, 1e-6 * 0.35);
  EXPECT_LE(r.after, 1e-6 * 0.35);
  EXPECT_LE(std::abs(plan.input(4.0)), 1e-9);
  // Torque scale: with the correct gain (seed eq. 4.23), 1.74 x the seed's fig. 3.2 peak 0.012.
  const Eigen::VectorXd u = plan.tabulate_input(1e-3, 4.0);
  EXPECT_GT(u.cwiseAbs().maxCoeff(), 0.005);
  EXPECT_LT(u.cwiseAbs().maxCoeff(), 0.1);
  for (int k = 0; k < u.size(); k += 37) EXPECT_NEAR(u(k), plan.input(k * 1e-3), 1e-12);
}

TEST(StableInversion, SeedEq320ConstraintsAloneDoNotTrackFromRest) {
  // Seed eq. (3.20) fixes only y^(0..3)(0) and nothing about the unstable modes at tf: the plan
  // exists (12 coefficients) but either the replay misses y_d or the input grows after tf.
  const model::LinearModel g = ist_tip();
  const InversionPlan plan = plan_stable_inversion(g, seed_eq320_task(2.7, -0.35));
  EXPECT_EQ(plan.conditions, 12);
  EXPECT_LE(plan.unstable_mode_residual, 1e-9);
  EXPECT_GT(plan.post_unstable_mode_residual, 1e-6);
}

TEST(StableInversion, RandomSystemsWithStableAndUnstableZerosReplayExactly) {
  std::mt19937 rng(42);
  // Zeros with |z| tf >= 4.5: the unstable-mode conditions weigh the polynomial's extrapolation
  // over ~1/|z|, so much slower zeros make the plan itself ill-conditioned (reported).
  std::uniform_real_distribution<double> u(1.5, 4.0);
  for (int trial = 0; trial < 8; ++trial) {
    // Poles: stable, lightly damped; zeros: mixed signs, one complex pair on odd trials.
    Eigen::VectorXcd poles(4), zeros(trial % 2 ? 3 : 2);
    poles << std::complex<double>(-u(rng), 3 * u(rng)), 0.0, 0.0, 0.0;
    poles(1) = std::conj(poles(0));
    poles(2) = -u(rng);
    poles(3) = -2 * u(rng);
    zeros(0) = u(rng);
    zeros(1) = -u(rng);
    if (trial % 2) zeros(2) = (trial % 4 == 1 ? 1.0 : -1.0) * u(rng);
    model::TransferFunction tf{2.0 * model::poly_from_roots(zeros), model::poly_from_roots(poles)};
    const model::LinearModel g = model::LinearModel::from_transfer_function(tf);
    InversionTask task;
    task.tf_s = 3.0;
    task.yf = 0.5;
    const InversionPlan plan = plan_stable_inversion(tf, task);
    EXPECT_LE(plan.unstable_mode_residual, 1e-9) << trial;
    const Replay r = replay(g, plan, 12.0, 10);
    EXPECT_LE(r.during, 1e-6 * 0.5) << trial;
    EXPECT_LE(r.after, 1e-6 * 0.5) << trial;
  }
}

TEST(StableInversion, ManyModePlansInSpecialCoordinatesTrackTheirOwnModelFromRest) {
  // The IST rig beam on 8 elements, truncated to K flexible modes: from 4 modes the
  // transfer-function form's conditions are dependent and the plan is made in special
  // coordinates (seed App. A); at 7 modes (zeros to 1.8e3 rad/s) the fastest unstable zeros are
  // replaced by end pins. Replayed by RK4 on the truncated model, each tracks y_d and comes to
  // rest with a continuous input. Before u_p was formed on control points, its monomials
  // (coefficients to 4e7 for values of 0.05 N m) put a 6.7e-3 N m step into u at tf and the
  // 7-mode replay drifted 62 mm from 0.3 m.
  const model::FlexibleLinkModel beam(model::preset("ist-rig"), 8);
  InversionTask task;
  task.tf_s = 1.5;
  task.yf = 0.3;
  for (int modes : {4, 5, 7}) {
    const model::LinearModel g = beam.modal_state_space({model::OutputChannel::kTip}, modes).model;
    const InversionPlan plan = plan_stable_inversion(g, task);
    EXPECT_TRUE(plan.special_coordinates) << modes;
    if (modes == 7) {
      EXPECT_GT(plan.fast_zeros_replaced, 0);
    }
    const Replay r = replay(g, plan, 4.0);
    // Measured: 3e-11, 7e-9, 7e-8 m during; 1e-10, 1.2e-7, 1.1e-6 m by 4 s.
    EXPECT_LE(r.during, 1e-6 * task.yf) << modes;
    EXPECT_LE(r.after, 1e-5 * task.yf) << modes;
    const Eigen::VectorXd u = plan.tabulate_input(1e-4, 2.0);
    const double u_max = u.cwiseAbs().maxCoeff();
    EXPECT_LE(std::abs(plan.input(task.tf_s * (1 - 1e-12)) - plan.input(task.tf_s * (1 + 1e-12))),
              1e-6 * u_max)
        << modes;
    EXPECT_LE(std::abs(plan.input(4.0) - plan.u_final), 1e-9 * u_max) << modes;
  }
}

// The tables (evaluated four samples at a time) are the plan at every sample: output and its
// derivatives against output(t) (de Casteljau, another algorithm), input against input(t), on
// sample counts that leave a remainder of four and run past tf; for a plan on monomials (the
// IST transfer function) and one on control points (special coordinates).
TEST(InversionPlanTables, EqualThePlanEvaluatedAtEverySample) {
  InversionTask ist_task;
  ist_task.tf_s = 2.7;
  ist_task.yf = -0.35;
  const model::FlexibleLinkModel beam(model::preset("ist-rig"), 8);
  InversionTask beam_task;
  beam_task.tf_s = 1.5;
  beam_task.yf = 0.3;
  const InversionPlan plans[] = {
      plan_stable_inversion(ist_tip(), ist_task),
      plan_stable_inversion(beam.modal_state_space({model::OutputChannel::kTip}, 5).model,
                            beam_task)};
  EXPECT_EQ(plans[0].particular_control_points.size(), 0);
  EXPECT_GT(plans[1].particular_control_points.size(), 0);
  for (const InversionPlan& plan : plans) {
    const double ts = 7e-4, t_end = plan.tf_s + 0.4003;
    const Eigen::VectorXd u = plan.tabulate_input(ts, t_end);
    const double u_scale = u.cwiseAbs().maxCoeff();
    for (Eigen::Index i = 0; i < u.size(); ++i) {
      ASSERT_NEAR(u(i), plan.input(static_cast<double>(i) * ts), 1e-10 * u_scale) << "sample " << i;
    }
    for (int k = 0; k <= 2; ++k) {
      const Eigen::VectorXd y = plan.tabulate_output(ts, t_end, k);
      ASSERT_EQ(y.size(), u.size());
      const double y_scale = std::max(1e-12, y.cwiseAbs().maxCoeff());
      for (Eigen::Index i = 0; i < y.size(); ++i) {
        ASSERT_NEAR(y(i), plan.output(static_cast<double>(i) * ts, k), 1e-10 * y_scale)
            << "derivative " << k << ", sample " << i;
      }
    }
  }
}

TEST(StableInversion, ImaginaryAxisZerosAreCancelled) {
  // Zeros +-2j (e.g. a collocated absorber): u must not ring at 2 rad/s.
  model::TransferFunction tf{Eigen::Vector3d(1, 0, 4),
                             model::poly_from_roots(Eigen::Vector4cd(-1, -2, -3, -4))};
  InversionTask task;
  task.tf_s = 4.0;
  task.yf = 1.0;
  const InversionPlan plan = plan_stable_inversion(tf, task);
  EXPECT_LE(plan.unstable_mode_residual, 1e-9);
  const Replay r = replay(model::LinearModel::from_transfer_function(tf), plan, 8.0, 10);
  EXPECT_LE(r.during, 1e-6);
  EXPECT_LE(r.u_after_max, std::abs(plan.u_final) + 1e-9);
}

TEST(StableInversion, RejectsZeroAtOriginWhenHoldingNonzeroOutput) {
  model::TransferFunction tf{Eigen::Vector2d(1, 0), Eigen::Vector3d(1, 3, 2)};
  InversionTask task;
  task.tf_s = 1.0;
  task.yf = 1.0;
  EXPECT_THROW(plan_stable_inversion(tf, task), std::domain_error);
}

TEST(StableInversion, RejectsBadTask) {
  InversionTask task;
  task.tf_s = -1;
  EXPECT_THROW(plan_stable_inversion(ist_tip(), task), std::invalid_argument);
  task.tf_s = 1;
  task.yf = NAN;
  EXPECT_THROW(plan_stable_inversion(ist_tip(), task), std::invalid_argument);
}

}  // namespace
}  // namespace flexid::control
