#include "flexid/ident/subspace.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <functional>
#include <vector>

#include "flexid/ident/detail/n4sid_factorization.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/lsim.hpp"
#include "flexid/model/params.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

using sim::gaussian;
using sim::random_binary;

constexpr double kTs = 1e-3;

// Two lightly damped modes in real modal form: poles 0.985 exp(+-0.25 j) and 0.993 exp(+-0.9 j);
// one input, two outputs that both see both modes.
model::LinearModel two_mode_system(double d0 = 0.0, double d1 = 0.0) {
  const auto block = [](double r, double w) {
    Eigen::Matrix2d b;
    b << r * std::cos(w), -r * std::sin(w), r * std::sin(w), r * std::cos(w);
    return b;
  };
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(4, 4);
  a.topLeftCorner(2, 2) = block(0.985, 0.25);
  a.bottomRightCorner(2, 2) = block(0.993, 0.9);
  Eigen::MatrixXd b(4, 1);
  b << 1.0, 0.0, 0.6, 0.3;
  Eigen::MatrixXd c(2, 4);
  c << 1.0, 0.5, 0.8, -0.4, -0.3, 1.0, 0.2, 0.9;
  Eigen::MatrixXd d(2, 1);
  d << d0, d1;
  return model::LinearModel(a, b, c, d, kTs);
}

struct Data {
  Eigen::MatrixXd u, y, y_clean;
  double noise_to_signal = 0.0;  ///< noise rms / output rms (worst output)
};

// PRBS input (held 3 samples), outputs with white noise of `relative_noise` x each output's rms.
Data simulate(const model::LinearModel& sys, int n, double relative_noise, std::uint64_t seed) {
  Data d;
  d.u = random_binary(n, 1.0, seed, 3);
  d.y_clean = model::lsim(sys, d.u).y;
  d.y = d.y_clean;
  for (Eigen::Index r = 0; r < d.y.cols(); ++r) {
    const double rms = std::sqrt(d.y_clean.col(r).squaredNorm() / n);
    d.y.col(r) += gaussian(n, relative_noise * rms, seed + 10 + static_cast<std::uint64_t>(r));
  }
  d.noise_to_signal = relative_noise;
  return d;
}

// Largest distance from each true pole to its nearest estimated pole (one-to-one by greedy
// matching), in z.
double worst_pole_error(const Eigen::VectorXcd& est, const Eigen::VectorXcd& truth) {
  std::vector<bool> used(static_cast<std::size_t>(est.size()), false);
  double worst = 0.0;
  for (Eigen::Index i = 0; i < truth.size(); ++i) {
    double best = 1e300;
    Eigen::Index bj = -1;
    for (Eigen::Index j = 0; j < est.size(); ++j) {
      if (!used[static_cast<std::size_t>(j)] && std::abs(est(j) - truth(i)) < best) {
        best = std::abs(est(j) - truth(i));
        bj = j;
      }
    }
    if (bj < 0) return 1e300;
    used[static_cast<std::size_t>(bj)] = true;
    worst = std::max(worst, best);
  }
  return worst;
}

TEST(FitN4sid, RecoversKnownFourthOrderTwoOutputSystemFromNoisyData) {
  const model::LinearModel sys = two_mode_system();
  const int n = 8000;
  // The pole error of a consistent estimate scales as the noise-to-signal ratio over sqrt(N):
  // tolerance (noise / signal) / sqrt(N), 5.6e-4 in z at 5 % noise. Measured 0.06 x that at both
  // noise levels (3.2e-5 and 3.2e-6): the error falls with the noise as it should.
  for (const double noise : {0.05, 0.005}) {
    const Data d = simulate(sys, n, noise, 3);
    N4sidOptions o;
    o.order = 4;
    const N4sidFit fit = fit_n4sid(d.u, d.y, kTs, o);
    const double tolerance = noise / std::sqrt(static_cast<double>(n));
    const double err = worst_pole_error(fit.poles, sys.poles());
    EXPECT_LT(err, tolerance) << "noise " << noise << ": poles " << fit.poles.transpose();
    std::cout << "noise " << noise << ": worst pole error " << err << " (tolerance " << tolerance
              << "), fits " << fit.fit_percent.transpose() << " %\n";
    EXPECT_TRUE(fit.stable);
    ASSERT_EQ(fit.fit_percent.size(), 2);
    // Simulation fit against the noisy outputs is bounded by the noise: 100 (1 - noise).
    for (Eigen::Index r = 0; r < 2; ++r) EXPECT_GT(fit.fit_percent(r), 100.0 * (1.0 - 1.5 * noise));
    EXPECT_EQ(fit.D.norm(), 0.0);
  }
}

