// ctest label "soak": 1e8 RLS updates (seed App. B) keep P symmetric positive definite.
#include <gtest/gtest.h>

#include "flexid/ident/rls.hpp"

namespace flexid::ident {
namespace {

TEST(RlsSoak, CovarianceStaysPositiveDefiniteOverOneHundredMillionUpdates) {
  Rls<7, 3> rls(
      {.forgetting_factor = 0.999, .initial_covariance = 1e3, .max_covariance_trace = 1e6});
  Eigen::Matrix<double, 7, 1> phi;
  Eigen::Vector3d y;
  for (long t = 0; t < 100'000'000L; ++t) {
    const double s = std::sin(1e-4 * t), c = std::cos(0.7 * t);
    const bool quiet = (t / 1'000'000) % 4 == 3;
    phi << s, s + 1e-4 * c, c, quiet ? 0.0 : c * s, 1.0, 1e3 * s * c, quiet ? 0.0 : 1e-3;
    y << phi.sum(), phi(0) - phi(2), 0.5 * phi(4);
    rls.update(phi, y);
    if (t % 10'000'000 == 0) ASSERT_TRUE(rls.covariance_positive_definite()) << t;
  }
  ASSERT_TRUE(rls.covariance_positive_definite());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 7, 7>> es(rls.covariance());
  EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  EXPECT_LE(rls.covariance_trace(), 1e6 / 0.999 * (1 + 1e-12));
}

}  // namespace
}  // namespace flexid::ident
