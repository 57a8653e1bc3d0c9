// Start values for refine(): modal quantities of an identified model mapped to EI, rho A, I_H
// (refine.hpp, docs/refine.md "Initial values").
#include <algorithm>
#include <cmath>
#include <complex>
#include <sstream>
#include <stdexcept>

#include "flexid/ident/continuous.hpp"
#include "flexid/ident/refine.hpp"
#include "flexid/model/flexible_link.hpp"

namespace flexid::ident {

ModalEstimate modal_estimate(const model::TransferFunction& g) {
  model::TransferFunction c = g;
  if (g.sample_period_s > 0.0) {
    try {
      c = to_continuous(g, ContinuousOptions{.method = model::DiscretizationMethod::kZoh}).tf;
    } catch (const std::domain_error&) {
      // Poles on the negative real axis have no ZOH preimage; Tustin always has one.
      c = to_continuous(g, ContinuousOptions{.method = model::DiscretizationMethod::kTustin}).tf;
    }
  }
  if (c.den.size() < 2 || c.num.size() < 1) {
    throw std::invalid_argument("modal_estimate: the transfer function has no poles");
  }
  const Eigen::VectorXcd p = c.poles();
  ModalEstimate e;
  std::vector<int> order(static_cast<std::size_t>(p.size()));
  for (Eigen::Index i = 0; i < p.size(); ++i)
    order[static_cast<std::size_t>(i)] = static_cast<int>(i);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return std::abs(p(a)) < std::abs(p(b)); });
  // Rigid mode: the two poles nearest to s = 0 (a double integrator, or 0 and -b/J with joint
  // friction; a discrete model's may come back as a pair with a tiny imaginary part), well
  // separated from the rest.
  std::size_t first_flexible = 0;
  if (order.size() >= 3 && std::abs(p(order[1])) < 0.3 * std::abs(p(order[2]))) first_flexible = 2;
  std::vector<std::pair<double, double>> modes;  // (omega, zeta)
  for (std::size_t k = first_flexible; k < order.size(); ++k) {
    const std::complex<double> z = p(order[k]);
    const double w = std::abs(z);
    if (z.imag() > 1e-9 * std::max(1.0, w)) modes.emplace_back(w, -z.real() / w);
  }
  if (modes.empty()) {
    throw std::invalid_argument(
        "modal_estimate: the model has no complex pole pair (no flexible mode identified)");
  }
  std::sort(modes.begin(), modes.end());
  for (const auto& [w, z] : modes) {
    e.frequencies_rad_s.push_back(w);
    e.damping_ratios.push_back(z);
  }
  if (first_flexible == 2) {
    // tau -> theta = c / ((s - p1)(s - p2)) * (rest, normalized to 1 at s = 0): c = 1 / J.
    std::complex<double> rest = c.den(0);
    for (std::size_t k = 2; k < order.size(); ++k) rest *= -p(order[k]);
    const double n0 = c.num(c.num.size() - 1);
    const double gain = n0 / rest.real();
    if (gain > 0.0 && std::isfinite(gain)) e.rigid_inertia_kg_m2 = 1.0 / gain;
  }
  return e;
}

InitialGuess initial_params_from_modes(const model::PhysicalParams& start, const ModalEstimate& est,
                                       int elements) {
  model::validate(start);
  if (elements < 1) throw std::invalid_argument("initial_params_from_modes: elements must be >= 1");
  for (double w : est.frequencies_rad_s) {
    if (!(w > 0.0) || !std::isfinite(w)) {
      throw std::invalid_argument("initial_params_from_modes: frequencies must be finite and > 0");
    }
  }
  const int modes = 2 * elements;
  const int nf = std::min<int>(static_cast<int>(est.frequencies_rad_s.size()), modes);
  const bool use_j = est.rigid_inertia_kg_m2 > 0.0;
  const int m = nf + (use_j ? 1 : 0);
  if (m == 0)
    throw std::invalid_argument("initial_params_from_modes: no frequency and no inertia to match");
  // Unknowns u = log of (E, rho, I_H) relative to the start. I_H = 0 stays 0 (no log).
  const bool hub_free = start.hub_inertia_kg_m2 > 0.0;
  int nu = m == 1 ? 1 : (hub_free ? 3 : 2);
  auto params_at = [&](const Eigen::VectorXd& u) {
    model::PhysicalParams p = start;
    p.youngs_modulus_pa = start.youngs_modulus_pa * std::exp(u(0));
    if (nu > 1) p.beam_density_kg_m3 = start.beam_density_kg_m3 * std::exp(u(1));
    if (nu > 2) p.hub_inertia_kg_m2 = start.hub_inertia_kg_m2 * std::exp(u(2));
    return p;
  };
  auto residual = [&](const Eigen::VectorXd& u) {
    const model::PhysicalParams p = params_at(u);
    const Eigen::VectorXd w = model::FlexibleLinkModel(p, elements).natural_frequencies_rad_s();
    Eigen::VectorXd r(m);
    for (int i = 0; i < nf; ++i) r(i) = std::log(w(i) / est.frequencies_rad_s[i]);
    if (use_j) r(nf) = std::log(p.rigid_inertia_kg_m2() / est.rigid_inertia_kg_m2);
    return r;
  };
  InitialGuess g;
  Eigen::VectorXd u = Eigen::VectorXd::Zero(nu);
  Eigen::VectorXd r = residual(u);
  for (g.iterations = 0; g.iterations < 50; ++g.iterations) {
    Eigen::MatrixXd j(m, nu);
    for (int k = 0; k < nu; ++k) {
      Eigen::VectorXd up = u, um = u;
      up(k) += 1e-6;
      um(k) -= 1e-6;
      j.col(k) = (residual(up) - residual(um)) / 2e-6;
    }
    // Minimum-norm Gauss-Newton step (fewer equations than unknowns move the least).
    Eigen::VectorXd step = j.completeOrthogonalDecomposition().solve(-r);
    // Keep each update within a factor e so a poor target does not throw the model away.
    const double big = step.cwiseAbs().maxCoeff();
    if (big > 1.0) step /= big;
    Eigen::VectorXd un = u + step;
    Eigen::VectorXd rn = residual(un);
    double t = 1.0;
    while (rn.norm() > r.norm() && t > 1e-4) {
      t /= 2;
      un = u + t * step;
      rn = residual(un);
    }
    u = un;
    r = rn;
    if (step.norm() * t < 1e-12 || r.norm() < 1e-13) {
      g.converged = true;
      ++g.iterations;
      break;
    }
  }
  g.params = params_at(u);
  if (start.damping_model == model::DampingModel::kModal && !est.damping_ratios.empty()) {
    g.params.modal_damping_ratios.clear();
    for (int i = 0; i < std::min<int>(static_cast<int>(est.damping_ratios.size()), modes); ++i) {
      g.params.modal_damping_ratios.push_back(std::clamp(est.damping_ratios[i], 0.0, 0.99));
    }
  }
  for (int i = 0; i < m; ++i) g.relative_errors.push_back(std::expm1(r(i)));
  std::ostringstream msg;
  msg << (g.converged ? "matched " : "did not converge matching ") << nf << " frequencies"
      << (use_j ? " and the rigid inertia" : "") << " with " << nu << " parameters in "
      << g.iterations << " iterations, largest relative error " << r.cwiseAbs().maxCoeff();
  if (m < nu) msg << " (fewer targets than parameters: minimum-norm change)";
  g.message = msg.str();
  model::validate(g.params);
  return g;
}

}  // namespace flexid::ident
