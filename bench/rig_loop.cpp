// Loop timing against the emulator on loopback: deadline misses and latency percentiles
// (sample arrival -> command sent). The emulator runs in a thread of this process (SCHED_FIFO
// when permitted), the loop in another.
//   bench_rig_loop [--rig-duration=SECONDS] [benchmark flags]   (default 60 s, issue 6)
#include <benchmark/benchmark.h>

#include <cstring>
#include <filesystem>
#include <iostream>
#include <thread>

#include "flexid/rig/emulator.hpp"
#include "flexid/rig/loop.hpp"
#include "flexid/rig/udp_backend.hpp"

namespace {

double g_duration_s = 60.0;

void BM_RigLoopAgainstEmulator(benchmark::State& state) {
  using namespace flexid::rig;
  for (auto _ : state) {
    EmulatorOptions eo;
    Emulator emulator(eo);
    std::atomic<bool> stop{false};
    std::thread server([&] {
      setup_realtime_thread({.fifo = true, .priority = 81, .lock_memory = false});
      emulator.run(stop);
    });
    UdpBackendOptions u;
    u.host = "127.0.0.1";
    u.port = emulator.port();
    u.local_host = "127.0.0.1";
    UdpBackend udp(u);
    auto ctrl = make_excitation_controller("prbs:amplitude=0.01,hold=0.01", 1e-3);
    const auto log = (std::filesystem::temp_directory_path() / "flexid-bench-rig-loop.csv").string();
    LoopOptions o;
    o.duration_s = g_duration_s;
    o.log_path = log;
    o.overwrite = true;
    o.metadata.has_params = true;
    o.metadata.params = eo.rig.params;
    o.print = [](const std::string& s) {
      if (s.rfind("warning", 0) == 0) std::cerr << s << "\n";
    };
    const RunReport r = run_loop(udp, *ctrl, o);
    stop = true;
    server.join();
    state.counters["ticks"] = static_cast<double>(r.timing.ticks);
    state.counters["misses"] = static_cast<double>(r.timing.deadline_misses);
    state.counters["p50_us"] = r.timing.p50_us;
    state.counters["p99_us"] = r.timing.p99_us;
    state.counters["p999_us"] = r.timing.p999_us;
    state.counters["max_us"] = r.timing.max_us;
    state.counters["lost"] = static_cast<double>(r.counters.sensor.lost);
    state.counters["superseded"] = static_cast<double>(r.counters.sensor.superseded);
    state.counters["late_cmds"] = static_cast<double>(emulator.stats().late_commands);
    state.SetLabel(r.realtime.summary() + (r.clean ? "" : "; stopped: " + r.stop_reason));
  }
}
BENCHMARK(BM_RigLoopAgainstEmulator)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--rig-duration=", 15) == 0) {
      g_duration_s = std::atof(argv[i] + 15);
    } else {
      rest.push_back(argv[i]);
    }
  }
  int n = static_cast<int>(rest.size());
  benchmark::Initialize(&n, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
