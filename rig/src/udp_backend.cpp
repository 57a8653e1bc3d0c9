#include "flexid/rig/udp_backend.hpp"

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "time_util.hpp"
#include "udp_socket.hpp"

namespace flexid::rig {

struct UdpBackend::Impl {
  detail::UdpSocket socket;
  sockaddr_in peer{};
  std::array<std::uint8_t, 2048> buf{};
};

UdpBackend::UdpBackend(const UdpBackendOptions& o) : impl_(std::make_unique<Impl>()), options_(o) {
  if (!(o.period_s > 0.0)) throw std::invalid_argument("udp backend: period_s must be > 0");
}
UdpBackend::~UdpBackend() = default;

std::string UdpBackend::describe() const {
  return "udp://" + options_.host + ":" + std::to_string(options_.port);
}

void UdpBackend::open() {
  impl_->peer = detail::resolve_ipv4(options_.host, options_.port);
  impl_->socket.bind(options_.local_host, options_.local_port);
  counters_ = {};
  filter_.reset();
  command_sequence_ = 0;
  // Announce: disabled commands every 10 ms until the first sensor packet from the target.
  const std::int64_t give_up = detail::monotonic_ns() +
                               static_cast<std::int64_t>(options_.connect_timeout_s * 1e9);
  RawSample first;
  while (detail::monotonic_ns() < give_up) {
    write_raw(Command{CommandMode::kTorque, 0.0, false});
    if (read_raw(first, 0.01) == ReadStatus::kOk) return;
  }
  impl_->socket.close();
  throw std::runtime_error(describe() + ": no sensor packets from the target within " +
                           std::to_string(options_.connect_timeout_s) +
                           " s (is `flexid rig-emulator` or the target running?)");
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
  for (;;) {
    // Once a packet is in hand only drain what is already queued: the freshest one wins.
    const std::int64_t wait = have ? 0 : deadline - detail::monotonic_ns();
    sockaddr_in from{};
    std::int64_t rx_ns = 0;
    const long n = impl_->socket.receive(impl_->buf, from, rx_ns, wait);
    if (n < 0) {
      latch_fault(FaultCode::kIo, "udp receive failed");
      return ReadStatus::kFault;
    }
    if (n == 0) break;
    ++counters_.sensor.received;
    if (!detail::same_peer(from, impl_->peer)) {
      ++counters_.sensor.foreign_peer;
      continue;
    }
    protocol::SensorPacket q;
    const auto size = static_cast<std::size_t>(n);
    const protocol::DecodeError e =
        size > impl_->buf.size() ? protocol::DecodeError::kLong
                                 : protocol::decode({impl_->buf.data(), size}, q);
    if (e != protocol::DecodeError::kNone) {
      protocol::count_decode_error(e, counters_.sensor);
      continue;
    }
    if (!filter_.accept(q.sequence, counters_.sensor)) continue;
    if (have) ++counters_.sensor.superseded;
    p = q;
    have = true;
    out.host_receive_ns = rx_ns;
  }
  if (!have) {
    ++counters_.timeouts;
    return ReadStatus::kTimeout;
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
  std::array<std::uint8_t, protocol::kCommandPacketSize> bytes;
  const std::size_t n = protocol::encode(p, bytes);
  if (!impl_->socket.send_to({bytes.data(), n}, impl_->peer)) {
    latch_fault(FaultCode::kIo, "udp send failed");
    return;
  }
  ++counters_.commands_sent;
}

}  // namespace flexid::rig
