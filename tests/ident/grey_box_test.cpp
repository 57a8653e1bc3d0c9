#include "flexid/ident/grey_box.hpp"

#include <algorithm>

#include <gtest/gtest.h>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/lsim.hpp"
#include "flexid/model/params.hpp"
#include "flexid_test/matrix_compare.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

using flexid::test::matrices_near;

// Matches every true root to an estimated one (greedy nearest) and returns the worst relative
// error |est - true| / max(|true|, floor).
double worst_relative_root_error(const Eigen::VectorXcd& est, const Eigen::VectorXcd& truth,
                                 double floor) {
  std::vector<bool> used(est.size(), false);
  double worst = 0.0;
  for (Eigen::Index i = 0; i < truth.size(); ++i) {
    double best = 1e300;
    Eigen::Index bj = -1;
    for (Eigen::Index j = 0; j < est.size(); ++j) {
      if (!used[j] && std::abs(est(j) - truth(i)) < best) {
        best = std::abs(est(j) - truth(i));
        bj = j;
      }
    }
    if (bj < 0) return 1e300;
    used[bj] = true;
    worst = std::max(worst, best / std::max(std::abs(truth(i)), floor));
  }
  return worst;
}

struct Simulated {
  Eigen::MatrixXd q, qd, qdd;
  Eigen::VectorXd tau;
  model::LinearModel truth;
  Eigen::MatrixXd tip_row;
};

// The IST rig's linear model (preset "ist-rig": damping and joint viscous friction) driven by a
// random torque held over 10 ms, sampled at 0.5 ms as in seed sec. 4.3; q'' from the model's
// state equation at each sample (exact for a held input).
Simulated simulate_ist_rig(int samples, std::uint64_t seed) {
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 1);
  Simulated s;
  s.truth = link.state_space({model::OutputChannel::kTip});
  s.tip_row = s.truth.c().leftCols(3);
  const double ts = 0.5e-3;
  s.tau = sim::random_binary(samples, 0.05, seed, 20) + sim::gaussian(samples, 0.01, seed + 1);
  const model::LsimResult r = model::lsim(s.truth, s.tau, ts);
  s.q = r.x.leftCols(3);
  s.qd = r.x.rightCols(3);
  s.qdd = (r.x * s.truth.a().transpose() + s.tau * s.truth.b().transpose()).rightCols(3);
  return s;
}

TEST(FitGreyBox, RecoversPolesAndZerosOfTheIstRigLinearModel) {
  const Simulated s = simulate_ist_rig(4000, 7);
  const GreyBoxFit fit = fit_grey_box(s.q, s.qd, s.qdd, s.tau, 0.5e-3, s.tip_row,
                                      {.coulomb_friction = false});
  const Eigen::VectorXcd true_poles = s.truth.poles(), true_zeros = s.truth.zeros();
  EXPECT_LT(worst_relative_root_error(fit.continuous.poles(), true_poles, 1e-3), 0.02);
  EXPECT_LT(worst_relative_root_error(fit.continuous.zeros(), true_zeros, 1e-3), 0.02);
  // Noise-free data: the regression is exact, far tighter than 2 %.
  EXPECT_TRUE(matrices_near(fit.continuous.a(), s.truth.a(), 1e-6, 1e-6 * s.truth.a().norm()));
  EXPECT_GT(fit.acceleration_fit_percent.minCoeff(), 99.99);
  EXPECT_GT(fit.report.simulation_fit.percent, 99.0) << fit.report.full_report();
}

TEST(FitGreyBox, DiscreteModelsAreExactZohDiscretizationsAndResampleExactly) {
  const Simulated s = simulate_ist_rig(3000, 8);
  const GreyBoxFit fit = fit_grey_box(s.q, s.qd, s.qdd, s.tau, 0.5e-3, s.tip_row,
                                      {.coulomb_friction = false});
  const model::LinearModel exact_1ms = model::c2d(s.truth, 1e-3);
  EXPECT_TRUE(matrices_near(fit.discrete_1ms.a(), exact_1ms.a(), 1e-5, 1e-8));
  EXPECT_TRUE(matrices_near(fit.discrete_1ms.b(), exact_1ms.b(), 1e-5, 1e-10));
  // Resampling the 0.5 ms model to 1 ms (two held steps) equals the 1 ms model; the seed's
  // eqs. (4.55)-(4.56) instead double rows of A and B.
  const model::LinearModel resampled = model::resample(fit.discrete_0_5ms, 1e-3);
  EXPECT_TRUE(matrices_near(resampled.a(), fit.discrete_1ms.a(), 1e-9, 1e-12));
  EXPECT_TRUE(matrices_near(resampled.b(), fit.discrete_1ms.b(), 1e-9, 1e-14));
  EXPECT_FALSE(matrices_near(fit.discrete_1ms.a().bottomRows(3),
                             2.0 * fit.discrete_0_5ms.a().bottomRows(3), 1e-2, 1e-3));
}

