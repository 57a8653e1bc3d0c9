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
#include <time.h>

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

struct Percentiles {
  double p50 = 0, p99 = 0, p999 = 0, max = 0;
};

Percentiles percentiles(std::vector<double> v) {
  Percentiles p;
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  auto at = [&](double q) {
    return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
  };
  p.p50 = at(0.5);
  p.p99 = at(0.99);
  p.p999 = at(0.999);
  p.max = v.back();
  return p;
}

void BM_PlatformWakeupLatencyBaseline(benchmark::State& state) {
  using namespace flexid::rig;
  for (auto _ : state) {
    // In a thread of its own, like the loop, so the SCHED_FIFO policy ends with it.
    RealtimeStatus rt;
    std::vector<double> late_us;
    std::uint64_t misses = 0;
    const auto periods = static_cast<std::size_t>(g_duration_s * 1000.0);
    std::thread sleeper([&] {
      rt = setup_realtime_thread({.fifo = true, .priority = 80});
      late_us.reserve(periods);
      timespec next{};
      clock_gettime(CLOCK_MONOTONIC, &next);
      for (std::size_t k = 0; k < periods; ++k) {
        next.tv_nsec += 1000000;
        if (next.tv_nsec >= 1000000000) {
          next.tv_nsec -= 1000000000;
          ++next.tv_sec;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
        timespec now{};
        clock_gettime(CLOCK_MONOTONIC, &now);
        const double us = static_cast<double>(now.tv_sec - next.tv_sec) * 1e6 +
                          static_cast<double>(now.tv_nsec - next.tv_nsec) * 1e-3;
        late_us.push_back(us);
        if (us > 1000.0) ++misses;
      }
    });
    sleeper.join();
    const Percentiles p = percentiles(std::move(late_us));
    state.counters["wakeups"] = static_cast<double>(periods);
    state.counters["misses"] = static_cast<double>(misses);
    state.counters["p50_us"] = p.p50;
    state.counters["p99_us"] = p.p99;
    state.counters["p999_us"] = p.p999;
    state.counters["max_us"] = p.max;
    state.SetLabel(rt.summary());
  }
}
BENCHMARK(BM_PlatformWakeupLatencyBaseline)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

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
    const auto log =
        (std::filesystem::temp_directory_path() / "flexid-bench-rig-loop.csv").string();
    LoopOptions o;
    o.duration_s = g_duration_s;
    o.log_path = log;
    o.overwrite = true;
    o.limits.sensor_timeout_periods = g_sensor_timeout_periods;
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
    const EmulatorStats es = emulator.stats();
    state.counters["late_cmds"] = static_cast<double>(es.late_commands);
    state.counters["emu_overruns"] = static_cast<double>(es.overruns);
    state.counters["emu_max_tick_us"] = es.max_tick_us;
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
