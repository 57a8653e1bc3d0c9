#pragma once
// Real-time set-up of the calling thread: SCHED_FIFO, mlockall, 1 ns timer slack. Each step is
// attempted and reported; without the privilege (EPERM: no CAP_SYS_NICE / RLIMIT_RTPRIO, or
// RLIMIT_MEMLOCK) the run continues with a warning, as with QUARC on a non-RT kernel.
#include <cstdint>
#include <string>

namespace flexid::rig {

struct RealtimeRequest {
  bool fifo = true;
  int priority = 80;  ///< SCHED_FIFO priority (1..99).
  bool lock_memory = true;
};

struct RealtimeStatus {
  bool fifo = false;
  bool memory_locked = false;
  std::string warning;          ///< Empty when everything requested was granted.
  std::string summary() const;  ///< "SCHED_FIFO 80, memory locked" / "SCHED_OTHER, ...".
};

RealtimeStatus setup_realtime_thread(const RealtimeRequest& r = {});

/// Wake-up latency of the calling thread on a periodic absolute-deadline timer, as cyclictest
/// measures it: sleep until t_k = t_0 + k period (clock_nanosleep, CLOCK_MONOTONIC,
/// TIMER_ABSTIME), latency = actual wake-up - t_k. Percentiles over every period.
struct WakeupLatency {
  double period_s = 0.0;
  double duration_s = 0.0;
  std::uint64_t samples = 0;
  double p50_us = 0.0, p99_us = 0.0, p999_us = 0.0, max_us = 0.0;
  std::uint64_t over_period = 0;  ///< Wake-ups later than one period.
};
/// Runs for duration_s (allocates its histogram before the first sleep).
WakeupLatency measure_wakeup_latency(double period_s, double duration_s);

/// Whether this host can hold a period and a sensor timeout, and what to do when not.
struct PlatformVerdict {
  bool holds_period = false;  ///< p99.9 wake-up latency below half a period.
  /// The longest wake-up, counted twice (the host and a target on the same machine both wake
  /// late), still leaves one period before the sensor timeout.
  bool holds_sensor_timeout = false;
  int suggested_sensor_timeout_periods = 2;  ///< Smallest N that would hold.
  bool rt_kernel = false;                    ///< PREEMPT_RT (uname -v, /sys/kernel/realtime).
  std::string isolated_cpus;                 ///< /sys/devices/system/cpu/isolated ("" : none).
  std::string summary;  ///< One line: the measured percentiles and the verdict.
  std::string advice;   ///< What to change when a check fails ("" when both hold).
};
PlatformVerdict assess_platform(const WakeupLatency& w, const RealtimeStatus& rt,
                                int sensor_timeout_periods);

}  // namespace flexid::rig
