#include "flexid/rig/emulator.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <random>
#include <stdexcept>

#include "time_util.hpp"
#include "udp_socket.hpp"

namespace flexid::rig {
namespace {

// Sensor packets waiting for their (delayed) send time; fixed capacity, no allocation.
struct Pending {
  std::int64_t send_at_ns = 0;
  std::size_t size = 0;
  std::array<std::uint8_t, protocol::kMaxPacketSize> bytes{};
};
constexpr int kPendingCapacity = 256;

}  // namespace

struct Emulator::Impl {
  EmulatorOptions options;
  EmulatedRig rig;
  detail::UdpSocket socket;
  std::mt19937_64 rng;
  std::uniform_real_distribution<double> uniform{0.0, 1.0};
  std::array<Pending, kPendingCapacity> pending{};
  int pending_count = 0;
  // v1: have_peer after the first valid command. v2: a session is pending after an
  // authenticated hello (peer, nonces, keys known) and established by its first authenticated
  // command; only an established session is served and only it blocks other hosts.
  bool have_peer = false;
  sockaddr_in peer{};
  protocol::MacKey long_term;
  std::string key_id;
  // Pending sessions, one per source address (at most kPendingSessions, the oldest replaced):
  // a replayed hello from another address cannot displace a real host's pending session.
  struct PendingSession {
    bool used = false;
    sockaddr_in peer{};
    protocol::Nonce host_nonce{};
    std::array<std::uint8_t, protocol::kWelcomeSize> welcome{};
    protocol::SessionKeys keys;
    std::int64_t created_ns = 0;
  };
  static constexpr int kPendingSessions = 8;
  std::array<PendingSession, kPendingSessions> pendings{};
  protocol::SessionKeys session_keys;
  protocol::ReplayWindow command_window;
  bool command_applied = false;
  std::int64_t last_command_ns = 0;
  bool last_enable = false;
  static constexpr std::int64_t kReleaseAfterNs = 50'000'000;  // 50 ms
  protocol::SequenceFilter command_filter;
  std::uint32_t sequence = 0;
  mutable std::mutex stats_mutex;  // Only between the serving thread and stats() readers.
  EmulatorStats stats;
  EmulatorStats local;  // Updated lock-free by the serving thread, published once per tick.

  explicit Impl(const EmulatorOptions& o) : options(o), rig(o.rig), rng(o.faults.seed) {
    detail::check_port(o.listen_port, "rig-emulator --listen", true);
    if (!o.insecure && !o.key) {
      throw std::invalid_argument(
          "rig-emulator: protocol v2 needs the rig key (--key FILE, made by `flexid rig keygen`); "
          "--insecure serves the unauthenticated v1 protocol instead");
    }
    if (!(o.rig.watchdog_s > 0.0) && !o.no_watchdog) {
      throw std::invalid_argument("rig-emulator: watchdog must be > 0 s (got " +
                                  std::to_string(o.rig.watchdog_s) +
                                  "); a target without a watchdog needs --no-watchdog");
    }
    const auto probability = [](double p, const char* what) {
      if (!(p >= 0.0 && p <= 1.0)) {
        throw std::invalid_argument(std::string("rig-emulator: ") + what +
                                    " must be in [0, 1], got " + std::to_string(p));
      }
    };
    probability(o.faults.loss_probability, "--loss");
    probability(o.faults.duplicate_probability, "--duplicate");
    const auto delay = [](double d, const char* what) {
      if (!(d >= 0.0 && d <= 1.0)) {
        throw std::invalid_argument(std::string("rig-emulator: ") + what +
                                    " must be in [0, 1000] ms, got " + std::to_string(d * 1e3));
      }
    };
    delay(o.faults.delay_s, "--delay-ms");
    delay(o.faults.jitter_s, "--jitter-ms");
    if (!(o.faults.stall_duration_s >= 0.0 && o.faults.stall_duration_s <= 3600.0)) {
      throw std::invalid_argument("rig-emulator: --stall-ms must be in [0, 3.6e6]");
    }
    if (!std::isfinite(o.faults.stall_at_s))
      throw std::invalid_argument("rig-emulator: --stall-at must be finite");
    if (!(o.peer_timeout_s > 0.0 && o.peer_timeout_s <= 3600.0)) {
      throw std::invalid_argument("rig-emulator: peer timeout must be in (0, 3600] s");
    }
    const sockaddr_in a = detail::resolve_ipv4(o.listen_host, o.listen_port);
    if (!detail::is_loopback(a) && !o.listen_public) {
      throw std::invalid_argument(
          "rig-emulator: --listen " + o.listen_host +
          " is not a loopback address: it would serve the arm to the network; add --listen-public "
          "if that is what you want");
    }
    if (!o.insecure) {
      long_term = protocol::MacKey(*o.key);
      key_id = protocol::key_id(long_term);
    }
    socket.bind(o.listen_host, o.listen_port);
  }

