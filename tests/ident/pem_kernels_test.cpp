// The kernels under every prediction-error fit (issue 16): the blocked FIR + all-pole filter,
// the one-step errors (A y - B/F u) / C in one pass, the Gram update, and that an iteration
// makes no large allocation. Each is checked against the difference equation or the sum
// written out directly in the test.
#include <gtest/gtest.h>

#include <random>
#include <thread>
#include <utility>

#include "flexid/ident/pem.hpp"
#include "flexid_test/allocation_counter.hpp"
#include "ident_test_support.hpp"
#include "pem_internal.hpp"  // detail::gram_update (white box: ident/src is on this path)

namespace flexid::ident {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

VectorXd random_vector(int n, unsigned seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  VectorXd v(n);
  for (int i = 0; i < n; ++i) v(i) = d(g);
  return v;
}

// a0 y(t) = sum_j b_j x(t-j) - sum_{j>=1} a_j y(t-j), zero initial conditions, in long double.
VectorXd difference_equation(const VectorXd& b, const VectorXd& a, const VectorXd& x) {
  VectorXd y(x.size());
  for (Eigen::Index t = 0; t < x.size(); ++t) {
    long double acc = 0.0L;
    for (Eigen::Index j = 0; j < b.size() && j <= t; ++j) acc += (long double)b(j) * x(t - j);
    for (Eigen::Index j = 1; j < a.size() && j <= t; ++j) acc -= (long double)a(j) * y(t - j);
    y(t) = static_cast<double>(acc / a(0));
  }
  return y;
}

TEST(Filter, FirstOrderImpulseResponseIsGeometric) {
  VectorXd x = VectorXd::Zero(700);  // past the warm-up and two 256-sample blocks
  x(0) = 1.0;
  const VectorXd y = filter(VectorXd::Ones(1), (VectorXd(2) << 1.0, -0.99).finished(), x);
  for (int t = 0; t < 700; ++t) ASSERT_NEAR(y(t), std::pow(0.99, t), 1e-13) << "t = " << t;
}

TEST(Filter, MatchesTheDifferenceEquationWithANonMonicDenominator) {
  // A stable 4th-order denominator (poles 0.95 e^{+-0.2j}, 0.9 e^{+-1.1j}) times 2.
  const VectorXd a = 2.0 * sim::poly_q(sim::conj_pairs({{0.95, 0.2}, {0.9, 1.1}}));
  const VectorXd b = random_vector(7, 3);
  for (int n : {1, 5, 256, 1000}) {
    const VectorXd x = random_vector(n, 4);
    const VectorXd want = difference_equation(b, a, x);
    VectorXd got = VectorXd::Constant(3, 7.0);  // resized by filter_into
    filter_into(b, a, x, got);
    ASSERT_EQ(got.size(), n);
    EXPECT_LT((got - want).lpNorm<Eigen::Infinity>(), 1e-12 * want.lpNorm<Eigen::Infinity>())
        << "n = " << n;
  }
}

TEST(Filter, IntoItsOwnInputIsRefusedAndAZeroLeadingDenominatorNamed) {
  VectorXd x = random_vector(10, 5);
  EXPECT_THROW(filter_into(VectorXd::Ones(2), VectorXd::Ones(1), x, x), std::invalid_argument);
  VectorXd y;
  try {
    filter_into(VectorXd::Ones(2), VectorXd::Zero(2), x, y);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("den(0)"), std::string::npos) << e.what();
  }
}

// e = (A y - B/F u) / C, each filter written out as its difference equation.
VectorXd errors_directly(const PolynomialModel& m, const VectorXd& u, const VectorXd& y) {
  const VectorXd v = difference_equation(m.b, m.f, u);
  const VectorXd ay = difference_equation(m.a, VectorXd::Ones(1), y);
  return difference_equation(VectorXd::Ones(1), m.c, ay - v);
}

TEST(PredictionErrors, AreTheEquationErrorFilteredByOneOverC) {
  PolynomialModel armax;
  armax.a = sim::poly_q(sim::conj_pairs({{0.99, 0.05}, {0.95, 0.4}}));
  armax.b = (VectorXd(5) << 0.0, 0.02, -0.01, 0.015, 0.005).finished();
  armax.c = sim::poly_q(sim::conj_pairs({{0.9, 0.3}}));
  armax.nk = 1;
  PolynomialModel bj = armax;  // with F: y = B/F u + C/A e (A kept: the general idpoly form)
  bj.f = sim::poly_q(sim::conj_pairs({{0.97, 0.1}}));
  const int n = 3000;
  const VectorXd u = sim::random_binary(n, 1.0, 7, 3);
  const VectorXd y = random_vector(n, 8);
  for (const PolynomialModel* m : {&armax, &bj}) {
    const VectorXd want = errors_directly(*m, u, y);
    VectorXd e, work;
    prediction_errors_into(*m, u, y, e, work);
    EXPECT_LT((e - want).lpNorm<Eigen::Infinity>(), 1e-11 * want.lpNorm<Eigen::Infinity>());
    // The predictor's form agrees where it has the digits (these data are not at 1 kHz).
    EXPECT_LT((e - (y - predict(*m, u, y, 1))).lpNorm<Eigen::Infinity>(),
              1e-9 * want.lpNorm<Eigen::Infinity>());
  }
}

