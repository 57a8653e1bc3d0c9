#include "flexid/rig/udp_backend.hpp"

#include <arpa/inet.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "time_util.hpp"
#include "udp_socket.hpp"

namespace flexid::rig {
namespace {

EventKind event_of(protocol::DecodeError e) {
  switch (e) {
    case protocol::DecodeError::kShort:
      return EventKind::kShort;
    case protocol::DecodeError::kLong:
      return EventKind::kLong;
    case protocol::DecodeError::kBadVersion:
      return EventKind::kWrongVersion;
    case protocol::DecodeError::kBadMac:
      return EventKind::kUnauthenticated;
    default:
      return EventKind::kCorrupt;
  }
}

}  // namespace

struct UdpBackend::Impl {
  detail::UdpSocket socket;
  sockaddr_in peer{};
  sockaddr_in from{};  // Source of the datagram being handled (for events).
  std::array<std::uint8_t, 2048> buf{};
  protocol::MacKey long_term;
  protocol::SessionKeys session;
  std::string key_id;
  std::string local;
};

UdpBackend::UdpBackend(const UdpBackendOptions& o) : impl_(std::make_unique<Impl>()), options_(o) {
  if (!(o.period_s > 0.0)) throw std::invalid_argument("udp backend: period_s must be > 0");
  detail::check_port(o.port, "udp backend target", false);
  detail::check_port(o.local_port, "udp backend --bind", true);
  if (!o.insecure && !o.key) {
    throw std::invalid_argument(
        "udp backend: protocol v2 needs the rig key (--key FILE, made by `flexid rig keygen`); "
        "--insecure runs the unauthenticated v1 protocol instead");
  }
  if (!o.insecure) {
    impl_->long_term = protocol::MacKey(*o.key);
    impl_->key_id = protocol::key_id(impl_->long_term);
  }
}
UdpBackend::~UdpBackend() = default;

std::string UdpBackend::describe() const {
  return "udp://" + options_.host + ":" + std::to_string(options_.port);
}
std::string UdpBackend::protocol_description() const {
  return options_.insecure ? "v1 crc32 (insecure: unauthenticated)" : "v2 hmac-sha256-128";
}
std::string UdpBackend::key_id() const { return impl_->key_id; }
void UdpBackend::describe_link(std::map<std::string, std::string>& extra) const {
  extra["rig_link_protocol"] = protocol_description();
  if (!options_.insecure) extra["rig_link_key_id"] = impl_->key_id;
  extra["rig_link_local_address"] = impl_->local;
}
std::string UdpBackend::local_address() const { return impl_->local; }

void UdpBackend::drop(EventKind k, std::size_t bytes, std::int64_t rx_ns, std::uint64_t sequence) {
  TransportEvent e;
  e.host_time_ns = rx_ns;
  e.kind = k;
  e.bytes = static_cast<std::uint32_t>(bytes);
  e.peer_ipv4 = ntohl(impl_->from.sin_addr.s_addr);
  e.peer_port = ntohs(impl_->from.sin_port);
  e.sequence = sequence;
  record_event(e);
}

void UdpBackend::drop(protocol::DecodeError e, std::size_t bytes, std::int64_t rx_ns) {
  protocol::count_decode_error(e, counters_.sensor);
  drop(event_of(e), bytes, rx_ns);
}

void UdpBackend::handshake(std::int64_t give_up_ns) {
  const protocol::Nonce nonce = protocol::random_nonce();
  std::array<std::uint8_t, protocol::kHelloSize> hello{};
  protocol::encode(protocol::Hello{nonce}, impl_->long_term, hello);
  std::uint64_t from_target = 0, failed_auth = 0;
  while (detail::monotonic_ns() < give_up_ns) {
    if (!impl_->socket.send_to(hello, impl_->peer)) {
      throw std::runtime_error(describe() + ": cannot send the handshake: " + std::strerror(errno));
    }
    const std::int64_t resend_at = detail::monotonic_ns() + 10'000'000;
    for (;;) {
      const std::int64_t wait = resend_at - detail::monotonic_ns();
      if (wait <= 0) break;
      std::size_t n = 0;
      std::int64_t rx_ns = 0;
      const auto rx = impl_->socket.receive(impl_->buf, n, impl_->from, rx_ns, wait);
      if (rx == detail::UdpSocket::Rx::kTimeout) break;
      if (rx == detail::UdpSocket::Rx::kError) {
        throw std::runtime_error(describe() + ": receive failed: " + std::strerror(errno));
      }
      ++counters_.sensor.received;
      if (!detail::same_peer(impl_->from, impl_->peer)) {
        ++counters_.sensor.foreign_peer;
        drop(EventKind::kForeignPeer, n, rx_ns);
        continue;
      }
      ++from_target;
      if (n > impl_->buf.size()) {
        drop(protocol::DecodeError::kLong, n, rx_ns);
        continue;
      }
      const std::span<const std::uint8_t> in(impl_->buf.data(), n);
      std::uint16_t version = 0;
      protocol::PacketType type{};
      if (auto e = protocol::peek(in, version, type); e != protocol::DecodeError::kNone) {
        drop(e, n, rx_ns);
        continue;
      }
      if (version == protocol::kVersion2 && type == protocol::PacketType::kSensor) {
        // A stream of a session this host does not have keys for yet (an earlier run).
        ++counters_.sensor.handshake;
        drop(EventKind::kHandshake, n, rx_ns);
        continue;
      }
      protocol::Welcome w;
      const protocol::DecodeError e = protocol::decode(in, impl_->long_term, w);
      if (e != protocol::DecodeError::kNone) {
        if (e == protocol::DecodeError::kBadMac) ++failed_auth;
        drop(e, n, rx_ns);
        continue;
      }
      if (w.host_nonce != nonce) {  // A welcome for another (earlier) hello.
        ++counters_.sensor.handshake;
        drop(EventKind::kHandshake, n, rx_ns);
        continue;
      }
      impl_->session = protocol::derive_session_keys(impl_->long_term, nonce, w.target_nonce);
      return;
    }
  }
  impl_->socket.close();
  std::string why = describe() + ": no authenticated welcome from the target within " +
                    std::to_string(options_.connect_timeout_s) + " s";
  if (failed_auth > 0) {
    why += ": " + std::to_string(failed_auth) +
           " replies failed authentication: the target uses another key (this key's id is " +
           impl_->key_id + "; `flexid rig-emulator` prints its own)";
  } else if (counters_.sensor.wrong_version > 0) {
    why +=
        ": the target answers with protocol v1 (start it with --key FILE, or run both "
        "sides with --insecure)";
  } else if (from_target > 0) {
    why += " (" + std::to_string(from_target) +
           " datagrams from it, none a welcome: is "
           "another host's session still active?)";
  } else {
    why += " (is `flexid rig-emulator --key FILE` or the target running?)";
  }
  throw std::runtime_error(why);
}

void UdpBackend::open() {
  impl_->peer = detail::resolve_ipv4(options_.host, options_.port);
  const std::string local =
      options_.local_host.empty() ? detail::route_source_address(impl_->peer) : options_.local_host;
  impl_->socket.bind(local, options_.local_port);
  impl_->local = local + ":" + std::to_string(impl_->socket.local_port());
  counters_ = {};
  filter_.reset();
  window_.reset();
  command_sequence_ = 0;
  last_sensor_sequence_ = 0;
  const std::int64_t give_up =
      detail::monotonic_ns() + static_cast<std::int64_t>(options_.connect_timeout_s * 1e9);
  RawSample first;
  while (detail::monotonic_ns() < give_up && !fault()) {
    // v2: a fresh handshake per attempt; when no sensor packet follows within 250 ms (the
    // welcome was for a pending session the target has since dropped), start over.
    std::int64_t attempt_end = give_up;
    if (!options_.insecure) {
      handshake(give_up);
      window_.reset();
      command_sequence_ = 0;
      attempt_end = std::min(give_up, detail::monotonic_ns() + 250'000'000);
    }
    // Announce: disabled commands every 10 ms until the first sensor packet from the target.
    while (detail::monotonic_ns() < attempt_end) {
      write_raw(Command{CommandMode::kTorque, 0.0, false});
      if (read_raw(first, 0.01) == ReadStatus::kOk) return;
      if (fault()) break;
    }
  }
  impl_->socket.close();
  throw std::runtime_error(describe() + ": no sensor packets from the target within " +
                           std::to_string(options_.connect_timeout_s) + " s" +
                           (options_.insecure
                                ? " (is `flexid rig-emulator --insecure` or the target running?)"
                                : " after the handshake"));
}

void UdpBackend::close() {
  if (impl_->socket.is_open()) {
    write_raw(Command{CommandMode::kTorque, 0.0, false});
    impl_->socket.close();
  }
}

ReadStatus UdpBackend::read_raw(RawSample& out, double timeout_s) {
  if (!impl_->socket.is_open()) {
    latch_fault(FaultCode::kNotOpen, "udp backend read before open()");
    return ReadStatus::kFault;
  }
  const std::int64_t deadline = detail::monotonic_ns() + static_cast<std::int64_t>(timeout_s * 1e9);
  bool have = false;
  protocol::SensorPacket p;
  std::int64_t have_rx_ns = 0;
  std::size_t have_bytes = 0;
  for (;;) {
    // Once a packet is in hand only drain what is already queued: the freshest one wins.
    const std::int64_t wait = have ? 0 : deadline - detail::monotonic_ns();
    std::size_t n = 0;
    std::int64_t rx_ns = 0;
    const auto rx = impl_->socket.receive(impl_->buf, n, impl_->from, rx_ns, wait);
    if (rx == detail::UdpSocket::Rx::kError) {
      latch_fault(FaultCode::kIo, "udp receive failed");
      return ReadStatus::kFault;
    }
    if (rx == detail::UdpSocket::Rx::kTimeout) break;
    ++counters_.sensor.received;
    if (!detail::same_peer(impl_->from, impl_->peer)) {
      ++counters_.sensor.foreign_peer;
      drop(EventKind::kForeignPeer, n, rx_ns);
      continue;
    }
    if (n > impl_->buf.size()) {
      drop(protocol::DecodeError::kLong, n, rx_ns);
      continue;
    }
    const std::span<const std::uint8_t> in(impl_->buf.data(), n);
    protocol::SensorPacket q;
    protocol::DecodeError e;
    if (options_.insecure) {
      e = protocol::decode(in, q);
    } else {
      std::uint16_t version = 0;
      protocol::PacketType type{};
      e = protocol::peek(in, version, type);
      if (e == protocol::DecodeError::kNone && version == protocol::kVersion2 &&
          type == protocol::PacketType::kWelcome) {
        // A retransmitted welcome (the target answered two hellos): harmless.
        ++counters_.sensor.handshake;
        drop(EventKind::kHandshake, n, rx_ns);
        continue;
      }
      if (e == protocol::DecodeError::kNone)
        e = protocol::decode(in, impl_->session.target_to_host, q);
    }
    if (e != protocol::DecodeError::kNone) {
      drop(e, n, rx_ns);
      continue;
    }
    const std::uint64_t duplicates_before = counters_.sensor.duplicates;
    const bool fresh =
        options_.insecure ? filter_.accept(static_cast<std::uint32_t>(q.sequence), counters_.sensor)
                          : window_.accept(q.sequence, counters_.sensor);
    if (!fresh) {
      // The filter counted it as a duplicate or as out of order; the event says which.
      drop(counters_.sensor.duplicates != duplicates_before ? EventKind::kDuplicate
                                                            : EventKind::kOutOfOrder,
           n, rx_ns, q.sequence);
      continue;
    }
    if (have) {
      ++counters_.sensor.superseded;
      drop(EventKind::kSuperseded, have_bytes, have_rx_ns, p.sequence);
    }
    p = q;
    have = true;
    have_rx_ns = rx_ns;
    have_bytes = n;
    out.host_receive_ns = rx_ns;
  }
  if (!have) {
    ++counters_.timeouts;
    return ReadStatus::kTimeout;
  }
  // The target echoes the last command it applied: one this host never sent means somebody
  // else's command reached the arm (or the target is confused). Either way: stop.
  if (!options_.insecure && p.command_sequence != protocol::kNoCommand &&
      p.command_sequence >= command_sequence_) {
    drop(EventKind::kCommandEcho, have_bytes, have_rx_ns, p.command_sequence);
    char msg[160];
    std::snprintf(msg, sizeof msg,
                  "target reports applying command %llu, but this host sent only commands 0..%lld",
                  static_cast<unsigned long long>(p.command_sequence),
                  static_cast<long long>(command_sequence_) - 1);
    latch_fault(FaultCode::kDeviceFault, msg);
    return ReadStatus::kFault;
  }
  last_sensor_sequence_ = p.sequence;
  out.sequence = p.sequence;
  out.device_time_s = static_cast<double>(p.target_time_ns) * 1e-9;
  out.encoder_counts = p.encoder_counts;
  out.gauges = p.gauges;
  out.status = p.status;
  out.applied_torque_n_m = p.applied_torque_n_m;
  out.tip_truth_m = p.tip_truth_m;
  return ReadStatus::kOk;
}

void UdpBackend::write_raw(const Command& c) {
  if (!impl_->socket.is_open()) return;
  protocol::CommandPacket p;
  p.sequence = command_sequence_++;
  p.sensor_sequence = last_sensor_sequence_;
  p.mode = c.mode;
  p.enable = c.enable;
  p.value = c.value;
  std::array<std::uint8_t, protocol::kMaxPacketSize> bytes;
  const std::size_t n = options_.insecure
                            ? protocol::encode(p, bytes)
                            : protocol::encode(p, impl_->session.host_to_target, bytes);
  if (!impl_->socket.send_to({bytes.data(), n}, impl_->peer)) {
    latch_fault(FaultCode::kIo, "udp send failed");
    return;
  }
  ++counters_.commands_sent;
}

}  // namespace flexid::rig