  void schedule(const std::uint8_t* bytes, std::size_t size, std::int64_t at_ns) {
    if (pending_count == kPendingCapacity) return;  // Cannot happen for delays < 256 periods.
    Pending& p = pending[pending_count++];
    p.send_at_ns = at_ns;
    p.size = size;
    std::copy(bytes, bytes + size, p.bytes.begin());
  }

  void flush_due(std::int64_t now_ns) {
    int kept = 0;
    for (int i = 0; i < pending_count; ++i) {
      if (pending[i].send_at_ns <= now_ns) {
        if (have_peer && socket.send_to({pending[i].bytes.data(), pending[i].size}, peer)) {
          ++local.sensor_sent;
        }
      } else {
        pending[kept++] = pending[i];
      }
    }
    pending_count = kept;
  }

  std::int64_t earliest_pending() const {
    std::int64_t t = INT64_MAX;
    for (int i = 0; i < pending_count; ++i) t = std::min(t, pending[i].send_at_ns);
    return t;
  }

  // A session whose last command disabled the drive and that has been silent since is not
  // controlling anything: a new host may take over at once instead of waiting out the peer
  // timeout (a host that closes ends with such a command).
  bool session_released(std::int64_t now_mono) const {
    return !last_enable && now_mono - last_command_ns > kReleaseAfterNs;
  }

  void start_session(const sockaddr_in& from, std::int64_t now_mono) {
    have_peer = true;
    peer = from;
    sequence = 0;
    command_filter.reset();
    command_window.reset();
    command_applied = false;
    pending_count = 0;
    last_command_ns = now_mono;
    last_enable = false;
    ++local.peers;
  }

  void apply(const protocol::CommandPacket& c, std::int64_t now_mono) {
    last_command_ns = now_mono;
    last_enable = c.enable;
    command_applied = true;
    if (sequence > 0 && c.sensor_sequence + 1 < sequence - 1) ++local.late_commands;
    rig.command(Command{c.mode, c.value, c.enable}, c.sequence);
  }

  void handle_v1(std::span<const std::uint8_t> in, const sockaddr_in& from, std::int64_t now_mono) {
    protocol::CommandPacket c;
    const protocol::DecodeError e = protocol::decode(in, c);
    if (e != protocol::DecodeError::kNone) {
      protocol::count_decode_error(e, local.commands);
      return;
    }
    if (have_peer && !detail::same_peer(from, peer)) {
      if (!session_released(now_mono)) {
        ++local.commands.foreign_peer;
        return;
      }
      have_peer = false;
    }
    // A new session: sequences restart, the first command must not be stale state.
    if (!have_peer) start_session(from, now_mono);
    if (!command_filter.accept(static_cast<std::uint32_t>(c.sequence), local.commands)) return;
    apply(c, now_mono);
  }

  // An established session is never handed over, whoever asks: the host that holds it
  // releases it (enable = 0, then silence) or goes silent for the peer timeout. Counts and
  // returns true when a new session must be refused.
  bool refuse_while_held(std::int64_t now_mono) {
    if (!have_peer || session_released(now_mono)) return false;
    ++local.commands.handshake;
    ++local.sessions_refused;
    return true;
  }

  PendingSession* pending_for(const sockaddr_in& from) {
    for (PendingSession& p : pendings) {
      if (p.used && detail::same_peer(p.peer, from)) return &p;
    }
    return nullptr;
  }