TEST(FitN4sid, ChoosesTheTrueOrderFromTheLargestSingularValueGapAtLowNoise) {
  const model::LinearModel sys = two_mode_system();
  for (const double noise : {0.0, 1e-3, 1e-2}) {
    const Data d = simulate(sys, 6000, noise, 5);
    const N4sidFit fit = fit_n4sid(d.u, d.y, kTs, {});  // order 0: from the gap, max_order 10
    EXPECT_EQ(fit.order, 4) << "noise " << noise << ", singular values "
                            << fit.singular_values.head(8).transpose();
    EXPECT_GT(fit.order_gap_decades, 1.0) << "noise " << noise;
    EXPECT_EQ(fit.singular_values.size(), 2 * fit.horizon);  // p s values, all reported
    EXPECT_GT(fit.singular_values(3), fit.singular_values(4));
  }
}

TEST(FitN4sid, NoiseFreeDataFitEveryOutputAbove99Point9Percent) {
  const model::LinearModel sys = two_mode_system();
  const Data d = simulate(sys, 3000, 0.0, 7);
  const N4sidFit fit = fit_n4sid(d.u, d.y, kTs, {});
  ASSERT_EQ(fit.order, 4);
  for (Eigen::Index r = 0; r < 2; ++r) EXPECT_GT(fit.fit_percent(r), 99.9) << r;
  EXPECT_LT(worst_pole_error(fit.poles, sys.poles()), 1e-8);
  // The same model on other data of the same system (x0 estimated there).
  const Data v = simulate(sys, 2000, 0.0, 8);
  const Eigen::VectorXd vf = simulation_fit_percent(fit.model(), v.u, v.y);
  for (Eigen::Index r = 0; r < 2; ++r) EXPECT_GT(vf(r), 99.9) << r;
  // Markov parameters (basis-free) agree with the truth.
  Eigen::MatrixXd ak = Eigen::MatrixXd::Identity(4, 4), tk = ak;
  for (int k = 0; k < 20; ++k) {
    const Eigen::MatrixXd hk = fit.C * ak * fit.B, tr = sys.c() * tk * sys.b();
    EXPECT_LT((hk - tr).norm(), 1e-6 * tr.norm() + 1e-9) << "k = " << k;
    ak = ak * fit.A;
    tk = tk * sys.a();
  }
}

