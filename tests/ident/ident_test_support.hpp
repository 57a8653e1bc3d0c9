#pragma once
// Shared data generators for the ident tests: deterministic noise and simulated polynomial
// systems (y = B/A u + C/A e).
#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <random>

#include "flexid/ident/polynomial_model.hpp"
#include "flexid/model/polynomial.hpp"

namespace flexid::ident::sim {

/// Gaussian samples by Box-Muller on mt19937_64 (std::normal_distribution is not portable).
inline Eigen::VectorXd gaussian(int n, double sigma, std::uint64_t seed) {
  std::mt19937_64 g(seed);
  Eigen::VectorXd x(n);
  const double two_pi = 2.0 * M_PI, scale = 1.0 / 18446744073709551616.0;
  for (int i = 0; i < n; i += 2) {
    const double u1 = (static_cast<double>(g()) + 0.5) * scale;
    const double u2 = (static_cast<double>(g()) + 0.5) * scale;
    const double r = sigma * std::sqrt(-2.0 * std::log(u1));
    x(i) = r * std::cos(two_pi * u2);
    if (i + 1 < n) x(i + 1) = r * std::sin(two_pi * u2);
  }
  return x;
}

/// Random binary +-amplitude sequence, held for `hold` samples.
inline Eigen::VectorXd random_binary(int n, double amplitude, std::uint64_t seed, int hold = 1) {
  std::mt19937_64 g(seed);
  Eigen::VectorXd x(n);
  double level = amplitude;
  for (int i = 0; i < n; ++i) {
    if (i % hold == 0) level = (g() & 1u) ? amplitude : -amplitude;
    x(i) = level;
  }
  return x;
}

inline Eigen::VectorXd poly_q(const Eigen::VectorXcd& z_roots) {
  return model::poly_from_roots(z_roots);  // Descending z powers = ascending q^-1 powers.
}

inline Eigen::VectorXcd conj_pairs(std::initializer_list<std::pair<double, double>> mod_arg) {
  Eigen::VectorXcd r(2 * mod_arg.size());
  int k = 0;
  for (const auto& [m, a] : mod_arg) {
    r(k++) = std::polar(m, a);
    r(k++) = std::polar(m, -a);
  }
  return r;
}

/// y = B/A u + C/A e.
inline Eigen::VectorXd simulate_armax(const PolynomialModel& m, const Eigen::VectorXd& u,
                                      const Eigen::VectorXd& e) {
  return filter(m.b, m.a, u) + filter(m.c, m.a, e);
}

}  // namespace flexid::ident::sim
