#include "flexid/ident/continuous.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "flexid/model/polynomial.hpp"

namespace flexid::ident {
namespace {

std::string num_str(double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

ContinuousModel from_discrete_state_space(const model::LinearModel& d, int output, int input,
                                          int discrete_relative_degree,
                                          const ContinuousOptions& o) {
  if (d.is_continuous()) throw std::invalid_argument("to_continuous: model is already continuous");
  const double ts = d.sample_period_s();
  ContinuousModel out;
  model::DiscretizationOptions dopt;
  dopt.method = o.method;
  dopt.prewarp_rad_s = o.prewarp_rad_s;
  // Balanced: the continuous image of a companion form spans many decades, and the relative
  // degree and zeros below are computed from Markov parameters and eigenvalue problems.
  out.model = model::balance(model::d2c(d.select({output}, {input}), dopt));
  out.tf = out.model.transfer_function(0, 0);
  out.poles = out.model.poles();
  out.zeros = out.model.zeros(0, 0);
  if (o.method == model::DiscretizationMethod::kTustin) {
    out.method = o.prewarp_rad_s > 0.0 ? "tustin (prewarp " + num_str(o.prewarp_rad_s) + " rad/s)"
                                       : "tustin";
  } else {
    out.method = "zoh";
  }
  // Tustin maps z = inf to s = k with k = 2/T (or w/tan(w T/2) with prewarp).
  const double k =
      o.method == model::DiscretizationMethod::kTustin
          ? (o.prewarp_rad_s > 0.0 ? o.prewarp_rad_s / std::tan(o.prewarp_rad_s * ts / 2.0)
                                   : 2.0 / ts)
          : 0.0;
  int artifacts_left =
      o.method == model::DiscretizationMethod::kTustin ? discrete_relative_degree : 0;
  out.non_minimum_phase.resize(out.zeros.size());
  out.discretization_artifact.assign(out.zeros.size(), false);
  for (Eigen::Index i = 0; i < out.zeros.size(); ++i) {
    const std::complex<double> z = out.zeros(i);
    out.non_minimum_phase[i] = z.real() > o.imaginary_axis_tolerance * std::abs(z);
    if (artifacts_left > 0 && std::abs(z - k) <= 1e-6 * k) {
      out.discretization_artifact[i] = true;
      --artifacts_left;
    }
    if (std::abs(z.real()) <= o.imaginary_axis_tolerance * std::abs(z) && std::abs(z) > 0.0) {
      out.warnings.push_back("zero at s = " + num_str(z.real()) + (z.imag() >= 0 ? "+" : "") +
                             num_str(z.imag()) + "j lies on the imaginary axis");
    }
  }
  int n_art = 0;
  for (bool a : out.discretization_artifact) n_art += a;
  if (n_art > 0) {
    out.warnings.push_back(std::to_string(n_art) + " zero(s) at s = " + num_str(k) +
                           " rad/s are the Tustin images of the discrete model's " +
                           std::to_string(discrete_relative_degree) +
                           " zero(s) at z = infinity (its relative degree), not physics");
  }
  for (Eigen::Index i = 0; i < out.poles.size(); ++i) {
    if (out.poles(i).real() > 0.0) {
      out.warnings.push_back("unstable continuous pole at s = " + num_str(out.poles(i).real()) +
                             (out.poles(i).imag() >= 0 ? "+" : "") + num_str(out.poles(i).imag()) +
                             "j");
    }
  }
  return out;
}

int relative_degree_of(const model::TransferFunction& tf) {
  const Eigen::VectorXd num = model::poly_trim(tf.num, 0.0), den = model::poly_trim(tf.den, 0.0);
  return static_cast<int>(den.size() - num.size());
}

}  // namespace

int ContinuousModel::non_minimum_phase_count(bool include_artifacts) const {
  int n = 0;
  for (std::size_t i = 0; i < non_minimum_phase.size(); ++i) {
    if (non_minimum_phase[i] && (include_artifacts || !discretization_artifact[i])) ++n;
  }
  return n;
}

Eigen::VectorXcd ContinuousModel::non_minimum_phase_zeros() const {
  Eigen::VectorXcd z(non_minimum_phase_count());
  int k = 0;
  for (std::size_t i = 0; i < non_minimum_phase.size(); ++i) {
    if (non_minimum_phase[i] && !discretization_artifact[i]) z(k++) = zeros(i);
  }
  return z;
}

ContinuousModel to_continuous(const model::TransferFunction& discrete, const ContinuousOptions& o) {
  if (!(discrete.sample_period_s > 0.0)) {
    throw std::invalid_argument("to_continuous: transfer function is not discrete (Ts = 0)");
  }
  const model::LinearModel d = model::LinearModel::from_transfer_function(discrete);
  return from_discrete_state_space(d, 0, 0, relative_degree_of(discrete), o);
}

ContinuousModel to_continuous(const PolynomialModel& m, const ContinuousOptions& o) {
  m.validate();
  return to_continuous(input_transfer_function(m), o);
}

ContinuousModel to_continuous(const model::LinearModel& d, const ContinuousOptions& o, int output,
                              int input) {
  if (d.is_continuous()) throw std::invalid_argument("to_continuous: model is already continuous");
  int r = 0;
  try {
    r = d.relative_degree(output, input);
  } catch (const std::domain_error&) {
    r = 0;
  }
  return from_discrete_state_space(d, output, input, r, o);
}

}  // namespace flexid::ident