// fit_n4sid takes the LQ factor of the block Hankel matrix from its Gram matrix's Cholesky
// factor (fast); the Householder QR of the Hankel matrix itself is the reference. On noisy data
// both give the same model to round-off: the order, singular values, poles (1e-8 relative),
// fits and, with the singular vectors' signs fixed, the same state basis.
TEST(FitN4sid, GramCholeskyPathMatchesTheQrPathOnTheSameData) {
  using detail::N4sidFactorization;
  const model::LinearModel sys = two_mode_system(0.3, -0.1);
  for (const double noise : {0.01, 0.001}) {
    const Data d = simulate(sys, 8000, noise, 41);
    N4sidOptions o;  // order from the gap
    o.estimate_d = true;
    N4sidFactorization used_auto = N4sidFactorization::kAuto, used_qr = N4sidFactorization::kAuto;
    const N4sidFit gram =
        detail::fit_n4sid(d.u, d.y, kTs, o, N4sidFactorization::kAuto, &used_auto);
    const N4sidFit qr =
        detail::fit_n4sid(d.u, d.y, kTs, o, N4sidFactorization::kHouseholderQr, &used_qr);
    EXPECT_EQ(used_auto, N4sidFactorization::kGramCholesky) << "noise " << noise;
    EXPECT_EQ(used_qr, N4sidFactorization::kHouseholderQr) << "noise " << noise;
    ASSERT_EQ(gram.order, 4) << "noise " << noise;
    ASSERT_EQ(qr.order, 4) << "noise " << noise;
    EXPECT_EQ(gram.horizon, qr.horizon);
    ASSERT_EQ(gram.singular_values.size(), qr.singular_values.size());
    // The signal's singular values (the noise's are small and move with round-off more).
    for (Eigen::Index k = 0; k < 4; ++k) {
      EXPECT_NEAR(gram.singular_values(k), qr.singular_values(k), 1e-8 * qr.singular_values(k))
          << "noise " << noise << ", k " << k;
    }
    double worst = 0.0;
    for (Eigen::Index i = 0; i < qr.poles.size(); ++i) {
      double best = 1e300;
      for (Eigen::Index k = 0; k < gram.poles.size(); ++k) {
        best = std::min(best, std::abs(gram.poles(k) - qr.poles(i)) / std::abs(qr.poles(i)));
      }
      worst = std::max(worst, best);
    }
    EXPECT_LT(worst, 1e-8) << "noise " << noise;
    std::cout << "noise " << noise << ": poles agree to " << worst << " relative\n";
    EXPECT_LT((gram.A - qr.A).norm(), 1e-7 * qr.A.norm()) << "noise " << noise;
    EXPECT_LT((gram.B - qr.B).norm(), 1e-7 * qr.B.norm()) << "noise " << noise;
    EXPECT_LT((gram.C - qr.C).norm(), 1e-7 * qr.C.norm()) << "noise " << noise;
    EXPECT_LT((gram.D - qr.D).norm(), 1e-7 * qr.D.norm()) << "noise " << noise;
    for (Eigen::Index r = 0; r < 2; ++r) {
      EXPECT_NEAR(gram.fit_percent(r), qr.fit_percent(r), 1e-8) << "noise " << noise;
    }
  }
}

// Noise-free data of an exactly fourth-order system make the Hankel matrix rank deficient and
// its Gram matrix singular to working precision: fit_n4sid falls back to the QR and still finds
// the true poles.
TEST(FitN4sid, NoiseFreeExactlyLowOrderRecordFallsBackToTheQrAndGivesTheTruePoles) {
  using detail::N4sidFactorization;
  const model::LinearModel sys = two_mode_system();
  const Data d = simulate(sys, 4000, 0.0, 43);
  N4sidOptions o;
  o.order = 4;
  N4sidFactorization used = N4sidFactorization::kAuto;
  const N4sidFit fit = detail::fit_n4sid(d.u, d.y, kTs, o, N4sidFactorization::kAuto, &used);
  EXPECT_EQ(used, N4sidFactorization::kHouseholderQr);
  EXPECT_LT(worst_pole_error(fit.poles, sys.poles()), 1e-8) << fit.poles.transpose();
  // fit_n4sid itself takes the same path.
  const N4sidFit public_fit = fit_n4sid(d.u, d.y, kTs, o);
  EXPECT_EQ((public_fit.A - fit.A).norm(), 0.0);
}

TEST(FitN4sid, EstimatesANonzeroFeedthroughWhenAskedAndMissesItOtherwise) {
  const model::LinearModel sys = two_mode_system(0.5, -0.2);
  const Data d = simulate(sys, 3000, 0.0, 9);
  N4sidOptions o;
  o.estimate_d = true;
  const N4sidFit fit = fit_n4sid(d.u, d.y, kTs, o);
  ASSERT_EQ(fit.order, 4);
  EXPECT_NEAR(fit.D(0, 0), 0.5, 1e-6);
  EXPECT_NEAR(fit.D(1, 0), -0.2, 1e-6);
  for (Eigen::Index r = 0; r < 2; ++r) EXPECT_GT(fit.fit_percent(r), 99.9) << r;
  // Strictly proper (the default): the feedthrough cannot be represented.
  N4sidOptions strict;
  strict.order = 4;
  const N4sidFit sp = fit_n4sid(d.u, d.y, kTs, strict);
  EXPECT_EQ(sp.D.norm(), 0.0);
  EXPECT_LT(sp.fit_percent.minCoeff(), 99.0);
}

