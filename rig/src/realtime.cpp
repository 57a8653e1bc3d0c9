#include "flexid/rig/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/utsname.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include "latency_histogram.hpp"
#include "time_util.hpp"

namespace flexid::rig {

std::string RealtimeStatus::summary() const {
  std::string s = fifo ? "SCHED_FIFO" : "SCHED_OTHER";
  s += memory_locked ? ", memory locked" : ", memory not locked";
  return s;
}

RealtimeStatus setup_realtime_thread(const RealtimeRequest& r) {
  RealtimeStatus st;
  // Default timer slack is 50 us for SCHED_OTHER threads: far too coarse for a 1 ms loop.
  prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);
  if (r.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      st.memory_locked = true;
    } else {
      st.warning += std::string("mlockall failed (") + std::strerror(errno) +
                    "): page faults may delay the loop; raise RLIMIT_MEMLOCK (ulimit -l). ";
    }
  }
  if (r.fifo) {
    sched_param sp{};
    sp.sched_priority = r.priority;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc == 0) {
      st.fifo = true;
    } else {
      st.warning += std::string("SCHED_FIFO priority ") + std::to_string(r.priority) +
                    " refused (" + std::strerror(rc) +
                    "): running SCHED_OTHER, expect jitter under load; grant CAP_SYS_NICE or "
                    "an rtprio limit (/etc/security/limits.conf). ";
    }
  }
  if (!st.warning.empty() && st.warning.back() == ' ') st.warning.pop_back();
  return st;
}

WakeupLatency measure_wakeup_latency(double period_s, double duration_s) {
  WakeupLatency w;
  w.period_s = period_s;
  w.duration_s = duration_s;
  if (!(period_s > 0.0) || !(duration_s > 0.0)) return w;
  // 1 us bins up to 100 ms; later wake-ups land in the last bin (the maximum is kept exactly).
  detail::LatencyHistogram hist(100000);
  const auto period_ns = static_cast<std::int64_t>(period_s * 1e9 + 0.5);
  const auto n = static_cast<std::uint64_t>(std::ceil(duration_s / period_s));
  std::int64_t next = detail::monotonic_ns() + period_ns;
  for (std::uint64_t k = 0; k < n; ++k) {
    const timespec t = detail::from_ns(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr) == EINTR) {
    }
    const std::int64_t now = detail::monotonic_ns();
    const double us = static_cast<double>(now - next) * 1e-3;
    hist.add(us);
    if (us * 1e-6 > period_s) ++w.over_period;
    ++w.samples;
    next += period_ns;
    // After a very late wake-up (longer than a period) measure from now on: cyclictest too
    // does not count the missed periods as further samples.
    if (now > next) next = now + period_ns;
  }
  w.p50_us = hist.percentile(0.5);
  w.p99_us = hist.percentile(0.99);
  w.p999_us = hist.percentile(0.999);
  w.max_us = hist.max();
  return w;
}

PlatformVerdict assess_platform(const WakeupLatency& w, const RealtimeStatus& rt,
                                int sensor_timeout_periods) {
  PlatformVerdict v;
  const double period_us = w.period_s * 1e6;
  v.holds_period = w.p999_us < 0.5 * period_us;
  v.holds_sensor_timeout = 2.0 * w.max_us + period_us <= sensor_timeout_periods * period_us;
  v.suggested_sensor_timeout_periods =
      std::max(2, static_cast<int>(std::ceil((2.0 * w.max_us + period_us) / period_us)) + 1);
  utsname u{};
  if (uname(&u) == 0) v.rt_kernel = std::strstr(u.version, "PREEMPT_RT") != nullptr;
  {
    std::ifstream f("/sys/kernel/realtime");
    int flag = 0;
    if (f >> flag && flag == 1) v.rt_kernel = true;
  }
  {
    std::ifstream f("/sys/devices/system/cpu/isolated");
    std::getline(f, v.isolated_cpus);
  }
  char line[320];
  std::snprintf(line, sizeof line,
                "wake-up latency over %.3g s at %.3g ms: p50 %.0f us, p99 %.0f us, p99.9 %.0f us, "
                "max %.0f us (%llu of %llu later than a period); period %s, sensor timeout of "
                "%d periods %s",
                w.duration_s, w.period_s * 1e3, w.p50_us, w.p99_us, w.p999_us, w.max_us,
                static_cast<unsigned long long>(w.over_period),
                static_cast<unsigned long long>(w.samples),
                v.holds_period ? "holds" : "does NOT hold", sensor_timeout_periods,
                v.holds_sensor_timeout ? "holds" : "does NOT hold");
  v.summary = line;
  if (v.holds_period && v.holds_sensor_timeout) return v;
  std::ostringstream a;
  if (!v.holds_sensor_timeout) {
    a << "runs will stop with \"no fresh sensor data\" on this host: use --sensor-timeout "
      << v.suggested_sensor_timeout_periods << " (or longer) or make the host real-time. ";
  }
  if (!v.holds_period)
    a << "This host cannot hold a " << w.period_s * 1e3 << " ms period reliably. ";
  if (!rt.fifo) a << "The thread ran SCHED_OTHER: grant CAP_SYS_NICE or an rtprio limit. ";
  if (!v.rt_kernel) a << "The kernel is not PREEMPT_RT (Debian: linux-image-rt-amd64). ";
  if (v.isolated_cpus.empty()) a << "No CPU is isolated (isolcpus=, then taskset the rig). ";
  v.advice = a.str();
  if (!v.advice.empty()) v.advice.pop_back();
  return v;
}

}  // namespace flexid::rig
