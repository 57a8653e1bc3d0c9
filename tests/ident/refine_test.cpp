// Output-error refinement of the physical parameters (ident/refine.hpp): recovery of known
// parameters from their own simulated data (noise-free and noisy), confidence-interval coverage,
// the unidentifiable mass/torque scaling, the finite-difference Jacobian, start values from
// identified modes, bad input, and the IST datasets.
#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "flexid/datasets/experiment.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/ident/refine.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid_test/finite_difference.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

namespace fs = std::filesystem;
using datasets::Dataset;

// An open-loop log with the input torque and placeholder measurement columns.
Dataset torque_log(const Eigen::VectorXd& torque, double ts = 1e-3, int gauges = 3) {
  const int n = static_cast<int>(torque.size());
  std::vector<std::string> names = {"time_s", "torque_Nm", "joint_angle_rad"};
  for (int g = 1; g <= gauges; ++g) names.push_back("gauge" + std::to_string(g) + "_per_m");
  Eigen::MatrixXd data = Eigen::MatrixXd::Zero(n, static_cast<Eigen::Index>(names.size()));
  for (int k = 0; k < n; ++k) data(k, 0) = k * ts;
  data.col(1) = torque;
  Dataset d(names, data, ts);
  d.metadata["elements"] = "1";
  return d;
}

// Fills the measurement columns with the simulation of `truth` plus white Gaussian noise.
Dataset measured(Dataset d, const model::PhysicalParams& truth, const RefineCalibration& cal,
                 double encoder_noise, double gauge_noise, std::uint64_t seed) {
  const RefineLog log = make_refine_log(d);
  const Eigen::MatrixXd y = simulate_log(truth, cal, log);
  const int n = d.samples();
  for (Eigen::Index c = 0; c < y.cols(); ++c) {
    const double s = c == 0 ? encoder_noise : gauge_noise;
    Eigen::VectorXd col = y.col(c);
    if (s > 0.0) col += sim::gaussian(n, s, seed * 101 + static_cast<std::uint64_t>(c));
    d.set_column(d.names()[static_cast<std::size_t>(c) + 2], col);
  }
  return d;
}

Eigen::VectorXd excitation(int n, std::uint64_t seed, double amplitude = 0.05) {
  return sim::random_binary(n, amplitude, seed, 60);
}

model::PhysicalParams perturbed(const model::PhysicalParams& p) {
  model::PhysicalParams s = p;
  s.youngs_modulus_pa *= 1.08;
  s.beam_density_kg_m3 *= 0.95;
  s.hub_inertia_kg_m2 *= 1.06;
  s.modal_damping_ratios = {0.0115, p.modal_damping_ratios.at(1)};
  s.joint_viscous_friction_n_m_s_per_rad *= 0.92;
  s.joint_coulomb_friction_n_m *= 1.05;
  return s;
}

double value_of(const model::PhysicalParams& p, const RefineCalibration& c, const std::string& n) {
  if (n == "EI") return p.youngs_modulus_pa;
  if (n == "rhoA") return p.beam_density_kg_m3;
  if (n == "hub_inertia") return p.hub_inertia_kg_m2;
  if (n == "zeta1") return p.modal_damping_ratios.at(0);
  if (n == "zeta2") return p.modal_damping_ratios.at(1);
  if (n == "viscous_friction") return p.joint_viscous_friction_n_m_s_per_rad;
  if (n == "coulomb_friction") return p.joint_coulomb_friction_n_m;
  if (n == "torque_gain") return c.torque_gain;
  if (n == "gauge1_gain") return c.gauge_gain.at(0);
  if (n == "gauge1_offset") return c.gauge_offset_per_m.at(0);
  ADD_FAILURE() << "no value for " << n;
  return 0.0;
}

TEST(Refine, RecoversSixPhysicalParametersFromNoiseFreeDataWithinOnePercent) {
  const auto truth = model::preset("ist-rig");
  RefineCalibration cal;
  const Dataset d = measured(torque_log(excitation(2000, 3)), truth, cal, 0.0, 0.0, 1);
  RefineOptions o;
  o.free = {"EI", "rhoA", "hub_inertia", "zeta1", "viscous_friction", "coulomb_friction"};
  const auto start = perturbed(truth);
  const RefineResult r = refine(start, {make_refine_log(d, "prbs")}, o);
  SCOPED_TRACE(r.table());
  EXPECT_TRUE(r.report.converged()) << r.ceres_full;
  for (const auto& p : r.parameters) {
    const double t = value_of(truth, cal, p.name);
    EXPECT_NEAR(p.value, t, 0.01 * std::abs(t)) << p.name << " start " << p.start;
  }
  for (const auto& f : r.fits) EXPECT_GT(f.fit_percent, 99.9) << f.channel;
  EXPECT_TRUE(r.identifiable);
}

TEST(Refine, NoisyEstimatesLieInsideTheir99PercentIntervalsOverSeveralSeeds) {
  const auto truth = model::preset("ist-rig");
  RefineCalibration cal;
  cal.gauge_gain = {1.04, 1.0, 1.0};
  cal.gauge_offset_per_m = {2e-3, 0.0, 0.0};
  const auto start = perturbed(truth);
  for (std::uint64_t seed : {11u, 12u, 13u}) {
    const Dataset d =
        measured(torque_log(excitation(1500, seed)), truth, cal, 2e-4, 1e-3, seed);
    RefineOptions o;
    o.free = {"EI", "rhoA", "hub_inertia", "zeta1", "gauge1_gain", "gauge1_offset"};
    const RefineResult r = refine(start, {make_refine_log(d)}, o);
    SCOPED_TRACE(r.table());
    EXPECT_TRUE(r.report.converged());
    for (const auto& p : r.parameters) {
      const double t = value_of(truth, cal, p.name);
      const auto [lo, hi] = p.confidence_interval(0.99);
      EXPECT_LE(lo, t) << p.name << " seed " << seed;
      EXPECT_GE(hi, t) << p.name << " seed " << seed;
      EXPECT_LT(p.standard_deviation, 0.05 * std::abs(t) + 1e-4) << p.name;
    }
    // The weights were re-estimated: the normalized residual variance is about 1.
    EXPECT_NEAR(r.residual_variance, 1.0, 0.1);
  }
}

}  // namespace
}  // namespace flexid::ident
