#pragma once
// Helpers for the rig tests: scratch directories and quick loop options.
#include <unistd.h>

#include <filesystem>
#include <string>

#include "flexid/rig/emulator.hpp"
#include "flexid/rig/loop.hpp"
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

/// A fixed protocol v2 key for loopback tests (never a real rig's).
inline protocol::Key test_key() {
  protocol::Key k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(0x5A ^ (7 * i));
  return k;
}

/// Emulator options with the test key (protocol v2).
inline EmulatorOptions secure_emulator() {
  EmulatorOptions o;
  o.key = test_key();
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
