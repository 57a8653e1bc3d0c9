// Wall time of ident::refine: 6 physical parameters (EI, rho A, I_H, zeta1, viscous and Coulomb
// friction) from a 10 % error on a 10 s log at 1 kHz (PRBS torque, encoder + 3 gauges with
// white noise), on the ist-rig preset. Arg: 0 = CVODES (kAuto), 1 = exponential integrator.
#include "flexid/ident/refine.hpp"

#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>

#include "flexid/datasets/dataset.hpp"

namespace {

using namespace flexid;

datasets::Dataset make_log(const model::PhysicalParams& truth, model::IntegrationMethod method) {
  const int n = 10001;
  const double ts = 1e-3;
  std::vector<std::string> names = {"time_s",       "torque_Nm",    "joint_angle_rad",
                                    "gauge1_per_m", "gauge2_per_m", "gauge3_per_m"};
  Eigen::MatrixXd data = Eigen::MatrixXd::Zero(n, 6);
  std::mt19937_64 g(7);
  double level = 0.05;
  for (int k = 0; k < n; ++k) {
    data(k, 0) = k * ts;
    if (k % 37 == 0) level = (g() & 1u) ? 0.02 : -0.02;
    data(k, 1) = level;
  }
  datasets::Dataset d(names, data, ts);
  d.metadata["elements"] = "1";
  ident::RefineOptions o;
  o.method = method;
  const Eigen::MatrixXd y = ident::simulate_log(truth, {}, ident::make_refine_log(d), o);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int c = 0; c < 4; ++c) {
    Eigen::VectorXd col = y.col(c);
    for (int k = 0; k < n; ++k) col(k) += (c == 0 ? 2e-4 : 1e-3) * noise(g);
    d.set_column(names[c + 2], col);
  }
  return d;
}

void BM_Refine6ParametersFrom10PercentOn10sLog(benchmark::State& state) {
  const auto method = state.range(0) == 1 ? model::IntegrationMethod::kExponential
                                          : model::IntegrationMethod::kAuto;
  const auto truth = model::preset("ist-rig");
  const auto log = ident::make_refine_log(make_log(truth, method), "prbs10s");
  model::PhysicalParams start = truth;
  start.youngs_modulus_pa *= 1.10;
  start.beam_density_kg_m3 *= 0.90;
  start.hub_inertia_kg_m2 *= 1.10;
  start.modal_damping_ratios = {0.011, 0.02};
  start.joint_viscous_friction_n_m_s_per_rad *= 0.90;
  start.joint_coulomb_friction_n_m *= 1.10;
  ident::RefineOptions o;
  o.free = {"EI", "rhoA", "hub_inertia", "zeta1", "viscous_friction", "coulomb_friction"};
  o.method = method;
  double worst = 0.0;
  int iterations = 0, sims = 0;
  for (auto _ : state) {
    const auto r = ident::refine(start, {log}, o);
    iterations = r.report.iterations;
    sims = r.simulations;
    worst = std::abs(r.parameters[0].value / truth.youngs_modulus_pa - 1.0);
    benchmark::DoNotOptimize(r.params.youngs_modulus_pa);
  }
  state.counters["iterations"] = iterations;
  state.counters["simulations"] = sims;
  state.counters["EI_rel_error"] = worst;
}

BENCHMARK(BM_Refine6ParametersFrom10PercentOn10sLog)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
