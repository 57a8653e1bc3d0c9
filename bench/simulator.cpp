// Simulated seconds per wall second of the nonlinear simulator: 10 s at 1 kHz on the ist-rig
// preset (damping, stick-slip friction), CVODES at default tolerances (rtol 1e-8, atol 1e-10)
// and the opt-in exponential integrator (IntegrationMethod::kExponential, default options).
//   pulse: +-0.05 N m square wave, 1 s period (input changes every 500 samples)
//   prbs:  +-0.02 N m PRBS with a 20 ms clock (an identification experiment)
// The exponential cases also report their largest deviation from the CVODES trajectory of the
// same input, per state component relative to its range (max_rel_dev_vs_cvodes).
#include "flexid/model/simulator.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace {

using flexid::model::IntegrationMethod;

double input(bool prbs, int k, std::uint32_t& lfsr, double& u) {
  if (prbs) {
    if (k % 20 == 0) {
      const std::uint32_t bit = ((lfsr >> 0) ^ (lfsr >> 2) ^ (lfsr >> 3) ^ (lfsr >> 5)) & 1u;
      lfsr = (lfsr >> 1) | (bit << 15);
      u = (lfsr & 1u) ? 0.02 : -0.02;
    }
  } else {
    u = (k / 500) % 2 ? -0.05 : 0.05;
  }
  return u;
}

flexid::model::SimulatorOptions options(int elements, IntegrationMethod m, double rtol) {
  flexid::model::SimulatorOptions o;
  o.elements = elements;
  o.method = m;
  o.relative_tolerance = rtol;
  return o;
}

// 10 s trajectory [q; q'] per sample.
std::vector<Eigen::VectorXd> trajectory(const flexid::model::SimulatorOptions& o, bool prbs) {
  flexid::model::Simulator sim(flexid::model::preset("ist-rig"), o);
  std::vector<Eigen::VectorXd> out;
  std::uint32_t lfsr = 0xACE1u;
  double u = 0.05;
  Eigen::VectorXd y(2 * sim.link().dofs());
  for (int k = 0; k < 10000; ++k) {
    sim.step(input(prbs, k, lfsr, u));
    y << sim.state().q, sim.state().qdot;
    out.push_back(y);
  }
  return out;
}

double max_relative_deviation(const std::vector<Eigen::VectorXd>& a,
                              const std::vector<Eigen::VectorXd>& ref) {
  Eigen::VectorXd lo = ref.front(), hi = ref.front();
  for (const auto& y : ref) {
    lo = lo.cwiseMin(y);
    hi = hi.cwiseMax(y);
  }
  double worst = 0.0;
  for (std::size_t k = 0; k < ref.size(); ++k) {
    worst = std::max(worst, ((a[k] - ref[k]).cwiseAbs().array() / (hi - lo).array()).maxCoeff());
  }
  return worst;
}

void run(benchmark::State& state, bool prbs, IntegrationMethod method, double rtol) {
  const auto o = options(static_cast<int>(state.range(0)), method, rtol);
  flexid::model::Simulator sim(flexid::model::preset("ist-rig"), o);
  long steps = 0;
  for (auto _ : state) {
    sim.reset();
    std::uint32_t lfsr = 0xACE1u;
    double u = 0.05;
    for (int k = 0; k < 10000; ++k) steps += sim.step(input(prbs, k, lfsr, u)).integrator_steps;
    benchmark::DoNotOptimize(sim.state().q.data());
  }
  state.counters["sim_s_per_wall_s"] =
      benchmark::Counter(10.0 * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["steps_per_run"] = static_cast<double>(steps) / state.iterations();
  if (method == IntegrationMethod::kExponential) {
    state.counters["max_rel_dev_vs_cvodes"] = max_relative_deviation(
        trajectory(o, prbs), trajectory(options(o.elements, IntegrationMethod::kAuto, 1e-8), prbs));
  } else {
    state.counters["adams"] = sim.integrator_statistics().adams ? 1 : 0;
  }
}

void BM_SimulatePulse(benchmark::State& s) { run(s, false, IntegrationMethod::kAuto, 1e-8); }
void BM_SimulatePrbs(benchmark::State& s) { run(s, true, IntegrationMethod::kAuto, 1e-8); }
void BM_SimulatePulseRtol1e6(benchmark::State& s) { run(s, false, IntegrationMethod::kAuto, 1e-6); }
void BM_ExponentialPulse(benchmark::State& s) {
  run(s, false, IntegrationMethod::kExponential, 1e-8);
}
void BM_ExponentialPrbs(benchmark::State& s) {
  run(s, true, IntegrationMethod::kExponential, 1e-8);
}

// Construction cost (matrix exponentials for 32 substep levels): matters for callers that build
// one simulator per parameter set (the Ceres refinement).
void BM_ConstructExponential(benchmark::State& state) {
  const auto o = options(static_cast<int>(state.range(0)), IntegrationMethod::kExponential, 1e-8);
  const auto p = flexid::model::preset("ist-rig");
  for (auto _ : state) {
    flexid::model::Simulator sim(p, o);
    benchmark::DoNotOptimize(&sim);
  }
}

BENCHMARK(BM_SimulatePulse)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ExponentialPulse)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimulatePrbs)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ExponentialPrbs)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimulatePulseRtol1e6)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ConstructExponential)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
