#include "flexid/ident/live_rls.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/params.hpp"

namespace flexid::ident {
namespace {

// The estimator alone, without the rig's loop: the linear N = 1 IST arm is stepped exactly
// under a zero-order-hold torque (the matrix exponential of [A B; 0 0]), the gauges read the
// exact curvatures, and a weak joint PD plus a PRBS keeps the arm near the origin. The
// regression of ident/grey_box_zoh.hpp is then exact, so the estimate must be the model's own
// parameters (seed eq. 4.50 layout) to rounding, and its modes the model's eigenfrequencies.
struct ExactRun {
  model::PhysicalParams params = model::preset("ist");
  double period_s = 1e-3;
};

LiveRls run_exactly(const ExactRun& run, const LiveRlsOptions& options, int samples) {
  const model::FlexibleLinkModel link(run.params, 1);
  const Eigen::Matrix3d m = link.mass(), c = link.damping(), k = link.stiffness();
  const Eigen::Matrix3d minv = m.inverse();
  Eigen::Matrix<double, 7, 7> aug = Eigen::Matrix<double, 7, 7>::Zero();
  aug.block<3, 3>(0, 3).setIdentity();
  aug.block<3, 3>(3, 0) = -minv * k;
  aug.block<3, 3>(3, 3) = -minv * c;
  aug.block<3, 1>(3, 6) = minv.col(0);
  const Eigen::Matrix<double, 7, 7> phi = (aug * run.period_s).exp();
  const Eigen::Matrix<double, 6, 6> ad = phi.topLeftCorner<6, 6>();
  const Eigen::Matrix<double, 6, 1> bd = phi.topRightCorner<6, 1>();
  Eigen::Matrix<double, 3, 3> gauge_rows;
  for (int g = 0; g < 3; ++g)
    gauge_rows.row(g) = link.curvature_row(run.params.gauge_positions_m[g]);

  LiveRls rls(run.params, run.period_s, options);
  std::mt19937 rng(7);
  std::bernoulli_distribution bit(0.5);
  Eigen::Matrix<double, 6, 1> x = Eigen::Matrix<double, 6, 1>::Zero();
  double level = 0.0;
  for (int i = 0; i < samples; ++i) {
    if (i % 20 == 0) level = bit(rng) ? 0.005 : -0.005;
    const double tau = 2.0 * (level - x(0)) - 0.05 * x(3);
    const Eigen::Vector3d kappa = gauge_rows * x.head<3>();
    rls.push(x(0), {kappa(0), kappa(1), kappa(2)}, tau);
    x = ad * x + bd * tau;
  }
  rls.refresh_modes();
  return rls;
}

TEST(LiveRls, RecoversTheModelsParametersFromExactZohSamples) {
  const ExactRun run;
  LiveRlsOptions o;
  o.prefilter_hz = 0.0;  // exact samples: nothing to filter
  o.instrument_delay = 0;
  const LiveRls rls = run_exactly(run, o, 4000);
  const Eigen::Matrix<double, 7, 3> truth = LiveRls::model_parameters(run.params);
  const Eigen::Matrix<double, 7, 3> est = rls.parameters();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 6; ++j) {  // row 6 is Coulomb friction: zero in the linear model
      EXPECT_NEAR(est(j, i), truth(j, i), 1e-5 * std::max(1.0, std::abs(truth(j, i))))
          << "parameter " << j << " of row " << i;
    }
  }
  const model::FlexibleLinkModel link(run.params, 1);
  const Eigen::VectorXd w = link.natural_frequencies_rad_s();
  const ModalEstimate modes = rls.modes();
  ASSERT_EQ(modes.frequencies_rad_s.size(), 2u);
  EXPECT_NEAR(modes.frequencies_rad_s[0], w(0), 1e-6 * w(0));
  EXPECT_NEAR(modes.frequencies_rad_s[1], w(1), 1e-6 * w(1));
  // Rigid mode: H = -M^-1 K has right null vector e1 (K e1 = 0) and left null vector M e1, so
  // J_r = w^T v / (v_1 w^T g) = M_11 / (e1^T M M^-1 e1) = M_11, the arm's inertia about the hub.
  EXPECT_NEAR(modes.rigid_inertia_kg_m2, link.mass()(0, 0), 1e-6 * link.mass()(0, 0));
}

// The per-sample columns the loop logs: the parameters, trace(P) and, as of the last
// refresh_modes(), the two modes in the order of column_names().
TEST(LiveRls, LoggedColumnsCarryTheEstimateAndTheModesOfTheLastRefresh) {
  const ExactRun run;
  LiveRlsOptions o;
  o.prefilter_hz = 0.0;
  o.instrument_delay = 0;
  const LiveRls rls = run_exactly(run, o, 3000);
  const std::vector<std::string> names = LiveRls::column_names();
  ASSERT_EQ(static_cast<int>(names.size()), LiveRls::kColumns);
  std::vector<double> row(names.size());
  rls.fill_columns(row.data());
  const Eigen::Matrix<double, 7, 3> est = rls.parameters();
  EXPECT_EQ(names[5], "ctrl_rls_q1_tau_1");
  EXPECT_DOUBLE_EQ(row[5], est(5, 0));
  EXPECT_EQ(names[21], "ctrl_rls_ptrace_1");
  EXPECT_DOUBLE_EQ(row[21], rls.covariance_trace());
  const ModalEstimate modes = rls.modes();
  EXPECT_EQ(names[22], "ctrl_rls_omega1_rad_s");
  EXPECT_DOUBLE_EQ(row[22], modes.frequencies_rad_s.at(0));
  EXPECT_EQ(names[25], "ctrl_rls_zeta2_1");
  EXPECT_DOUBLE_EQ(row[25], modes.damping_ratios.at(1));
}

TEST(LiveRls, DescribesModesInHertzAndSaysWhenThereAreNone) {
  ModalEstimate e;
  EXPECT_EQ(describe_modes(e), "no complex pole pair yet");
  e.frequencies_rad_s = {2.0 * M_PI * 7.81, 2.0 * M_PI * 37.0};
  e.damping_ratios = {0.01, 0.02};
  EXPECT_EQ(describe_modes(e), "7.81 Hz (zeta 0.01), 37 Hz (zeta 0.02)");
}

TEST(LiveRls, RejectsAPrefilterAboveNyquistAndAnInstrumentDelayOutOfRange) {
  const model::PhysicalParams p = model::preset("ist");
  LiveRlsOptions o;
  o.prefilter_hz = 600.0;
  EXPECT_THROW(LiveRls(p, 1e-3, o), std::invalid_argument);
  o = {};
  o.instrument_delay = 16;
  EXPECT_THROW(LiveRls(p, 1e-3, o), std::invalid_argument);
}

TEST(LiveRls, RejectsAnArmWithoutThreeGauges) {
  model::PhysicalParams p = model::preset("ist");
  p.gauge_positions_m.pop_back();
  try {
    LiveRls rls(p, 1e-3);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("3 gauges, got 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace flexid::ident