TEST(FitN4sid, TwoInputsWithFeedthroughAreRecoveredFromNoiseFreeData) {
  const model::LinearModel one = two_mode_system();
  Eigen::MatrixXd b(4, 2), d(2, 2);
  b << 1.0, 0.2, 0.0, -0.5, 0.6, 0.0, 0.3, 1.0;
  d << 0.0, 0.3, -0.1, 0.0;
  const model::LinearModel sys(one.a(), b, one.c(), d, kTs);
  Eigen::MatrixXd u(3000, 2);
  u.col(0) = random_binary(3000, 1.0, 41, 3);
  u.col(1) = random_binary(3000, 2.0, 42, 2);
  const Eigen::MatrixXd y = model::lsim(sys, u).y;
  N4sidOptions o;
  o.estimate_d = true;
  const N4sidFit fit = fit_n4sid(u, y, kTs, o);
  ASSERT_EQ(fit.order, 4);
  ASSERT_EQ(fit.B.cols(), 2);
  EXPECT_LT((fit.D - d).cwiseAbs().maxCoeff(), 1e-6) << fit.D;
  for (Eigen::Index r = 0; r < 2; ++r) EXPECT_GT(fit.fit_percent(r), 99.9) << r;
  Eigen::MatrixXd ak = Eigen::MatrixXd::Identity(4, 4), tk = ak;
  for (int k = 0; k < 20; ++k) {  // Markov parameters C A^k B, every input-output pair
    const Eigen::MatrixXd hk = fit.C * ak * fit.B, tr = sys.c() * tk * sys.b();
    EXPECT_LT((hk - tr).norm(), 1e-6 * tr.norm() + 1e-9) << "k = " << k;
    ak = ak * fit.A;
    tk = tk * sys.a();
  }
}

using sim::thrown;

TEST(FitN4sid, BadInputsThrowNamingTheParameterAndWhatWasExpected) {
  const Data d = simulate(two_mode_system(), 400, 0.0, 11);
  const auto contains = [](const std::string& msg, const std::string& part) {
    return msg.find(part) != std::string::npos;
  };
  std::string m = thrown([&] { fit_n4sid(d.u.topRows(300), d.y, kTs); });
  EXPECT_TRUE(contains(m, "u and Y") && contains(m, "same number of samples")) << m;
  Eigen::MatrixXd y = d.y;
  y(17, 1) = NAN;
  m = thrown([&] { fit_n4sid(d.u, y, kTs); });
  EXPECT_TRUE(contains(m, "Y: expected finite") && contains(m, "sample 17")) << m;
  m = thrown([&] { fit_n4sid(d.u.topRows(40), d.y.topRows(40), kTs); });
  EXPECT_TRUE(contains(m, "40 samples are too few")) << m;
  N4sidOptions big;
  big.horizon = 60;
  m = thrown([&] { fit_n4sid(d.u, d.y, kTs, big); });
  EXPECT_TRUE(contains(m, "too few for horizon 60") && contains(m, "expected N >=")) << m;
  N4sidOptions short_horizon;
  short_horizon.order = 8;
  short_horizon.horizon = 3;
  m = thrown([&] { fit_n4sid(d.u, d.y, kTs, short_horizon); });
  EXPECT_TRUE(contains(m, "horizon: expected >=")) << m;
  N4sidOptions negative;
  negative.order = -1;
  m = thrown([&] { fit_n4sid(d.u, d.y, kTs, negative); });
  EXPECT_TRUE(contains(m, "order: expected >= 0")) << m;
  N4sidOptions no_max;
  no_max.max_order = 0;
  m = thrown([&] { fit_n4sid(d.u, d.y, kTs, no_max); });
  EXPECT_TRUE(contains(m, "max_order: expected >= 1")) << m;
  m = thrown([&] { fit_n4sid(d.u, d.y, 0.0); });
  EXPECT_TRUE(contains(m, "ts: expected a sample period > 0")) << m;
  m = thrown([&] { fit_n4sid(Eigen::MatrixXd::Zero(400, 1), d.y, kTs); });
  EXPECT_TRUE(contains(m, "u: input column 0 is zero")) << m;
  Eigen::MatrixXd flat = d.y;
  flat.col(1).setConstant(2.0);
  m = thrown([&] { fit_n4sid(d.u, flat, kTs); });
  EXPECT_TRUE(contains(m, "Y: output column 1 is constant")) << m;
  m = thrown([&] { fit_n4sid(Eigen::MatrixXd(400, 0), d.y, kTs); });
  EXPECT_TRUE(contains(m, "u: expected at least one input column")) << m;
}