  void handle_hello(std::span<const std::uint8_t> in, const sockaddr_in& from,
                    std::int64_t now_mono) {
    protocol::Hello h;
    const protocol::DecodeError e = protocol::decode(in, long_term, h);
    if (e != protocol::DecodeError::kNone) {
      protocol::count_decode_error(e, local.commands);
      return;
    }
    if (refuse_while_held(now_mono)) return;
    PendingSession* p = pending_for(from);
    if (p != nullptr && h.host_nonce == p->host_nonce) {
      // The host repeats its hello until a welcome arrives: answer with the same nonces.
      ++local.commands.handshake;
      socket.send_to(p->welcome, from);
      return;
    }
    if (p == nullptr) {
      p = &pendings[0];
      for (PendingSession& q : pendings) {
        if (!q.used) {
          p = &q;
          break;
        }
        if (q.created_ns < p->created_ns) p = &q;
      }
    }
    // A newer hello from the same address replaces that address's pending session; only the
    // first authenticated command establishes a session, so a replayed hello is useless.
    p->used = true;
    p->peer = from;
    p->host_nonce = h.host_nonce;
    p->created_ns = now_mono;
    const protocol::Nonce target_nonce = protocol::random_nonce();
    p->keys = protocol::derive_session_keys(long_term, h.host_nonce, target_nonce);
    protocol::encode(protocol::Welcome{h.host_nonce, target_nonce}, long_term, p->welcome);
    ++local.commands.accepted;
    socket.send_to(p->welcome, from);
  }

  void handle_command_v2(std::span<const std::uint8_t> in, const sockaddr_in& from,
                         std::int64_t now_mono) {
    protocol::CommandPacket c;
    const bool from_session = have_peer && detail::same_peer(from, peer);
    PendingSession* p = pending_for(from);
    if (!from_session && p == nullptr) {
      if (have_peer)
        ++local.commands.foreign_peer;
      else
        ++local.commands.no_session;
      return;
    }
    if (from_session) {
      const protocol::DecodeError e = protocol::decode(in, session_keys.host_to_target, c);
      if (e == protocol::DecodeError::kNone) {
        if (command_window.accept(c.sequence, local.commands)) apply(c, now_mono);
        return;
      }
      if (p == nullptr) {
        protocol::count_decode_error(e, local.commands);
        return;
      }
    }
    // The first authenticated command of a pending session establishes it (the session it
    // replaces, if any, was released or timed out: checked again here).
    const protocol::DecodeError e = protocol::decode(in, p->keys.host_to_target, c);
    if (e != protocol::DecodeError::kNone) {
      protocol::count_decode_error(e, local.commands);
      return;
    }
    if (refuse_while_held(now_mono)) return;
    start_session(from, now_mono);
    session_keys = p->keys;
    for (PendingSession& q : pendings) q.used = false;
    if (command_window.accept(c.sequence, local.commands)) apply(c, now_mono);
  }

  void handle_datagram(std::span<const std::uint8_t> data, std::size_t size,
                       const sockaddr_in& from, std::int64_t now_mono) {
    ++local.commands.received;
    if (size > data.size()) {
      ++local.commands.short_packets;  // Oversized: longer than any packet.
      return;
    }
    const std::span<const std::uint8_t> in = data.first(size);
    if (options.insecure) {
      handle_v1(in, from, now_mono);
      return;
    }
    std::uint16_t version = 0;
    protocol::PacketType type{};
    if (const auto e = protocol::peek(in, version, type); e != protocol::DecodeError::kNone) {
      protocol::count_decode_error(e, local.commands);
      return;
    }
    if (version != protocol::kVersion2) {
      ++local.commands.wrong_version;
      return;
    }
    if (type == protocol::PacketType::kHello) {
      handle_hello(in, from, now_mono);
    } else if (type == protocol::PacketType::kCommand) {
      handle_command_v2(in, from, now_mono);
    } else {
      ++local.commands.corrupt;
    }
  }

  // try_lock: a reader holding the lock never delays the serving thread; the next tick
  // publishes instead.
  void publish(bool force = false) {
    if (force) {
      std::lock_guard<std::mutex> lock(stats_mutex);
      stats = local;
    } else if (stats_mutex.try_lock()) {
      stats = local;
      stats_mutex.unlock();
    }
  }

