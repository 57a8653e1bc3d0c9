#pragma once
// Real-time set-up of the calling thread: SCHED_FIFO, mlockall, 1 ns timer slack. Each step is
// attempted and reported; without the privilege (EPERM: no CAP_SYS_NICE / RLIMIT_RTPRIO, or
// RLIMIT_MEMLOCK) the run continues with a warning, as with QUARC on a non-RT kernel.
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
  std::string warning;  ///< Empty when everything requested was granted.
  std::string summary() const;  ///< "SCHED_FIFO 80, memory locked" / "SCHED_OTHER, ...".
};

RealtimeStatus setup_realtime_thread(const RealtimeRequest& r = {});

}  // namespace flexid::rig
