#pragma once
// Helpers for the rig tests: scratch directories and quick loop options.
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>
#include <thread>

#include "flexid/rig/emulator.hpp"
#include "flexid/rig/loop.hpp"
#include "flexid/rig/realtime.hpp"
#include "flexid/rig/udp_backend.hpp"

namespace flexid::rig::test {

inline std::string scratch_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("flexid-rig-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline LoopOptions quick_options(const std::string& log, double duration_s) {
  LoopOptions o;
  o.duration_s = duration_s;
  o.log_path = log;
  o.overwrite = true;
  o.realtime = false;  // Tests do not lock memory or change the scheduler.
  o.calibration_samples = 20;
  o.metadata.has_params = true;
  o.metadata.params = model::preset("ist-rig");
  o.platform_check_s = 0.0;  // Its own test (link_security_test.cpp).
  return o;
}

/// The emulator served from a thread of the test process, like the emulator process: at
/// SCHED_FIFO when permitted (the machine is shared). Stops and joins on destruction.
class EmulatorThread {
 public:
  explicit EmulatorThread(EmulatorOptions o) : emulator_(o) {
    thread_ = std::thread([this] {
      setup_realtime_thread({.fifo = true, .priority = 81, .lock_memory = false});
      emulator_.run(stop_);
    });
  }
  ~EmulatorThread() {
    stop_ = true;
    thread_.join();
  }
  int port() const { return emulator_.port(); }
  EmulatorStats stats() const { return emulator_.stats(); }

 private:
  Emulator emulator_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// A fixed protocol v2 key for loopback tests (never a real rig's).
inline protocol::Key test_key() {
  protocol::Key k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(0x5A ^ (7 * i));
  return k;
}

/// Emulator options with the test key (protocol v2) and a 200 ms target watchdog: on this
/// shared 2-vCPU machine a loaded host thread can miss the default 20 ms (the watchdog has its
/// own test, Emulator.TurnsTorqueOffWhenCommandsStop).
inline EmulatorOptions secure_emulator() {
  EmulatorOptions o;
  o.key = test_key();
  o.rig.watchdog_s = 0.2;
  return o;
}

/// The host side to an emulator on loopback, protocol v2 with the test key.
inline UdpBackendOptions udp_to(int port) {
  UdpBackendOptions u;
  u.host = "127.0.0.1";
  u.port = port;
  u.local_host = "127.0.0.1";
  u.key = test_key();
  return u;
}

}  // namespace flexid::rig::test
