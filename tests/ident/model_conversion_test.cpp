#include "flexid/ident/model_conversion.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <complex>

#include "flexid/model/flexible_link.hpp"
#include "flexid/model/polynomial.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid::ident {
namespace {

using Complex = std::complex<double>;

double dc_value(const model::TransferFunction& tf, int integrators = 0) {
  // lim s^k G(s) at s -> 0: the coefficients of s^0 after dividing out k integrators.
  const Eigen::Index nn = tf.num.size(), nd = tf.den.size();
  return tf.num(nn - 1) / tf.den(nd - 1 - integrators);
}

TEST(CleanTransferFunction, DroppingAFastZeroKeepsTheLowFrequencyGain) {
  // G = 5 (s + 1)(s + 1000) / ((s + 2)(s + 3)): the zero at -1000 is beyond 10 x max |pole|.
  Eigen::VectorXcd z(2), p(2);
  z << -1.0, -1000.0;
  p << -2.0, -3.0;
  const CleanedTransferFunction c = clean_transfer_function(z, p, 5.0, {}, {});
  ASSERT_EQ(c.dropped_zeros.size(), 1);
  EXPECT_EQ(c.dropped_zeros(0), Complex(-1000.0));
  EXPECT_TRUE(flexid::test::matrices_near(c.tf.num, Eigen::Vector2d(5000.0, 5000.0), 1e-9));
  EXPECT_NEAR(dc_value(c.tf), 5.0 * 1000.0 / 6.0, 1e-9);
}

TEST(CleanTransferFunction, NearCancellingPairIsRemovedAndIntegratorsKeepTheirGain) {
  // G = 3 (s + 2.01)(s + 1e4) / (s^2 (s + 2)(s + 5)): the zero at -2.01 cancels the pole at -2
  // (0.5 % apart, within the 1 % tolerance); -1e4 is fast. lim s^2 G = 3 * 2.01 * 1e4 / 10.
  Eigen::VectorXcd z(2), p(4);
  z << -2.01, -1e4;
  p << 0.0, 0.0, -2.0, -5.0;
  const CleanedTransferFunction c = clean_transfer_function(z, p, 3.0, {}, {});
  EXPECT_EQ(c.dropped_zeros.size(), 2);
  ASSERT_EQ(c.dropped_poles.size(), 1);
  EXPECT_EQ(c.dropped_poles(0), Complex(-2.0));
  EXPECT_EQ(c.kept_poles.size(), 3);
  EXPECT_NEAR(dc_value(c.tf, 2), 3.0 * 2.01 * 1e4 / 10.0, 1e-6);
  // A pair 2 % apart is kept at the default tolerance.
  Eigen::VectorXcd z2(1);
  z2 << -2.04;
  EXPECT_EQ(clean_transfer_function(z2, p, 3.0, {}, {}).dropped_poles.size(), 0);
}

// A sixth-order joint-loop-like system: rigid closed-loop pair, two lightly damped modes, two
// non-minimum-phase zeros (seed ch. 5's structure), sampled at 1 kHz.
model::LinearModel known_system() {
  Eigen::VectorXcd poles(6), zeros(4);
  poles << Complex(-15, 20), Complex(-15, -20), Complex(-0.5, 49), Complex(-0.5, -49),
      Complex(-2, 230), Complex(-2, -230);
  zeros << 50.0, -55.0, 240.0, -250.0;
  model::TransferFunction tf;
  tf.den = model::poly_from_roots(poles);
  tf.num = model::poly_from_roots(zeros);
  tf.num *= tf.den(tf.den.size() - 1) / tf.num(tf.num.size() - 1) * 0.575;  // DC gain 0.575
  return model::balance(model::LinearModel::from_transfer_function(tf));
}

datasets::ModelFile polynomial_of(const model::LinearModel& discrete, const std::string& method) {
  const model::TransferFunction g = discrete.transfer_function();
  // Descending powers of z -> ascending powers of q^-1 with the same length: b keeps its
  // leading zero (nk = 1, a strictly proper sampled model).
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kPolynomial;
  f.polynomial.a = g.den / g.den(0);
  f.polynomial.b = g.num / g.den(0);
  f.polynomial.b(0) = 0.0;
  f.polynomial.nk = 1;
  f.polynomial.sample_period_s = discrete.sample_period_s();
  f.sample_period_s = discrete.sample_period_s();
  f.inputs = {"joint_ref_rad"};
  f.outputs = {"tip_m"};
  f.continuous_method = method;
  return f;
}

Eigen::VectorXcd sorted(Eigen::VectorXcd v) {
  std::sort(v.data(), v.data() + v.size(), [](Complex a, Complex b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  return v;
}

TEST(DesignModel, ZohInverseOfASampledSystemRecoversItsPolesAndZeros) {
  const model::LinearModel truth = known_system();
  const model::LinearModel d = model::c2d(truth, 1e-3);
  const DesignModel m = design_model(polynomial_of(d, "zoh"));
  EXPECT_EQ(m.model.output_names, (std::vector<std::string>{"tip"}));
  EXPECT_EQ(m.input, "joint_ref_rad");
  const Eigen::VectorXcd p = sorted(m.model.poles()), pt = sorted(truth.poles());
  ASSERT_EQ(p.size(), 6);
  for (Eigen::Index i = 0; i < 6; ++i) EXPECT_LT(std::abs(p(i) - pt(i)), 1e-5 * std::abs(pt(i)));
  // The sampling zero (near z = -1) has no continuous image; the four physical zeros remain.
  const Eigen::VectorXcd z = sorted(m.model.zeros()), zt = sorted(truth.zeros());
  ASSERT_EQ(z.size(), 4) << z.transpose();
  for (Eigen::Index i = 0; i < 4; ++i) EXPECT_LT(std::abs(z(i) - zt(i)), 1e-4 * std::abs(zt(i)));
  EXPECT_EQ(m.unstable_zeros.size(), 2);
  EXPECT_NEAR(m.model.dc_gain(), 0.575, 1e-6);
}

TEST(DesignModel, TustinOfASampledSystemDropsTheArtifactAndTheSamplingZeroImage) {
  const model::LinearModel truth = known_system();
  const model::LinearModel d = model::c2d(truth, 1e-3);
  const DesignModel m = design_model(polynomial_of(d, "tustin"));
  // The Tustin image of z = infinity (s = 2/T = 2000) and of the sampling zero near z = -1
  // (|s| >> 2/T) are dropped; what stays is within the Tustin warping of the truth.
  ASSERT_EQ(m.dropped_zeros.size(), 2) << m.dropped_zeros.transpose();
  const Eigen::VectorXcd z = sorted(m.model.zeros()), zt = sorted(truth.zeros());
  ASSERT_EQ(z.size(), 4) << z.transpose();
  for (Eigen::Index i = 0; i < 4; ++i) EXPECT_LT(std::abs(z(i) - zt(i)), 0.01 * std::abs(zt(i)));
  const Eigen::VectorXcd p = sorted(m.model.poles()), pt = sorted(truth.poles());
  for (Eigen::Index i = 0; i < 6; ++i) EXPECT_LT(std::abs(p(i) - pt(i)), 0.01 * std::abs(pt(i)));
  EXPECT_NEAR(m.model.dc_gain(), 0.575, 1e-3);
  EXPECT_EQ(m.model.relative_degree(), 2);
  EXPECT_FALSE(m.notes.empty());
}

TEST(DesignModel, PhysicalModelHasEveryRigChannelAndDiscreteStateSpaceGoesThroughZoh) {
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kPhysical;
  f.params = model::preset("ist-rig");
  f.inputs = {"torque_Nm"};
  f.outputs = {"tip_m"};
  const DesignModel m = design_model(f);
  EXPECT_EQ(m.model.output_names,
            (std::vector<std::string>{"tip", "hub", "gauge1", "gauge2", "gauge3"}));
  const model::LinearModel c =
      model::FlexibleLinkModel(f.params, 1)
          .state_space({model::OutputChannel::kTip, model::OutputChannel::kHub});
  datasets::ModelFile s;
  s.kind = datasets::ModelKind::kStateSpace;
  s.state_space = model::c2d(c, 5e-4);
  s.state_space.output_names = c.output_names;
  s.sample_period_s = 5e-4;
  s.inputs = {"torque_Nm"};
  s.outputs = {"tip_m", "joint_angle_rad"};
  const DesignModel back = design_model(s);
  EXPECT_TRUE(back.model.is_continuous());
  const Eigen::VectorXcd p = sorted(back.model.poles()), pt = sorted(c.poles());
  for (Eigen::Index i = 0; i < p.size(); ++i)
    EXPECT_LT(std::abs(p(i) - pt(i)), 1e-6 + 1e-6 * std::abs(pt(i)));
}

TEST(SimulationModel, PhysicalOutputIsTheZohDiscretizedChannelAndPeriodsMustAgreeForPolynomials) {
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kPhysical;
  f.params = model::preset("ist");
  f.inputs = {"torque_Nm"};
  f.outputs = {"tip_m"};
  const SimulationModel s = simulation_model(f, 1e-3, "gauge1_per_m");
  const model::LinearModel ref = model::c2d(
      model::FlexibleLinkModel(f.params, 1).state_space({model::OutputChannel::kGauge1}), 1e-3);
  EXPECT_TRUE(flexid::test::matrices_near(s.ss.c(), ref.c(), 1e-12));
  EXPECT_EQ(s.output, "gauge1_per_m");
  EXPECT_THROW(simulation_model(f, 1e-3, "speed_m_s"), std::invalid_argument);
  const datasets::ModelFile p = polynomial_of(model::c2d(known_system(), 1e-3), "tustin");
  EXPECT_TRUE(simulation_model(p, 1e-3).polynomial);
  try {
    simulation_model(p, 5e-4, "", "armax.yaml");
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("armax.yaml: model sample period 0.001 s differs"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace flexid::ident