// G += J^T J against the sums written out, for column counts on both sides of the kernel's
// choice (24), odd and even, and row counts that are not a multiple of the vector width.
TEST(GramUpdate, EqualsTheColumnDotProductsForOddAndEvenSizes) {
  for (int d : {1, 2, 5, 16, 23, 24, 41}) {
    for (int m : {3, 1001, 2048}) {
      const MatrixXd storage =
          Eigen::Map<const MatrixXd>(random_vector((m + 5) * d, d).data(), m + 5, d);  // ld = m + 5
      const auto j = storage.topRows(m);
      MatrixXd g = MatrixXd::Constant(d, d, 0.5);  // accumulates onto what is there
      detail::gram_update(j, g);
      for (int k = 0; k < d; ++k) {
        for (int l = 0; l <= k; ++l) {
          long double s = 0.5L;
          for (int i = 0; i < m; ++i) s += (long double)j(i, k) * j(i, l);
          ASSERT_NEAR(g(k, l), static_cast<double>(s), 1e-13 * m) << d << " x " << m;
        }
      }
    }
  }
}

// The iterations reuse their buffers: a fit that runs on with no tolerance until no step lowers
// the cost makes as many allocations of 64 KiB or more (16 k samples: every signal-length vector
// is 128 KiB) as one stopped after one iteration (before the buffers were kept, every trial
// allocated three and every linearization one more); and a thread's second fit reuses the
// signal-length buffers of its first.
TEST(FitArmax, IterationsMakeNoLargeAllocation) {
  if (!test::allocation_counting_available())
    GTEST_SKIP() << "malloc belongs to the sanitizer in this build";
  PolynomialModel truth;
  truth.a = sim::poly_q(sim::conj_pairs({{0.99, 0.05}, {0.99, 0.3}}));
  truth.b = (VectorXd(5) << 0.0, 0.02, -0.01, 0.015, 0.005).finished();
  truth.c = truth.a;
  truth.nk = 1;
  const int n = 16000;
  const VectorXd u = sim::random_binary(n, 1.0, 41, 2);
  const VectorXd y = sim::simulate_armax(truth, u, sim::gaussian(n, 0.05, 42));
  const auto large_allocations = [&](int iterations) {
    ArmaxOptions o;
    o.na = o.nb = o.nc = 4;
    o.nk = 1;
    o.max_iterations = iterations;
    o.function_tolerance = 0.0;  // run every iteration allowed
    o.parameter_tolerance = 0.0;
    o.step_tolerance_sd = 0.0;
    o.residual_tests = false;
    int ran = 0;
    const long large = test::allocations_of([&] {
                         ran = fit_armax(u, y, 1e-3, o).report.iterations;
                       }).large;  // 64 KiB or more
    return std::pair<long, int>(large, ran);
  };
  // On a thread of its own, whose buffers no earlier test has made.
  std::pair<long, int> runs[3];
  std::thread([&] {
    runs[0] = large_allocations(1);
    runs[1] = large_allocations(1);
    runs[2] = large_allocations(40);  // stops when no step lowers the cost
  }).join();
  const auto [first, first_its] = runs[0];
  const auto [few, few_its] = runs[1];
  const auto [many, many_its] = runs[2];
  ASSERT_GE(many_its, few_its + 4);  // the third fit did iterate more
  EXPECT_GT(first, 0);               // the counter sees the fit's vectors...
  EXPECT_LT(few, first);             // ...which the thread's next fit reuses
  EXPECT_EQ(many, few) << few_its << " and " << many_its << " iterations";
}

// Issue 16's lightly damped case (poles at |z| = 0.99, the rig's at 1 kHz): converged in at
// most 30 iterations to a cost no higher than the true model's (the minimum is at or below it),
// with a Gauss-Newton step that is a negligible fraction of the parameters' uncertainty.
TEST(FitArmax, ConvergesOnLightlyDampedDataWithinThirtyIterations) {
  PolynomialModel truth;
  truth.a = sim::poly_q(sim::conj_pairs({{0.99, 0.05}, {0.99, 0.3}}));
  truth.b = (VectorXd(5) << 0.0, 0.02, -0.01, 0.015, 0.005).finished();
  truth.c = truth.a;  // white output noise
  truth.nk = 1;
  truth.sample_period_s = 1e-3;
  const int n = 64000;
  const VectorXd u = sim::random_binary(n, 1.0, 51, 2);
  const VectorXd y = sim::simulate_armax(truth, u, sim::gaussian(n, 0.05, 52));
  const ArmaxFit fit = fit_armax(u, y, 1e-3, [] {
    ArmaxOptions o;
    o.na = o.nb = o.nc = 4;
    o.nk = 1;
    return o;
  }());
  EXPECT_EQ(fit.report.termination, Termination::kConverged) << fit.report.full_report();
  EXPECT_LE(fit.report.iterations, 30);
  const int t0 = 4;
  const double true_cost = 0.5 * prediction_errors(truth, u, y).tail(n - t0).squaredNorm();
  EXPECT_LE(fit.report.final_cost, true_cost * (1.0 + 1e-9));
}

}  // namespace
}  // namespace flexid::ident
