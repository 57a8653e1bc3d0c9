#pragma once
// The target side of docs/rig-protocol.md on the simulated rig: what `flexid rig-emulator`
// runs. Streams one sensor packet per period (absolute CLOCK_MONOTONIC deadlines) to the peer
// that sent the first valid command packet, applies the freshest command, turns torque off when
// commands stop (watchdog in EmulatedRig), and injects faults for tests: loss, constant delay,
// jitter, duplicates and a stall.
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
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
  /// A non-loopback listen address serves the arm to the network: only when this is set.
  bool listen_public = false;
  /// The pre-shared key of protocol v2. Required unless insecure.
  std::optional<protocol::Key> key;
  /// Protocol v1: CRC only, the first host that sends a command drives the arm.
  bool insecure = false;
  /// rig.watchdog_s <= 0 (no target watchdog) only when this is set.
  bool no_watchdog = false;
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
  protocol::DropCounters commands;     ///< Incoming datagrams (commands and handshakes).
  std::uint64_t sessions_refused = 0;  ///< Authenticated hellos refused: another host's session.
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
  /// Binds the socket (throws std::runtime_error naming the address on failure;
  /// std::invalid_argument for a public address without listen_public, a missing key without
  /// insecure, a watchdog <= 0 without no_watchdog, fault probabilities outside [0, 1]).
  explicit Emulator(const EmulatorOptions& o);
  ~Emulator();
  int port() const;
  /// 16 hex digits identifying the key (protocol::key_id), "" with insecure.
  std::string key_id() const;
  /// Serves until stop becomes true or duration_s is reached. Thread-safe w.r.t. stats().
  void run(const std::atomic<bool>& stop);
  EmulatorStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flexid::rig
