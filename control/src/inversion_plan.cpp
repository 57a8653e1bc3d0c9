// InversionPlan's evaluation (output, input, their tables) and simulate_continuous.
#include <algorithm>
#include <cmath>
#include <complex>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

#include "flexid/control/stable_inversion.hpp"
#include "internal.hpp"
#include "inversion_internal.hpp"

namespace flexid::control {

using detail::bernstein_differences;
using detail::de_casteljau;
using detail::poly_asc;

double InversionPlan::output(double t, int derivative) const {
  if (t <= 0) return derivative == 0 ? y0 : 0.0;
  if (t >= tf_s) return derivative == 0 ? yf : 0.0;
  const double v =
      output_control_points.size() > 0
          ? de_casteljau(bernstein_differences(output_control_points, derivative), t / tf_s)
          : poly_asc(output_coefficients_normalized, t / tf_s, derivative);
  return v / std::pow(tf_s, derivative);
}

Eigen::VectorXd InversionPlan::tabulate_output(double ts, double t_end, int derivative) const {
  if (!(ts > 0) || !(t_end >= 0) || derivative < 0) {
    throw std::invalid_argument(
        "tabulate_output: sample period must be > 0, t_end >= 0 and the "
        "derivative >= 0");
  }
  const Eigen::Index n = static_cast<Eigen::Index>(std::floor(t_end / ts + 1e-9)) + 1;
  Eigen::VectorXd out(n);
  // The samples inside (0, tf) in one block evaluation (bernstein_values), the rest by output().
  Eigen::Index inside_end = 1;
  while (inside_end < n && inside_end * ts < tf_s) ++inside_end;
  const Eigen::Index inside = output_control_points.size() > 0 ? inside_end - 1 : 0;
  if (inside > 0) {
    const double scale = 1.0 / std::pow(tf_s, derivative);
    const Eigen::VectorXd w = bernstein_differences(output_control_points, derivative);
    detail::bernstein_values(w, 1, ts, tf_s, out.segment(1, inside));
    out.segment(1, inside) *= scale;
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (i >= 1 && i <= inside) continue;
    out(i) = output(i * ts, derivative);
  }
  return out;
}

double InversionPlan::input(double t) const {
  if (t < 0) return u_initial;
  const double tau = t / tf_s;
  if (tau <= 1.0) {
    double u = particular_control_points.size() > 0
                   ? de_casteljau(particular_control_points, tau)
                   : poly_asc(particular_coefficients_normalized, tau);
    if (stable_modes.size() > 0) {
      std::complex<double> acc = 0.0;
      for (Eigen::Index i = 0; i < stable_modes.size(); ++i)
        acc += stable_weights_0(i) * std::exp(stable_modes(i) * tau);
      u += acc.real();
    } else if (stable_state_at_0.size() > 0) {
      const Eigen::MatrixXd e = (stable_restriction * tau).exp();
      u += stable_basis.row(0).dot(e * stable_state_at_0);
    }
    return u;
  }
  if (held) {
    double u = u_final;
    if (stable_modes.size() > 0) {
      std::complex<double> acc = 0.0;
      for (Eigen::Index i = 0; i < stable_modes.size(); ++i)
        acc += stable_weights_tf(i) * std::exp(stable_modes(i) * (tau - 1.0));
      u += acc.real();
    } else if (stable_state_at_tf.size() > 0) {
      const Eigen::MatrixXd e = (stable_restriction * (tau - 1.0)).exp();
      u += stable_basis.row(0).dot(e * stable_state_at_tf);
    }
    return u;
  }
  if (post_state.size() == 0) return u_final;
  const Eigen::MatrixXd e = (companion * (tau - 1.0)).exp();
  return u_final + (e * post_state)(0);
}

Eigen::VectorXd InversionPlan::tabulate_input(double ts, double t_end) const {
  if (!(ts > 0) || !(t_end >= 0)) {
    throw std::invalid_argument("tabulate_input: sample period must be > 0 and t_end >= 0");
  }
  const Eigen::Index n = static_cast<Eigen::Index>(std::floor(t_end / ts + 1e-9)) + 1;
  Eigen::VectorXd out(n);
  // The stable transients are propagated with one exponential per sample (decaying: no growth
  // of rounding errors).
  const Eigen::Index k = stable_state_at_0.size();
  Eigen::MatrixXd phi =
      k > 0 ? Eigen::MatrixXd((stable_restriction * (ts / tf_s)).exp()) : Eigen::MatrixXd();
  Eigen::VectorXd z0 = stable_state_at_0;
  bool post_started = false;
  Eigen::VectorXd z1, tmp(k);  // tmp: products without a temporary per sample
  // The particular solution at every sample with tau <= 1, in one block evaluation (four
  // samples at a time) before the loop, which adds the stable transients.
  Eigen::Index during = 0;
  while (during < n && static_cast<double>(during) * ts / tf_s <= 1.0) ++during;
  if (particular_control_points.size() > 0) {
    detail::bernstein_values(particular_control_points, 0, ts, tf_s, out.head(during));
  } else {
    detail::monomial_values(particular_coefficients_normalized, 0, ts, tf_s, out.head(during));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const double t = i * ts, tau = t / tf_s;
    if (tau <= 1.0 || !held) {
      if (tau <= 1.0) {
        double u = out(i);
        if (k > 0) {
          u += stable_basis.row(0).dot(z0);
          tmp.noalias() = phi * z0;
          z0.swap(tmp);
        }
        out(i) = u;
      } else {
        out(i) = input(t);
      }
    } else {
      if (!post_started) {
        post_started = true;
        z1 = k > 0 ? Eigen::VectorXd((stable_restriction * (tau - 1.0)).exp() * stable_state_at_tf)
                   : Eigen::VectorXd();
      }
      double u = u_final;
      if (k > 0) {
        u += stable_basis.row(0).dot(z1);
        tmp.noalias() = phi * z1;
        z1.swap(tmp);
      }
      out(i) = u;
    }
  }
  return out;
}

Eigen::MatrixXd simulate_continuous(const model::LinearModel& g,
                                    const std::function<double(double)>& u, double ts, int samples,
                                    int substeps, const Eigen::VectorXd& x0) {
  if (!g.is_continuous() || g.inputs() != 1) {
    throw std::invalid_argument("simulate_continuous: needs a continuous single-input model");
  }
  const int n = g.states();
  Eigen::VectorXd x = x0.size() == n ? x0 : Eigen::VectorXd::Zero(n);
  Eigen::MatrixXd out(samples, n);
  const double h = ts / substeps;
  const Eigen::MatrixXd& a = g.a();
  const Eigen::VectorXd b = g.b().col(0);
  for (int k = 0; k < samples; ++k) {
    out.row(k) = x.transpose();
    for (int s = 0; s < substeps; ++s) {
      const double t = k * ts + s * h;
      const double u0 = u(t), um = u(t + 0.5 * h), u1 = u(t + h);
      const Eigen::VectorXd k1 = a * x + b * u0;
      const Eigen::VectorXd k2 = a * (x + 0.5 * h * k1) + b * um;
      const Eigen::VectorXd k3 = a * (x + 0.5 * h * k2) + b * um;
      const Eigen::VectorXd k4 = a * (x + h * k3) + b * u1;
      x += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
  }
  return out;
}

}  // namespace flexid::control