TEST(FitGreyBox, EstimatesCoulombFrictionFromItsSignRegressor) {
  Simulated s = simulate_ist_rig(4000, 9);
  // Add the torque a Coulomb friction of 5 mN m would remove: q'' += -M^-1 e1 f sign(theta').
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 1);
  const Eigen::Vector3d g = link.mass().inverse().col(0);
  const double fc = 5e-3;
  for (Eigen::Index t = 0; t < s.qdd.rows(); ++t) {
    const double sg = std::abs(s.qd(t, 0)) < 1e-3 ? 0.0 : (s.qd(t, 0) > 0 ? 1.0 : -1.0);
    s.qdd.row(t) -= (g * fc * sg).transpose();
  }
  const GreyBoxFit fit = fit_grey_box(s.q, s.qd, s.qdd, s.tau, 0.5e-3, s.tip_row,
                                      {.coulomb_friction = true});
  EXPECT_NEAR(fit.model.coulomb_friction_n_m(), fc, 1e-6);
  EXPECT_TRUE(matrices_near(fit.model.input_part, g, 1e-6));
}

TEST(FitGreyBox, SampleBySampleRlsMatchesTheLogFit) {
  const Simulated s = simulate_ist_rig(1000, 10);
  GreyBoxOptions o{.coulomb_friction = false};
  GreyBoxRls rls(o.rls);
  for (int t = 0; t < 1000; ++t) {
    rls.update(grey_box_regressor(s.q.row(t).transpose(), s.qd.row(t).transpose(), s.tau(t), o),
               s.qdd.row(t).transpose());
  }
  const GreyBoxFit fit = fit_grey_box(s.q, s.qd, s.qdd, s.tau, 0.5e-3, s.tip_row, o);
  EXPECT_TRUE(matrices_near(rls.parameters(), fit.parameters, 0.0, 0.0));
}

TEST(FitGreyBox, RejectsBadInput) {
  Simulated s = simulate_ist_rig(100, 11);
  EXPECT_THROW(fit_grey_box(s.q.topRows(50), s.qd, s.qdd, s.tau, 0.5e-3, s.tip_row),
               std::invalid_argument);
  s.qdd(17, 1) = std::nan("");
  EXPECT_THROW(fit_grey_box(s.q, s.qd, s.qdd, s.tau, 0.5e-3, s.tip_row), std::invalid_argument);
  const Eigen::VectorXd flat = Eigen::VectorXd::Constant(100, 0.1);
  EXPECT_THROW(fit_grey_box(s.q, s.qd, s.q, flat, 0.5e-3, s.tip_row), std::invalid_argument);
}

TEST(SavitzkyGolay, DifferentiatesACubicExactlyIncludingTheEnds) {
  const double ts = 1e-3;
  Eigen::VectorXd x(200);
  for (int i = 0; i < 200; ++i) {
    const double t = i * ts;
    x(i) = 1.0 + 2.0 * t - 30.0 * t * t + 400.0 * t * t * t;
  }
  const Eigen::MatrixXd d = savitzky_golay(x, ts, 8, 3);
  for (int i : {0, 3, 100, 196, 199}) {
    const double t = i * ts;
    EXPECT_NEAR(d(i, 0), x(i), 1e-9);
    EXPECT_NEAR(d(i, 1), 2.0 - 60.0 * t + 1200.0 * t * t, 1e-6);
    EXPECT_NEAR(d(i, 2), -60.0 + 2400.0 * t, 1e-3);
  }
}

}  // namespace
}  // namespace flexid::ident
