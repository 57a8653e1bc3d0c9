#pragma once
// The target side of docs/rig-protocol.md on the simulated rig: what `flexid rig-emulator`
// runs. Streams one sensor packet per period (absolute CLOCK_MONOTONIC deadlines) to the peer
// that sent the first valid command packet, applies the freshest command, turns torque off when
// commands stop (watchdog in EmulatedRig), and injects faults for tests: loss, constant delay,
// jitter, duplicates and a stall.
#include <atomic>
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "flexid/rig/emulated_rig.hpp"
#include "flexid/rig/protocol.hpp"

namespace flexid::rig {

struct FaultInjection {
  double loss_probability = 0.0;       ///< Each sensor packet dropped with this probability.
  double duplicate_probability = 0.0;  ///< Each sensor packet sent twice with this probability.
  double delay_s = 0.0;                ///< Constant extra delay of every sensor packet.
  double jitter_s = 0.0;               ///< Extra uniform delay in [0, jitter_s].
  double stall_at_s = -1.0;            ///< Stop serving at this device time (< 0: never) ...
  double stall_duration_s = 0.0;       ///< ... for this long (the device hangs, then resumes).
  std::uint64_t seed = 7;
};

struct EmulatorOptions {
  EmulatedRigOptions rig;
  std::string listen_host = "127.0.0.1";
  int listen_port = 0;  ///< 0: ephemeral (see Emulator::port()).
  /// A peer silent for this long is forgotten (the next host to send a command takes over).
  double peer_timeout_s = 1.0;
  FaultInjection faults;
  /// Stop after this device time (0: until stop is requested).
  double duration_s = 0.0;
};

struct EmulatorStats {
  std::uint64_t ticks = 0;
  std::uint64_t sensor_sent = 0;
  std::uint64_t sensor_lost_injected = 0;
  std::uint64_t sensor_duplicated_injected = 0;
  protocol::DropCounters commands;  ///< Incoming command packets.
  /// Commands that answered sample k but arrived after the deadline of sample k+1.
  std::uint64_t late_commands = 0;
  std::uint64_t watchdog_trips = 0;
  std::uint64_t overruns = 0;  ///< Periods where the emulator itself woke up late (> 1 period).
  std::uint64_t peers = 0;     ///< Distinct sessions served.
  double max_tick_us = 0.0;    ///< Longest simulator step + sample + send of one period.
  bool simulation_fault = false;
  /// The simulated rig's fault (latched until the emulator restarts), when simulation_fault.
  std::array<char, 160> fault_message{};
};

class Emulator {
 public:
  /// Binds the socket (throws std::runtime_error naming the address on failure).
  explicit Emulator(const EmulatorOptions& o);
  ~Emulator();
  int port() const;
  /// Serves until stop becomes true or duration_s is reached. Thread-safe w.r.t. stats().
  void run(const std::atomic<bool>& stop);
  EmulatorStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flexid::rig
