#include "flexid/ident/uncertainty.hpp"

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

#include "flexid/model/polynomial.hpp"

namespace flexid::ident {
namespace {

using cd = std::complex<double>;
constexpr double kInf = std::numeric_limits<double>::infinity();

void check_covariance_size(const model::PolynomialModel& m,
                           const Eigen::Ref<const Eigen::MatrixXd>& covariance, const char* who) {
  const int p = m.parameter_count();
  if (covariance.rows() != p || covariance.cols() != p) {
    throw std::invalid_argument(
        std::string(who) + ": the covariance is " + std::to_string(covariance.rows()) + "x" +
        std::to_string(covariance.cols()) + ", expected " + std::to_string(p) + "x" +
        std::to_string(p) + " (the parameters of " + m.structure() + ")");
  }
}

// Sum_k c(k) z^-k.
cd eval_backward(const Eigen::VectorXd& c, cd zinv) {
  cd acc = 0.0;
  for (Eigen::Index k = c.size() - 1; k >= 0; --k) acc = acc * zinv + c(k);
  return acc;
}

// Derivative of the descending polynomial p at r.
cd derivative_at(const Eigen::VectorXd& p, cd r) {
  const Eigen::Index m = p.size() - 1;
  cd acc = 0.0;
  for (Eigen::Index j = 0; j < m; ++j) acc = acc * r + static_cast<double>(m - j) * p(j);
  return acc;
}

// First-order covariance of the roots of the descending polynomial p, whose coefficient p(j) is
// parameter first + j - skip (coefficients j < skip are fixed: the monic 1 of A and F).
void add_roots(const Eigen::VectorXd& p, int skip, int first,
               const Eigen::Ref<const Eigen::MatrixXd>& covariance,
               std::vector<RootConfidence>& out) {
  if (p.size() < 2) return;
  const Eigen::VectorXcd roots = model::poly_roots(p);
  const Eigen::Index m = p.size() - 1;
  const double scale = p.cwiseAbs().maxCoeff();
  for (Eigen::Index i = 0; i < roots.size(); ++i) {
    const cd r = roots(i);
    const cd dp = derivative_at(p, r);
    // A repeated root's first-order sensitivity is unbounded (it moves as sqrt of a perturbation).
    // The companion eigenvalues split a double root by ~sqrt(eps) = 1.5e-8 relative, so p'(r) of
    // a computed double root is ~1e-8, not 0: below 1e-6 the pair counts as repeated.
    const double rel = std::abs(dp) / (scale * std::max(1.0, std::pow(std::abs(r), m - 1)));
    if (!(rel > 1e-6)) {
      out.push_back(root_confidence(r, Eigen::Matrix2d::Constant(kInf)));
      continue;
    }
    Eigen::Matrix<double, 2, Eigen::Dynamic> jac = Eigen::MatrixXd::Zero(2, covariance.cols());
    cd power = 1.0;  // r^(m - j), built from j = m down
    for (Eigen::Index j = m; j >= 0; --j) {
      if (j >= skip) {
        const cd d = -power / dp;
        jac(0, first + j - skip) = d.real();
        jac(1, first + j - skip) = d.imag();
      }
      power *= r;
    }
    out.push_back(root_confidence(r, jac * covariance * jac.transpose()));
  }
}

}  // namespace

RootConfidence root_confidence(std::complex<double> value, const Eigen::Matrix2d& covariance) {
  RootConfidence rc;
  rc.value = value;
  rc.covariance = covariance;
  if (!covariance.allFinite()) {
    rc.covariance.setConstant(kInf);
    rc.modulus_std = rc.angle_std = kInf;
    return rc;
  }
  const double mod = std::abs(value);
  if (!(mod > 0.0) || !std::isfinite(mod)) {
    rc.modulus_std = std::sqrt(std::max(0.0, covariance.trace()));
    rc.angle_std = kInf;
    return rc;
  }
  // d|w| = (Re w dRe + Im w dIm) / |w|, d arg w = (Re w dIm - Im w dRe) / |w|^2.
  const Eigen::Vector2d gm(value.real() / mod, value.imag() / mod);
  const Eigen::Vector2d ga(-value.imag() / (mod * mod), value.real() / (mod * mod));
  rc.modulus_std = std::sqrt(std::max(0.0, gm.dot(covariance * gm)));
  rc.angle_std = std::sqrt(std::max(0.0, ga.dot(covariance * ga)));
  return rc;
}

Eigen::MatrixXd parameter_covariance(const datasets::ParameterEstimate& e,
                                     const std::string& where) {
  const Eigen::Index n = e.values.size();
  if (n == 0) throw std::invalid_argument(where + ": the file records no estimated parameters");
  if (e.standard_deviations.size() != n) {
    throw std::invalid_argument(where + ": estimate.standard_deviations: expected " +
                                std::to_string(n) + " values (one per parameter), the file has " +
                                std::to_string(e.standard_deviations.size()));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const double sd = e.standard_deviations(i);
    if (!std::isfinite(sd) || sd < 0.0) {
      const std::string name =
          i < static_cast<Eigen::Index>(e.names.size()) ? e.names[i] : "#" + std::to_string(i + 1);
      throw std::invalid_argument(where + ": parameter " + name + " has standard deviation " +
                                  std::to_string(sd) +
                                  ": the data do not determine it, so its uncertainty cannot be "
                                  "propagated (expected a finite value >= 0)");
    }
  }
  Eigen::MatrixXd r = Eigen::MatrixXd::Identity(n, n);
  if (e.correlations.size() > 0) {
    if (e.correlations.rows() != n || e.correlations.cols() != n) {
      throw std::invalid_argument(where + ": estimate.correlations: expected " + std::to_string(n) +
                                  "x" + std::to_string(n));
    }
    r = e.correlations;
  }
  return e.standard_deviations.asDiagonal() * r * e.standard_deviations.asDiagonal();
}

ResponseBand response_band(const model::PolynomialModel& m,
                           const Eigen::Ref<const Eigen::MatrixXd>& covariance,
                           const Eigen::Ref<const Eigen::VectorXd>& frequency_hz) {
  m.validate();
  check_covariance_size(m, covariance, "response_band");
  const double ts = m.sample_period_s, nyquist = 0.5 / ts;
  const int na = m.na(), nb = m.nb(), nc = m.nc(), nf = m.nf(), p = m.parameter_count();
  const Eigen::Index nw = frequency_hz.size();
  ResponseBand band;
  band.frequency_hz = frequency_hz;
  band.response.resize(nw);
  band.magnitude_db.resize(nw);
  band.phase_deg.resize(nw);
  band.magnitude_db_std.resize(nw);
  band.phase_deg_std.resize(nw);
  band.covariance.resize(static_cast<std::size_t>(nw));
  Eigen::Matrix<double, 2, Eigen::Dynamic> jac(2, p);
  constexpr double kDeg = 180.0 / std::numbers::pi;
  for (Eigen::Index i = 0; i < nw; ++i) {
    const double f = frequency_hz(i);
    if (!(f >= 0.0 && f <= nyquist * (1.0 + 1e-12))) {
      throw std::invalid_argument("response_band: frequency " + std::to_string(f) +
                                  " Hz: expected 0 .. the Nyquist frequency " +
                                  std::to_string(nyquist) + " Hz");
    }
    const cd zinv = std::polar(1.0, -2.0 * std::numbers::pi * f * ts);
    const cd a = eval_backward(m.a, zinv), b = eval_backward(m.b, zinv),
             ff = eval_backward(m.f, zinv);
    const cd g = b / (a * ff);
    jac.setZero();
    cd zk = zinv;  // z^-k
    for (int k = 1; k <= std::max(na, nf); ++k) {
      if (k <= na) {
        const cd d = -g * zk / a;
        jac(0, k - 1) = d.real();
        jac(1, k - 1) = d.imag();
      }
      if (k <= nf) {
        const cd d = -g * zk / ff;
        jac(0, na + nb + nc + k - 1) = d.real();
        jac(1, na + nb + nc + k - 1) = d.imag();
      }
      zk *= zinv;
    }
    cd zb = std::pow(zinv, m.nk);  // z^-(nk + k - 1) for b_k
    for (int k = 1; k <= nb; ++k) {
      const cd d = zb / (a * ff);
      jac(0, na + k - 1) = d.real();
      jac(1, na + k - 1) = d.imag();
      zb *= zinv;
    }
    const RootConfidence polar = root_confidence(g, jac * covariance * jac.transpose());
    band.covariance[static_cast<std::size_t>(i)] = polar.covariance;
    band.response(i) = g;
    const double mag = std::abs(g);
    band.magnitude_db(i) = 20.0 * std::log10(mag);
    band.phase_deg(i) = std::arg(g) * kDeg;
    // d(20 log10 |G|) = 20 / ln 10 * d|G| / |G|.
    band.magnitude_db_std(i) = mag > 0.0 ? 20.0 / std::log(10.0) * polar.modulus_std / mag : kInf;
    band.phase_deg_std(i) = kDeg * polar.angle_std;
  }
  return band;
}

PoleZeroConfidence pole_zero_confidence(const model::PolynomialModel& m,
                                        const Eigen::Ref<const Eigen::MatrixXd>& covariance) {
  m.validate();
  check_covariance_size(m, covariance, "pole_zero_confidence");
  PoleZeroConfidence pz;
  pz.sample_period_s = m.sample_period_s;
  const int na = m.na(), nb = m.nb(), nc = m.nc();
  add_roots(m.a, 1, 0, covariance, pz.poles);
  add_roots(m.f, 1, na + nb + nc, covariance, pz.poles);
  if (nb >= 2) add_roots(m.b.tail(nb), 0, na, covariance, pz.zeros);
  return pz;
}

RootConfidence map_to_s_plane(const RootConfidence& r, double ts, SPlaneMap map,
                              double prewarp_rad_s) {
  if (!(ts > 0.0)) throw std::invalid_argument("map_to_s_plane: expected a sample period > 0");
  cd s, d;  // s(z) and ds/dz
  if (map == SPlaneMap::kZoh) {
    s = std::log(r.value) / ts;
    d = 1.0 / (ts * r.value);
  } else {
    const double c =
        prewarp_rad_s > 0.0 ? prewarp_rad_s / std::tan(0.5 * prewarp_rad_s * ts) : 2.0 / ts;
    s = c * (r.value - 1.0) / (r.value + 1.0);
    d = 2.0 * c / ((r.value + 1.0) * (r.value + 1.0));
  }
  // Multiplication by the complex derivative, as a real 2x2 map of (Re, Im).
  Eigen::Matrix2d jm;
  jm << d.real(), -d.imag(), d.imag(), d.real();
  const bool finite = std::isfinite(s.real()) && std::isfinite(s.imag());
  return root_confidence(s, finite ? Eigen::Matrix2d(jm * r.covariance * jm.transpose())
                                   : Eigen::Matrix2d::Constant(kInf));
}

PoleZeroConfidence to_s_plane(const PoleZeroConfidence& z, SPlaneMap map, double prewarp_rad_s) {
  PoleZeroConfidence s;
  for (const auto& r : z.poles) {
    s.poles.push_back(map_to_s_plane(r, z.sample_period_s, map, prewarp_rad_s));
  }
  for (const auto& r : z.zeros) {
    s.zeros.push_back(map_to_s_plane(r, z.sample_period_s, map, prewarp_rad_s));
  }
  return s;
}

std::vector<cd> confidence_ellipse(const RootConfidence& r, double sigmas, int points) {
  std::vector<cd> out;
  if (!r.covariance.allFinite() || points < 3) return out;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(
      0.5 * (r.covariance + r.covariance.transpose()));
  const Eigen::Vector2d l = es.eigenvalues().cwiseMax(0.0).cwiseSqrt() * sigmas;
  const Eigen::Matrix2d& v = es.eigenvectors();
  for (int k = 0; k <= points; ++k) {
    const double t = 2.0 * std::numbers::pi * (k % points) / points;
    const Eigen::Vector2d x = v * Eigen::Vector2d(l(0) * std::cos(t), l(1) * std::sin(t));
    out.emplace_back(r.value.real() + x(0), r.value.imag() + x(1));
  }
  return out;
}

std::vector<model::PolynomialModel> sample_models(
    const model::PolynomialModel& m, const Eigen::Ref<const Eigen::MatrixXd>& covariance, int count,
    std::uint64_t seed) {
  m.validate();
  check_covariance_size(m, covariance, "sample_models");
  if (count < 0) throw std::invalid_argument("sample_models: expected a count >= 0");
  const double big = covariance.cwiseAbs().maxCoeff();
  if (!covariance.allFinite() ||
      (covariance - covariance.transpose()).cwiseAbs().maxCoeff() > 1e-9 * std::max(big, 1e-300)) {
    throw std::invalid_argument("sample_models: expected a finite symmetric covariance");
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(covariance);
  const Eigen::VectorXd ev = es.eigenvalues();
  if (ev.size() > 0 && ev.minCoeff() < -1e-9 * std::max(ev.maxCoeff(), 1e-300)) {
    throw std::invalid_argument(
        "sample_models: the covariance is not positive semi-definite "
        "(eigenvalue " +
        std::to_string(ev.minCoeff()) + ")");
  }
  const Eigen::MatrixXd l = es.eigenvectors() * ev.cwiseMax(0.0).cwiseSqrt().asDiagonal();
  const Eigen::VectorXd theta = m.parameters();
  // Box-Muller on mt19937_64 rather than std::normal_distribution, whose sequence differs
  // between standard libraries: the same seed gives the same models everywhere.
  std::mt19937_64 rng(seed);
  constexpr double kScale = 1.0 / 18446744073709551616.0;  // 2^-64
  double spare = 0.0;
  bool have_spare = false;
  const auto normal = [&] {
    if (have_spare) {
      have_spare = false;
      return spare;
    }
    const double u1 = (static_cast<double>(rng()) + 0.5) * kScale;
    const double u2 = (static_cast<double>(rng()) + 0.5) * kScale;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare = r * std::sin(2.0 * std::numbers::pi * u2);
    have_spare = true;
    return r * std::cos(2.0 * std::numbers::pi * u2);
  };
  std::vector<model::PolynomialModel> out;
  out.reserve(static_cast<std::size_t>(count));
  Eigen::VectorXd xi(theta.size());
  for (int i = 0; i < count; ++i) {
    for (Eigen::Index k = 0; k < xi.size(); ++k) xi(k) = normal();
    out.push_back(model::with_parameters(m, theta + l * xi));
  }
  return out;
}

}  // namespace flexid::ident