TEST(FitN4sid, ReflectsUnstablePolesOnlyWhenAskedAndReportsThem) {
  // A slightly unstable mode (|z| = 1.002) that the data show clearly.
  Eigen::MatrixXd a(2, 2);
  a << 1.002 * std::cos(0.3), -1.002 * std::sin(0.3), 1.002 * std::sin(0.3), 1.002 * std::cos(0.3);
  const model::LinearModel sys(a, Eigen::MatrixXd::Ones(2, 1),
                               Eigen::MatrixXd(Eigen::RowVector2d(1.0, 0.0)),
                               Eigen::MatrixXd::Zero(1, 1), kTs);
  const Data d = simulate(sys, 1500, 0.0, 13);
  N4sidOptions o;
  o.order = 2;
  const N4sidFit kept = fit_n4sid(d.u, d.y, kTs, o);
  EXPECT_FALSE(kept.stable);
  EXPECT_NEAR(kept.poles.cwiseAbs().maxCoeff(), 1.002, 1e-6);
  const auto has_warning = [](const N4sidFit& f, const std::string& part) {
    for (const auto& w : f.warnings) {
      if (w.find(part) != std::string::npos) return true;
    }
    return false;
  };
  EXPECT_TRUE(has_warning(kept, "not stable: pole(s) on or outside the unit circle"));
  o.enforce_stability = true;
  const N4sidFit reflected = fit_n4sid(d.u, d.y, kTs, o);
  EXPECT_TRUE(reflected.stable);
  EXPECT_NEAR(reflected.poles.cwiseAbs().maxCoeff(), 1.0 / 1.002, 1e-6);
  EXPECT_TRUE(has_warning(reflected, "2 unstable pole(s) reflected into the unit circle"));
  EXPECT_FALSE(has_warning(reflected, "not stable"));
}