  void run(const std::atomic<bool>& stop) {
    const std::int64_t period_ns = static_cast<std::int64_t>(rig.period_s() * 1e9 + 0.5);
    const FaultInjection& f = options.faults;
    std::array<std::uint8_t, 2048> buf{};
    std::array<std::uint8_t, protocol::kMaxPacketSize> out{};
    const std::size_t packet_size =
        options.insecure ? protocol::kSensorPacketSize : protocol::kSensorPacketSizeV2;
    std::int64_t deadline = detail::monotonic_ns();
    bool first = true;
    bool stalled_done = f.stall_at_s < 0.0;
    bool was_tripped = false;
    while (!stop.load(std::memory_order_relaxed)) {
      const std::int64_t tick_start = detail::monotonic_ns();
      if (!first && !rig.advance() && !local.simulation_fault) {
        local.simulation_fault = true;
        std::snprintf(local.fault_message.data(), local.fault_message.size(), "%s",
                      rig.fault_message());
      }
      first = false;
      ++local.ticks;
      if (rig.watchdog_tripped() && !was_tripped) ++local.watchdog_trips;
      was_tripped = rig.watchdog_tripped();
      if (options.duration_s > 0.0 && rig.time_s() >= options.duration_s - 1e-12) break;
      const std::int64_t now = detail::monotonic_ns();
      if (now - deadline > period_ns) ++local.overruns;
      if (have_peer &&
          now - last_command_ns > static_cast<std::int64_t>(options.peer_timeout_s * 1e9)) {
        // Torque is already off (the watchdog is much shorter); with no watchdog, turn it off.
        have_peer = false;
        pending_count = 0;
        rig.command(Command{}, rig.last_command_sequence());
      }
      if (have_peer) {
        RawSample s = rig.sample(sequence);
        protocol::SensorPacket p;
        p.sequence = sequence++;
        p.target_time_ns = static_cast<std::uint64_t>(rig.time_s() * 1e9 + 0.5);
        p.encoder_counts = s.encoder_counts;
        p.gauges = s.gauges;
        p.status = s.status;
        p.command_sequence = command_applied    ? rig.last_command_sequence()
                             : options.insecure ? 0
                                                : protocol::kNoCommand;
        p.applied_torque_n_m = s.applied_torque_n_m;
        p.tip_truth_m = s.tip_truth_m;
        if (options.insecure) {
          protocol::encode(p, out);
        } else {
          protocol::encode(p, session_keys.target_to_host, out);
        }
        if (f.loss_probability > 0.0 && uniform(rng) < f.loss_probability) {
          ++local.sensor_lost_injected;
        } else {
          const int copies =
              (f.duplicate_probability > 0.0 && uniform(rng) < f.duplicate_probability) ? 2 : 1;
          if (copies == 2) ++local.sensor_duplicated_injected;
          for (int k = 0; k < copies; ++k) {
            double delay = f.delay_s;
            if (f.jitter_s > 0.0) delay += f.jitter_s * uniform(rng);
            schedule(out.data(), packet_size, deadline + static_cast<std::int64_t>(delay * 1e9));
          }
        }
      }
      local.max_tick_us = std::max(local.max_tick_us, (detail::monotonic_ns() - tick_start) * 1e-3);
      publish();
      if (!stalled_done && rig.time_s() >= f.stall_at_s) {
        // The device hangs: nothing is served, nothing is read; the clock runs on.
        stalled_done = true;
        detail::sleep_until_monotonic(detail::monotonic_ns() +
                                      static_cast<std::int64_t>(f.stall_duration_s * 1e9));
        deadline = detail::monotonic_ns();
        pending_count = 0;
        continue;
      }
      flush_due(detail::monotonic_ns());
      deadline += period_ns;
      // Receive commands and send delayed packets until the next sample instant.
      for (;;) {
        std::int64_t mono = detail::monotonic_ns();
        flush_due(mono);
        if (mono >= deadline) break;
        const std::int64_t until = std::min(deadline, earliest_pending());
        sockaddr_in from{};
        std::int64_t rx_ns = 0;
        std::size_t n = 0;
        const auto rx = socket.receive(buf, n, from, rx_ns, until - mono);
        if (rx == detail::UdpSocket::Rx::kDatagram)
          handle_datagram(buf, n, from, detail::monotonic_ns());
        if (stop.load(std::memory_order_relaxed)) break;
      }
      // If the emulator itself fell far behind (debugger, stall), resynchronize.
      if (detail::monotonic_ns() - deadline > 100 * period_ns) deadline = detail::monotonic_ns();
    }
    // Leave the arm safe.
    rig.command(Command{}, 0);
    publish(true);
  }
};

Emulator::Emulator(const EmulatorOptions& o) : impl_(std::make_unique<Impl>(o)) {}
Emulator::~Emulator() = default;
int Emulator::port() const { return impl_->socket.local_port(); }
std::string Emulator::key_id() const { return impl_->key_id; }
void Emulator::run(const std::atomic<bool>& stop) { impl_->run(stop); }
EmulatorStats Emulator::stats() const {
  std::lock_guard<std::mutex> lock(impl_->stats_mutex);
  return impl_->stats;
}

}  // namespace flexid::rig
