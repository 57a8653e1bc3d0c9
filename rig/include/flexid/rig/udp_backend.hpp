#pragma once
// `udp://HOST:PORT` backend: the host side of docs/rig-protocol.md. open() binds a local port
// and announces itself with disabled commands until the target streams sensor packets; each
// read() returns the freshest valid sensor packet from that target, each write() answers it.
// Datagrams that are short, corrupt, of another version, from another peer, duplicated or out
// of order are dropped and counted (counters()).
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "flexid/rig/backend.hpp"

namespace flexid::rig {

struct UdpBackendOptions {
  std::string host = "127.0.0.1";
  int port = 5005;
  std::string local_host = "0.0.0.0";
  int local_port = 0;              ///< 0: ephemeral.
  double period_s = 1e-3;          ///< The target's period (docs/rig-protocol.md).
  double connect_timeout_s = 2.0;  ///< open() gives up after this without sensor packets.
};

class UdpBackend final : public Backend {
 public:
  explicit UdpBackend(const UdpBackendOptions& o);
  ~UdpBackend() override;
  std::string describe() const override;
  double period_s() const override { return options_.period_s; }
  void open() override;
  void close() override;
  BackendCounters counters() const override { return counters_; }

 protected:
  ReadStatus read_raw(RawSample& out, double timeout_s) override;
  void write_raw(const Command& c) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  UdpBackendOptions options_;
  BackendCounters counters_;
  protocol::SequenceFilter filter_;
  std::uint32_t command_sequence_ = 0;
  std::uint32_t last_sensor_sequence_ = 0;
};

}  // namespace flexid::rig