// Hub torque -> tip, hub angle and the three gauges of the IST rig's linear model (two Hermite
// elements, damping and joint friction), ZOH at 1 ms, PRBS torque, 1 % sensor noise.
TEST(FitN4sid, FlexibleLinkModelFromSimulatedDataGivesItsFirstTwoModesWithinOnePercent) {
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 2);
  const model::LinearModel plant = link.state_space(
      {model::OutputChannel::kTip, model::OutputChannel::kHub, model::OutputChannel::kGauge1,
       model::OutputChannel::kGauge2, model::OutputChannel::kGauge3});
  const int n = 20000;
  Eigen::MatrixXd u = random_binary(n, 0.05, 21, 5);
  Eigen::MatrixXd y = model::lsim(plant, u, kTs).y;
  for (Eigen::Index r = 0; r < y.cols(); ++r) {
    const double rms = std::sqrt(y.col(r).squaredNorm() / n);
    y.col(r) += gaussian(n, 0.01 * rms, 30 + static_cast<std::uint64_t>(r));
  }
  N4sidOptions o;  // order from the gap: 7 (the flexible modes' 6 and one rigid pole)
  const auto start = std::chrono::steady_clock::now();
  const N4sidFit fit = fit_n4sid(u, y, kTs, o);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << "n4sid on " << n << " samples, 1 input, 5 outputs, horizon " << fit.horizon << ": "
            << seconds << " s\n";
  // Continuous poles of the estimate, flexible modes: the complex pairs by |s| (natural
  // frequency); the truth: the two lowest natural frequencies of the link.
  std::vector<double> found;
  for (Eigen::Index i = 0; i < fit.poles.size(); ++i) {
    const std::complex<double> s = std::log(fit.poles(i)) / kTs;
    if (s.imag() > 1.0) found.push_back(std::abs(s));
  }
  std::sort(found.begin(), found.end());
  const Eigen::VectorXd truth = link.natural_frequencies_rad_s();
  ASSERT_GE(found.size(), 2u) << fit.poles.transpose();
  for (int k = 0; k < 2; ++k) {
    EXPECT_NEAR(found[static_cast<std::size_t>(k)], truth(k), 0.01 * truth(k)) << "mode " << k;
  }
  // Measured: 48.897 and 153.16 rad/s against 48.906 and 153.20 (0.02 % off).
  // The gauges see the flexible modes only: measured 98.7-98.9 % (1 % noise), required > 95 %.
  // The tip and hub angle also carry the rigid mode, an integrator and the joint-friction pole
  // 0.18 rad/s, both within 2e-4 of z = 1 at 1 kHz: a 30-sample horizon sees them as one real
  // pole near z = 1 (order 7 is the gap), and the drift of 20 s of open-loop PRBS torque is
  // simulated poorly (3 % measured; docs/identification.md): printed, not required.
  for (Eigen::Index r = 2; r < y.cols(); ++r) EXPECT_GT(fit.fit_percent(r), 95.0) << r;
  std::cout << "fit % per output (tip, hub, gauge1..3): " << fit.fit_percent.transpose() << "\n";
}

TEST(IdentifyN4sid, ValidatesOnHeldOutDataAndRecordsOrderSingularValuesAndFitsInTheModelFile) {
  const Data d = simulate(two_mode_system(), 3000, 0.01, 17);
  const Data v = simulate(two_mode_system(), 2000, 0.01, 18);
  const N4sidIdentification id =
      identify_n4sid(d.u, d.y, kTs, {}, {"torque_Nm"}, {"tip_m", "joint_angle_rad"}, &v.u, &v.y);
  const N4sidFit& fit = id.fit;
  const datasets::ModelFile& f = id.file;
  ASSERT_EQ(fit.validation_fit_percent.size(), 2);
  EXPECT_GT(fit.validation_fit_percent.minCoeff(), 98.0);  // 1 % noise: at most ~99 %
  EXPECT_EQ(f.kind, datasets::ModelKind::kStateSpace);
  EXPECT_EQ(f.method.rfind("n4sid", 0), 0u) << f.method;
  EXPECT_EQ(f.sample_period_s, kTs);
  EXPECT_EQ(f.fit_data, "validation");
  EXPECT_EQ(f.fit_kind, "simulation, x0 estimated");
  EXPECT_DOUBLE_EQ(f.fit_percent, fit.validation_fit_percent(0));
  EXPECT_EQ(f.state_space.output_names, (std::vector<std::string>{"tip", "hub"}));
  const auto detail = [&](const std::string& key) -> const datasets::DetailValue* {
    for (const auto& [k, v] : f.details) {
      if (k == key) return &v;
    }
    return nullptr;
  };
  ASSERT_NE(detail("order"), nullptr);
  EXPECT_EQ(std::get<double>(*detail("order")), 4.0);
  ASSERT_NE(detail("singular_values"), nullptr);
  EXPECT_EQ(std::get<Eigen::MatrixXd>(*detail("singular_values")).size(),
            fit.singular_values.size());
  EXPECT_NE(detail("estimation_fit_percent"), nullptr);
  EXPECT_NE(detail("validation_fit_percent_per_output"), nullptr);
  EXPECT_THROW(n4sid_model_file(fit, {"torque_Nm"}, {"tip_m"}), std::invalid_argument);
  EXPECT_THROW(identify_n4sid(d.u, d.y, kTs, {}, {"torque_Nm"}, {"tip_m", "joint_angle_rad"}, &v.u),
               std::invalid_argument);
  datasets::check_model_file(f);
}

}  // namespace
}  // namespace flexid::ident
