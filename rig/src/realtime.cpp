#include "flexid/rig/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>

#include <cerrno>
#include <cstring>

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

}  // namespace flexid::rig
