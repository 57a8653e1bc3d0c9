#pragma once
// Shared data generators for the ident tests: deterministic noise and simulated polynomial
// systems (y = B/A u + C/A e).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "flexid/ident/polynomial_model.hpp"
#include "flexid/model/linear_model.hpp"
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

/// The message of what f throws (std::invalid_argument), or "(nothing thrown)".
inline std::string thrown(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(nothing thrown)";
}

/// Two continuous modes (6 Hz at 2 % and 31 Hz at 4 %) seen by two outputs, the second mode
/// with opposite sign at the second: G_0 = 1 / (s^2 + 2 z1 w1 s + w1^2) + 2 / (...),
/// G_1 = 0.5 / (...) - 3 / (...) (4 poles, 2 zeros each).
inline model::LinearModel two_modes_continuous() {
  const auto block = [](double f_hz, double zeta) {
    const double w = 2 * M_PI * f_hz;
    Eigen::Matrix2d a;
    a << 0.0, 1.0, -w * w, -2.0 * zeta * w;
    return a;
  };
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(4, 4);
  a.topLeftCorner(2, 2) = block(6.0, 0.02);
  a.bottomRightCorner(2, 2) = block(31.0, 0.04);
  Eigen::MatrixXd b(4, 1);
  b << 0.0, 1.0, 0.0, 1.0;
  Eigen::MatrixXd c(2, 4);
  c << 1.0, 0.0, 2.0, 0.0, 0.5, 0.0, -3.0, 0.0;
  return model::LinearModel(a, b, c, Eigen::MatrixXd::Zero(2, 1));
}

/// The flexible modes of a continuous model, (frequency [Hz], damping ratio), ascending.
inline std::vector<std::pair<double, double>> continuous_modes(const model::LinearModel& g) {
  std::vector<std::pair<double, double>> modes;
  const Eigen::VectorXcd p = g.poles();
  for (Eigen::Index k = 0; k < p.size(); ++k) {
    if (p(k).imag() > 1.0) {
      modes.push_back({std::abs(p(k)) / (2 * M_PI), -p(k).real() / std::abs(p(k))});
    }
  }
  std::sort(modes.begin(), modes.end());
  return modes;
}

}  // namespace flexid::ident::sim
