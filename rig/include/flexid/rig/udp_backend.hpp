#pragma once
// `udp://HOST:PORT` backend: the host side of docs/rig-protocol.md. open() binds a local port on
// the interface that routes to the target (or --bind), runs the v2 handshake (fresh host nonce,
// the target's welcome checked under the pre-shared key), then announces itself with disabled
// commands until the target streams sensor packets. Each read() returns the freshest
// authenticated sensor packet from that target, each write() answers it. Datagrams that are
// empty, short, corrupt, unauthenticated, of another version, from another peer, replayed or
// out of order are dropped, counted (counters()) and recorded as events (set_event_ring()).
// Version 1 (no authentication) only when options.insecure is set.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "flexid/rig/backend.hpp"

namespace flexid::rig {

struct UdpBackendOptions {
  std::string host = "127.0.0.1";
  int port = 5005;
  /// Local address to bind; "" : the address of the interface that routes to the target
  /// (never 0.0.0.0 unless asked, so the host is not reachable from every network).
  std::string local_host;
  int local_port = 0;              ///< 0: ephemeral.
  double period_s = 1e-3;          ///< The target's period (docs/rig-protocol.md).
  double connect_timeout_s = 2.0;  ///< open() gives up after this without sensor packets.
  /// The pre-shared key of protocol v2 (rig/key_file.hpp). Required unless insecure.
  std::optional<protocol::Key> key;
  /// Protocol v1: CRC only, anybody who can reach the target can drive the arm.
  bool insecure = false;
};

class UdpBackend final : public Backend {
 public:
  /// Throws std::invalid_argument for a bad port, period, or a missing key without insecure.
  explicit UdpBackend(const UdpBackendOptions& o);
  ~UdpBackend() override;
  std::string describe() const override;
  double period_s() const override { return options_.period_s; }
  void open() override;
  void close() override;
  BackendCounters counters() const override { return counters_; }
  void describe_link(std::map<std::string, std::string>& extra) const override;
  /// "v2 hmac-sha256-128" or "v1 crc32 (insecure)".
  std::string protocol_description() const;
  /// 16 hex digits of the key id (protocol::key_id), "" for v1.
  std::string key_id() const;
  /// The local address:port actually bound (after open()).
  std::string local_address() const;

 protected:
  ReadStatus read_raw(RawSample& out, double timeout_s) override;
  void write_raw(const Command& c) override;

 private:
  void handshake(std::int64_t give_up_ns);
  // Books a dropped datagram: counter and event.
  void drop(protocol::DecodeError e, std::size_t bytes, std::int64_t rx_ns);
  void drop(EventKind k, std::size_t bytes, std::int64_t rx_ns, std::uint64_t sequence = 0);

  struct Impl;
  std::unique_ptr<Impl> impl_;
  UdpBackendOptions options_;
  BackendCounters counters_;
  protocol::SequenceFilter filter_;  // v1
  protocol::ReplayWindow window_;    // v2
  std::uint64_t command_sequence_ = 0;
  std::uint64_t last_sensor_sequence_ = 0;
};

}  // namespace flexid::rig
