// design_uncertainty (studies/design_uncertainty.hpp): the sampled designs' zeros against the
// first-order confidence, and the envelope's scaling with the parameter deviation.
#include "flexid/studies/design_uncertainty.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "flexid/datasets/dataset.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/params.hpp"

namespace flexid::studies {
namespace {

// The ist preset's torque -> tip model sampled at 1 ms (ZOH) as a polynomial model whose
// numerator coefficients alone carry a relative standard deviation `rel` (the poles, among them
// the rigid double pole at z = 1, stay put; the non-minimum-phase zero moves). Independent
// errors in b are far from what an identification leaves (its b errors are correlated to
// -0.99): at 1 kHz the b coefficients nearly cancel, so rel = 1e-4 already moves the 50 rad/s
// zero by 56 rad/s; 1e-6 moves it by about 1 %, where first order holds.
datasets::ModelFile sampled_tip_model(double rel, const char* continuous = "tustin") {
  const model::LinearModel g = model::c2d(
      model::FlexibleLinkModel(model::preset("ist"), 1).state_space({model::OutputChannel::kTip}),
      1e-3);
  const model::TransferFunction tf = g.transfer_function();
  model::PolynomialModel p;
  p.a = tf.den / tf.den(0);
  p.b = tf.num / tf.den(0);
  p.b(0) = 0.0;  // D = 0: one sample of delay
  p.nk = 1;
  p.sample_period_s = 1e-3;
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kPolynomial;
  f.inputs = {std::string(datasets::columns::kTorque)};
  f.outputs = {std::string(datasets::columns::kTip)};
  f.sample_period_s = 1e-3;
  f.polynomial = p;
  f.continuous_method = continuous;
  f.estimate.names = p.parameter_names();
  f.estimate.values = p.parameters();
  f.estimate.standard_deviations = Eigen::VectorXd::Zero(p.parameter_count());
  for (int k = p.na(); k < p.na() + p.nb(); ++k) {
    f.estimate.standard_deviations(k) = rel * std::abs(f.estimate.values(k));
  }
  return f;
}

DesignTask feedforward_task() {
  DesignTask t;
  t.kind = "inversion";
  t.yf = 0.1;
  t.tf = 1.0;
  t.kp = t.kv = 0.0;  // the feedforward torque alone (a tip-only model has no joint angle)
  return t;
}

class DesignUncertaintyMaps : public ::testing::TestWithParam<const char*> {};

TEST_P(DesignUncertaintyMaps, FirstOrderZeroConfidenceMatchesTheSampledDesignsZeros) {
  DesignUncertaintyOptions o;
  o.samples = 400;
  const DesignUncertainty u =
      design_uncertainty(sampled_tip_model(1e-6, GetParam()), "tip.yaml", feedforward_task(), o);
  EXPECT_EQ(u.signal, "torque_Nm");
  EXPECT_EQ(u.designed, 400);
  ASSERT_GE(u.unstable_zeros.size(), 1u);
  const UncertainZero& z = u.unstable_zeros.front();
  EXPECT_GT(z.linearized.value.real(), 0.0);
  const double sr = std::sqrt(z.linearized.covariance(0, 0));
  ASSERT_GT(sr, 0.0);
  // 400 draws: the sampled deviation's own spread is 1/sqrt(800) = 3.5 %.
  EXPECT_NEAR(z.sampled_re_std / sr, 1.0, 0.15);
  // Envelope brackets the nominal plan, and the quantiles lie within the extremes.
  for (Eigen::Index k = 0; k < u.time_s.size(); k += 50) {
    EXPECT_LE(u.minimum(k), u.lower_2_5(k) + 1e-15);
    EXPECT_LE(u.lower_2_5(k), u.upper_97_5(k) + 1e-15);
    EXPECT_LE(u.upper_97_5(k), u.maximum(k) + 1e-15);
  }
  EXPECT_NEAR(u.time_s(1) - u.time_s(0), 1e-3, 1e-15);
}
// Tustin maps zeros to zeros; the ZOH inverse does not, which the Jacobian through the
// conversion handles.
INSTANTIATE_TEST_SUITE_P(ContinuousMaps, DesignUncertaintyMaps, ::testing::Values("tustin", "zoh"));

TEST(DesignUncertainty, EnvelopeShrinksInProportionToTheParameterDeviation) {
  // Small perturbations move the plan linearly: halving sigma halves the envelope.
  DesignUncertaintyOptions o;
  o.samples = 100;
  const DesignTask t = feedforward_task();
  const DesignUncertainty a = design_uncertainty(sampled_tip_model(4e-7), "tip.yaml", t, o);
  const DesignUncertainty b = design_uncertainty(sampled_tip_model(2e-7), "tip.yaml", t, o);
  ASSERT_EQ(a.std_dev.size(), b.std_dev.size());
  EXPECT_GT(a.std_dev.maxCoeff(), 0.0);
  EXPECT_NEAR(a.std_dev.maxCoeff() / b.std_dev.maxCoeff(), 2.0, 0.1);
  EXPECT_NEAR(a.peak_std / b.peak_std, 2.0, 0.2);
  EXPECT_EQ(a.changed_unstable_zero_count, 0);
}

TEST(DesignUncertainty, RefusesModelsWithoutACovarianceAndDesignsThatAreNotInversions) {
  datasets::ModelFile f = sampled_tip_model(1e-3);
  DesignTask t = feedforward_task();
  t.kind = "pf-imc";
  try {
    design_uncertainty(f, "tip.yaml", t);
    FAIL() << "pf-imc accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("design inversion"), std::string::npos) << e.what();
  }
  f.estimate.standard_deviations(f.polynomial.na()) = INFINITY;
  try {
    design_uncertainty(f, "tip.yaml", feedforward_task());
    FAIL() << "an undetermined parameter accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tip.yaml: parameter b1"), std::string::npos) << e.what();
  }
  f.kind = datasets::ModelKind::kPhysical;
  try {
    design_uncertainty(f, "tip.yaml", feedforward_task());
    FAIL() << "a physical model accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("polynomial model"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace flexid::studies
