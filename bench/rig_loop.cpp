// Loop timing against the emulator on loopback: deadline misses and latency percentiles
// (sample arrival -> command sent). The emulator runs in a thread of this process (SCHED_FIFO
// when permitted), the loop in another.
//
// The baseline, measured in the same run, is what the platform itself allows: a SCHED_FIFO
// thread that only sleeps to absolute 1 ms deadlines and records how late it wakes (the
// cyclictest measurement). No loop can be more punctual than the thread wake-ups it is built on.
//
//   bench_rig_loop [--rig-duration=SECONDS] [--rig-sensor-timeout=PERIODS] [benchmark flags]
// Defaults: 60 s (issue 6) and a 1000-period sensor watchdog, so that a platform stall is
// counted as misses instead of ending the measurement (the 2-period watchdog has its own tests).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <thread>

#include "flexid/rig/emulator.hpp"
#include "flexid/rig/loop.hpp"
#include "flexid/rig/udp_backend.hpp"

namespace {

double g_duration_s = 60.0;
int g_sensor_timeout_periods = 1000;

void BM_PlatformWakeupLatencyBaseline(benchmark::State& state) {
  using namespace flexid::rig;
  for (auto _ : state) {
    // In a thread of its own, like the loop, so the SCHED_FIFO policy ends with it. The same
    // measurement `flexid rig check` and every paced run make (rig/realtime.hpp).
    RealtimeStatus rt;
    WakeupLatency w;
    std::thread sleeper([&] {
      rt = setup_realtime_thread({.fifo = true, .priority = 80});
      w = measure_wakeup_latency(1e-3, g_duration_s);
    });
    sleeper.join();
    state.counters["wakeups"] = static_cast<double>(w.samples);
    state.counters["misses"] = static_cast<double>(w.over_period);
    state.counters["p50_us"] = w.p50_us;
    state.counters["p99_us"] = w.p99_us;
    state.counters["p999_us"] = w.p999_us;
    state.counters["max_us"] = w.max_us;
    state.SetLabel(rt.summary());
  }
}
BENCHMARK(BM_PlatformWakeupLatencyBaseline)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// Arg 1: protocol v2 (HMAC-SHA-256/128 on every packet, both directions); arg 0: v1 (CRC-32,
// --insecure). Same run, so the difference is the authentication's cost on the loop.
void BM_RigLoopAgainstEmulator(benchmark::State& state) {
  using namespace flexid::rig;
  for (auto _ : state) {
    const bool authenticated = state.range(0) == 1;
    protocol::Key key{};
    for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<std::uint8_t>(i * 37 + 11);
    EmulatorOptions eo;
    eo.insecure = !authenticated;
    // As lenient as the loop's sensor watchdog here: a platform stall is to be counted, not to
    // end the measurement (the 20 ms target watchdog has its own test).
    eo.rig.watchdog_s = 1.0;
    if (authenticated) eo.key = key;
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
    u.insecure = !authenticated;
    if (authenticated) u.key = key;
    UdpBackend udp(u);
    auto ctrl = make_excitation_controller("prbs:amplitude=0.01,hold=0.01", 1e-3);
    const auto log =
        (std::filesystem::temp_directory_path() / "flexid-bench-rig-loop.csv").string();
    LoopOptions o;
    o.duration_s = g_duration_s;
    o.log_path = log;
    o.overwrite = true;
    o.limits.sensor_timeout_periods = g_sensor_timeout_periods;
    o.metadata.has_params = true;
    o.metadata.params = eo.rig.params;
    o.platform_check_s = 0.0;  // The baseline above measures the platform.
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
    const EmulatorStats es = emulator.stats();
    state.counters["late_cmds"] = static_cast<double>(es.late_commands);
    state.counters["emu_overruns"] = static_cast<double>(es.overruns);
    state.counters["emu_max_tick_us"] = es.max_tick_us;
    state.SetLabel(r.realtime.summary() + (r.clean ? "" : "; stopped: " + r.stop_reason));
  }
}
BENCHMARK(BM_RigLoopAgainstEmulator)
    ->ArgName("authenticated")
    ->Arg(0)
    ->Arg(1)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--rig-duration=", 15) == 0) {
      g_duration_s = std::atof(argv[i] + 15);
    } else if (std::strncmp(argv[i], "--rig-sensor-timeout=", 21) == 0) {
      g_sensor_timeout_periods = std::atoi(argv[i] + 21);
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
