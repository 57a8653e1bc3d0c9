#pragma once
// Clock helpers shared by the loop, the backends and the emulator (private to rig/).
#include <cstdint>
#include <ctime>

namespace flexid::rig::detail {

inline std::int64_t to_ns(const timespec& t) {
  return static_cast<std::int64_t>(t.tv_sec) * 1000000000LL + t.tv_nsec;
}
inline timespec from_ns(std::int64_t ns) {
  timespec t;
  t.tv_sec = static_cast<time_t>(ns / 1000000000LL);
  t.tv_nsec = static_cast<long>(ns % 1000000000LL);
  return t;
}
inline std::int64_t now_ns(clockid_t clock) {
  timespec t;
  clock_gettime(clock, &t);
  return to_ns(t);
}
inline std::int64_t monotonic_ns() { return now_ns(CLOCK_MONOTONIC); }
inline std::int64_t realtime_ns() { return now_ns(CLOCK_REALTIME); }
/// Sleeps until an absolute CLOCK_MONOTONIC instant (restarts on EINTR).
inline void sleep_until_monotonic(std::int64_t deadline_ns) {
  const timespec t = from_ns(deadline_ns);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr) != 0) {
  }
}

}  // namespace flexid::rig::detail
