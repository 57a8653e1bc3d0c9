// Simulated seconds per wall second of the nonlinear simulator: 10 s at 1 kHz on the ist-rig
// preset (damping, stick-slip friction), default tolerances (rtol 1e-8, atol 1e-10).
//   pulse: +-0.05 N m square wave, 1 s period (input changes every 500 samples)
//   prbs:  +-0.02 N m PRBS with a 20 ms clock (an identification experiment)
#include <benchmark/benchmark.h>

#include <cstdint>

#include "flexid/model/simulator.hpp"

namespace {

using flexid::model::IntegrationMethod;

void run(benchmark::State& state, bool prbs, double rtol) {
  flexid::model::SimulatorOptions o;
  o.elements = static_cast<int>(state.range(0));
  o.relative_tolerance = rtol;
  flexid::model::Simulator sim(flexid::model::preset("ist-rig"), o);
  long steps = 0;
  for (auto _ : state) {
    sim.reset();
    std::uint32_t lfsr = 0xACE1u;
    double u = 0.05;
    for (int k = 0; k < 10000; ++k) {
      if (prbs) {
        if (k % 20 == 0) {
          const std::uint32_t bit = ((lfsr >> 0) ^ (lfsr >> 2) ^ (lfsr >> 3) ^ (lfsr >> 5)) & 1u;
          lfsr = (lfsr >> 1) | (bit << 15);
          u = (lfsr & 1u) ? 0.02 : -0.02;
        }
      } else {
        u = (k / 500) % 2 ? -0.05 : 0.05;
      }
      steps += sim.step(u).integrator_steps;
    }
    benchmark::DoNotOptimize(sim.state().q.data());
  }
  state.counters["sim_s_per_wall_s"] =
      benchmark::Counter(10.0 * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["cvodes_steps_per_run"] = static_cast<double>(steps) / state.iterations();
  state.counters["adams"] = sim.integrator_statistics().adams ? 1 : 0;
}

void BM_SimulatePulse(benchmark::State& s) { run(s, false, 1e-8); }
void BM_SimulatePrbs(benchmark::State& s) { run(s, true, 1e-8); }
void BM_SimulatePulseRtol1e6(benchmark::State& s) { run(s, false, 1e-6); }

BENCHMARK(BM_SimulatePulse)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimulatePrbs)->Arg(1)->Arg(2)->Arg(4)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimulatePulseRtol1e6)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
