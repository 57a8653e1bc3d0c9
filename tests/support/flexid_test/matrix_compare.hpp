#pragma once
// The one helper for comparing matrices in tests: entrywise |a - b| <= abs_tol + rel_tol * |b|,
// reporting the worst entry.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <sstream>
#include <string>
#include <vector>

namespace flexid::test {

template <typename A, typename B>
::testing::AssertionResult matrices_near(const Eigen::MatrixBase<A>& actual,
                                         const Eigen::MatrixBase<B>& expected, double rel_tol,
                                         double abs_tol = 0.0) {
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols()) {
    return ::testing::AssertionFailure()
           << "size " << actual.rows() << "x" << actual.cols() << " != expected " << expected.rows()
           << "x" << expected.cols();
  }
  double worst = -1.0;
  Eigen::Index wi = 0, wj = 0;
  bool ok = true;
  for (Eigen::Index i = 0; i < actual.rows(); ++i) {
    for (Eigen::Index j = 0; j < actual.cols(); ++j) {
      const double err = std::abs(actual(i, j) - expected(i, j));
      const double allowed = abs_tol + rel_tol * std::abs(expected(i, j));
      if (!(err <= allowed)) ok = false;
      const double excess = allowed > 0 ? err / allowed : err;
      if (!(excess <= worst)) {
        worst = excess;
        wi = i;
        wj = j;
      }
    }
  }
  if (ok) return ::testing::AssertionSuccess();
  std::ostringstream os;
  os << "entry (" << wi << "," << wj << "): actual " << actual(wi, wj) << " expected "
     << expected(wi, wj) << " (rel_tol " << rel_tol << ", abs_tol " << abs_tol << ")\nactual:\n"
     << actual << "\nexpected:\n"
     << expected;
  return ::testing::AssertionFailure() << os.str();
}

/// Every expected root has an actual root within rel_tol * |expected| + abs_tol (and the counts
/// agree); matching is greedy nearest-first.
inline ::testing::AssertionResult roots_near(const Eigen::VectorXcd& actual,
                                             const Eigen::VectorXcd& expected, double rel_tol,
                                             double abs_tol = 0.0) {
  if (actual.size() != expected.size()) {
    return ::testing::AssertionFailure()
           << actual.size() << " roots, expected " << expected.size() << "\nactual:\n"
           << actual << "\nexpected:\n"
           << expected;
  }
  std::vector<bool> used(actual.size(), false);
  for (Eigen::Index i = 0; i < expected.size(); ++i) {
    Eigen::Index best = -1;
    double best_err = 0;
    for (Eigen::Index j = 0; j < actual.size(); ++j) {
      if (used[j]) continue;
      const double err = std::abs(actual(j) - expected(i));
      if (best < 0 || err < best_err) {
        best = j;
        best_err = err;
      }
    }
    used[best] = true;
    if (best_err > rel_tol * std::abs(expected(i)) + abs_tol) {
      return ::testing::AssertionFailure() << "expected root " << expected(i) << " nearest actual "
                                           << actual(best) << "\nactual:\n"
                                           << actual << "\nexpected:\n"
                                           << expected;
    }
  }
  return ::testing::AssertionSuccess();
}

}  // namespace flexid::test
