#include "flexid/rig/sim_backend.hpp"

#include "time_util.hpp"

namespace flexid::rig {

SimBackend::SimBackend(const SimBackendOptions& o) : rig_(o.rig), realtime_(o.realtime) {
  scaling() = o.rig.scaling;
}

void SimBackend::open() {
  rig_.reset();
  open_ = true;
  started_ = false;
  rebase_ = false;
  sequence_ = 0;
  command_sequence_ = 0;
  counters_ = {};
}

ReadStatus SimBackend::read_raw(RawSample& out, double /*timeout_s*/) {
  if (!open_) {
    latch_fault(FaultCode::kNotOpen, "sim backend read before open()");
    return ReadStatus::kFault;
  }
  const std::int64_t period_ns = static_cast<std::int64_t>(period_s() * 1e9 + 0.5);
  if (started_) {
    if (!rig_.advance()) {
      latch_fault(FaultCode::kSimulation, rig_.fault_message());
      return ReadStatus::kFault;
    }
  }
  std::int64_t receive_ns;
  if (realtime_) {
    std::int64_t deadline;
    if (!started_ || rebase_) {
      deadline = detail::monotonic_ns();
    } else {
      deadline = detail::to_ns(next_) + period_ns;
      detail::sleep_until_monotonic(deadline);
    }
    next_ = detail::from_ns(deadline);
    // The sample "arrives" at its scheduled instant: wake-up lateness counts as latency.
    receive_ns = detail::realtime_ns() - (detail::monotonic_ns() - deadline);
  } else {
    receive_ns = detail::realtime_ns();
  }
  started_ = true;
  rebase_ = false;
  out = rig_.sample(sequence_++);
  out.host_receive_ns = receive_ns;
  ++counters_.sensor.received;
  ++counters_.sensor.accepted;
  return ReadStatus::kOk;
}

void SimBackend::write_raw(const Command& c) {
  rig_.command(c, command_sequence_++);
  ++counters_.commands_sent;
}

}  // namespace flexid::rig
