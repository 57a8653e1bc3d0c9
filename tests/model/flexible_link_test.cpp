#include "flexid/model/flexible_link.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "flexid_test/matrix_compare.hpp"

namespace flexid::model {
namespace {

using flexid::test::matrices_near;
using flexid::test::roots_near;

PhysicalParams clamped_hub() {
  PhysicalParams p = preset("ist");
  p.hub_inertia_kg_m2 = 1e9;
  p.hub_radius_m = 0.0;
  return p;
}

// The gauge reading the rig takes every tick equals the curvature row of the model applied to
// q, at element ends and inside elements, for any mesh.
TEST(FlexibleLink, CurvatureAtEqualsCurvatureRowTimesQ) {
  for (int n : {1, 2, 4}) {
    const FlexibleLinkModel link(preset("ist"), n);
    const Eigen::VectorXd q = Eigen::VectorXd::Random(link.dofs());
    const double l = preset("ist").beam_length_m;
    for (double s : {0.0, 0.045, 0.18, 0.25, 0.32, l}) {
      EXPECT_NEAR(link.curvature_at(s, q), link.curvature_row(s).dot(q), 1e-12)
          << n << " elements, s = " << s;
    }
  }
}

TEST(FlexibleLink, ClampedHubLimitConvergesToTable21FromAbove) {
  const double table[3] = {20.95, 131.28, 367.6};
  double previous[3] = {INFINITY, INFINITY, INFINITY};
  for (int n = 2; n <= 10; ++n) {
    const Eigen::VectorXd w = FlexibleLinkModel(clamped_hub(), n).natural_frequencies_rad_s();
    for (int i = 0; i < 3; ++i) {
      // Consistent-mass Hermite elements are a Rayleigh-Ritz method: upper bounds that decrease.
      EXPECT_GE(w(i), table[i] * (1 - 1e-3)) << "N=" << n << " mode " << i;
      EXPECT_LE(w(i), previous[i] * (1 + 1e-12)) << "N=" << n << " mode " << i;
      previous[i] = w(i);
      if (n >= 6) EXPECT_NEAR(w(i), table[i], 0.005 * table[i]) << "N=" << n << " mode " << i;
    }
  }
}

TEST(FlexibleLink, ZeroHubInertiaGivesPinnedFreeFirstFrequency) {
  PhysicalParams p = preset("ist");
  p.hub_inertia_kg_m2 = 0.0;
  p.hub_radius_m = 0.0;
  const double beta_l = 3.9266023120;  // root of tan(bL) = tanh(bL)
  const double expected = beta_l * beta_l / (p.beam_length_m * p.beam_length_m) *
                          std::sqrt(p.flexural_rigidity_n_m2() / p.mass_per_length_kg_m());
  const Eigen::VectorXd w = FlexibleLinkModel(p, 12).natural_frequencies_rad_s();
  EXPECT_NEAR(w(0), expected, 1e-4 * expected);
}

TEST(FlexibleLink, RigidInertiaEqualsClosedForm) {
  PhysicalParams p = preset("ist");
  p.tip_mass_kg = 0.05;
  p.tip_inertia_kg_m2 = 2e-5;
  const double r = p.hub_radius_m, l = p.beam_length_m;
  const double expected = p.hub_inertia_kg_m2 +
                          p.mass_per_length_kg_m() * (std::pow(r + l, 3) - std::pow(r, 3)) / 3.0 +
                          p.tip_mass_kg * (r + l) * (r + l) + p.tip_inertia_kg_m2;
  for (int n : {1, 3, 7}) {
    EXPECT_NEAR(FlexibleLinkModel(p, n).mass()(0, 0), expected, 1e-12 * expected);
  }
  EXPECT_NEAR(p.rigid_inertia_kg_m2(), expected, 1e-12 * expected);
}

TEST(FlexibleLink, IstTorqueToTipMatchesSeedEq316PolesAndZeros) {
  const LinearModel g = FlexibleLinkModel(preset("ist"), 1).state_space();
  Eigen::VectorXcd poles(6), zeros(4);
  poles << 0.0, 0.0, std::complex<double>(0, 49.0463), std::complex<double>(0, -49.0463),
      std::complex<double>(0, 233.18), std::complex<double>(0, -233.18);
  zeros << 49.7712, -49.7712, 225.2893, -225.2893;
  EXPECT_TRUE(roots_near(g.poles(), poles, 0.005, 1e-3));
  EXPECT_TRUE(roots_near(g.zeros(), zeros, 0.005, 1e-3));
}

TEST(FlexibleLink, IstInSeedCoordinatesMatchesSeedEq423) {
  const PhysicalParams p = preset("ist");
  const LinearModel g = to_seed_coordinates(FlexibleLinkModel(p, 1).state_space(), p.beam_length_m);
  Eigen::MatrixXd a(6, 6);
  a << 0, 0, 0, 0, 16040.41, 9038.62,   //
      0, 0, 0, 0, 1143.68, 2422.93,     //
      0, 0, 0, 0, -81331.5, -57923.19,  //
      1, 0, 0, 0, 0, 0,                 //
      0, 1, 0, 0, 0, 0,                 //
      0, 0, 1, 0, 0, 0;
  Eigen::VectorXd b(6);
  b << 607.9, -296.4, -364.7, 0, 0, 0;
  Eigen::RowVectorXd c(6);
  c << 0, 0, 0, 0.575, 1, 0;
  EXPECT_TRUE(matrices_near(g.a(), a, 0.03, 1e-9));
  EXPECT_TRUE(matrices_near(g.b(), b, 0.03));
  EXPECT_TRUE(matrices_near(g.c(), c, 1e-12, 1e-12));
}

TEST(FlexibleLink, NumeratorGainAgreesWithSeedEq423NotEq316) {
  // The leading numerator coefficient is the Markov parameter C A B. From eq. (4.23):
  // 0.575 * 607.9 - 296.4 = 53.14; eq. (3.16) prints 92.5 for the same poles and zeros.
  const PhysicalParams p = preset("ist");
  const TransferFunction tf = FlexibleLinkModel(p, 1).state_space().transfer_function();
  const double lead = tf.num(2);  // s^4 coefficient of a degree-6 denominator
  EXPECT_NEAR(lead, 0.575 * 607.9 - 296.4, 0.03 * 53.14);
  EXPECT_NEAR(92.5 / lead, 1.74, 0.03);
  // Independent check: at low frequency the arm is a rigid body, y/tau -> (r+L)/(J s^2) with J
  // the rigid inertia, i.e. num(0)/den(s^2 coefficient) = (r+L)/J. Eq. (3.16) gives
  // 1.163e10/1.307e8 = 89.0, which would need J = 6.5e-3 kg m^2: less than the beam alone
  // (9.9e-3 kg m^2). Ours: 0.575 / 0.01125 = 51.1.
  const double rigid = tf.num(6) / tf.den(4);
  EXPECT_NEAR(rigid, (p.hub_radius_m + p.beam_length_m) / p.rigid_inertia_kg_m2(), 1e-6 * rigid);
  EXPECT_GT(1.163e10 / 1.307e8 / rigid, 1.7);
}

TEST(FlexibleLink, RejectsZeroElements) {
  EXPECT_THROW(FlexibleLinkModel(preset("ist"), 0), std::invalid_argument);
}

}  // namespace
}  // namespace flexid::model
