#include "flexid/rig/emulator.hpp"

#include <cstdio>

#include <array>
#include <mutex>
#include <random>

#include "time_util.hpp"
#include "udp_socket.hpp"

namespace flexid::rig {
namespace {

// Sensor packets waiting for their (delayed) send time; fixed capacity, no allocation.
struct Pending {
  std::int64_t send_at_ns = 0;
  std::array<std::uint8_t, protocol::kSensorPacketSize> bytes{};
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
  bool have_peer = false;
  sockaddr_in peer{};
  std::int64_t last_command_ns = 0;
  bool last_enable = false;
  static constexpr std::int64_t kReleaseAfterNs = 50'000'000;  // 50 ms
  protocol::SequenceFilter command_filter;
  std::uint32_t sequence = 0;
  mutable std::mutex stats_mutex;  // Only between the serving thread and stats() readers.
  EmulatorStats stats;
  EmulatorStats local;  // Updated lock-free by the serving thread, published once per tick.

  explicit Impl(const EmulatorOptions& o) : options(o), rig(o.rig), rng(o.faults.seed) {
    socket.bind(o.listen_host, o.listen_port);
  }

  void schedule(const std::uint8_t* bytes, std::int64_t at_ns) {
    if (pending_count == kPendingCapacity) return;  // Cannot happen for delays < 256 periods.
    Pending& p = pending[pending_count++];
    p.send_at_ns = at_ns;
    std::copy(bytes, bytes + protocol::kSensorPacketSize, p.bytes.begin());
  }

  void flush_due(std::int64_t now_ns) {
    int kept = 0;
    for (int i = 0; i < pending_count; ++i) {
      if (pending[i].send_at_ns <= now_ns) {
        if (have_peer && socket.send_to(pending[i].bytes, peer)) ++local.sensor_sent;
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

  void handle_datagram(std::span<const std::uint8_t> data, long size, const sockaddr_in& from,
                       std::int64_t now_mono) {
    ++local.commands.received;
    protocol::CommandPacket c;
    const protocol::DecodeError e = static_cast<std::size_t>(size) > data.size()
                                        ? protocol::DecodeError::kLong
                                        : protocol::decode(data.first(size), c);
    if (e != protocol::DecodeError::kNone) {
      protocol::count_decode_error(e, local.commands);
      return;
    }
    if (have_peer && !detail::same_peer(from, peer)) {
      // A session whose last command disabled the drive and that has been silent since is not
      // controlling anything: a new host may take over at once instead of waiting out the peer
      // timeout (a host that closes ends with such a command).
      const bool released = !last_enable && now_mono - last_command_ns > kReleaseAfterNs;
      if (!released) {
        ++local.commands.foreign_peer;
        return;
      }
      have_peer = false;
    }
    if (!have_peer) {
      // A new session: sequences restart, the first command must not be stale state.
      have_peer = true;
      peer = from;
      sequence = 0;
      command_filter.reset();
      pending_count = 0;
      ++local.peers;
    }
    if (!command_filter.accept(c.sequence, local.commands)) return;
    last_command_ns = now_mono;
    last_enable = c.enable;
    if (sequence > 0 && c.sensor_sequence + 1 < sequence - 1) ++local.late_commands;
    rig.command(Command{c.mode, c.value, c.enable}, c.sequence);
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
    std::array<std::uint8_t, protocol::kSensorPacketSize> out{};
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
      if (have_peer && now - last_command_ns > static_cast<std::int64_t>(options.peer_timeout_s * 1e9)) {
        have_peer = false;  // Torque is already off: the watchdog is much shorter.
        pending_count = 0;
      }
      if (have_peer) {
        RawSample s = rig.sample(sequence);
        protocol::SensorPacket p;
        p.sequence = sequence++;
        p.target_time_ns = static_cast<std::uint64_t>(rig.time_s() * 1e9 + 0.5);
        p.encoder_counts = s.encoder_counts;
        p.gauges = s.gauges;
        p.status = s.status;
        p.command_sequence = rig.last_command_sequence();
        p.applied_torque_n_m = s.applied_torque_n_m;
        p.tip_truth_m = s.tip_truth_m;
        protocol::encode(p, out);
        if (f.loss_probability > 0.0 && uniform(rng) < f.loss_probability) {
          ++local.sensor_lost_injected;
        } else {
          const int copies =
              (f.duplicate_probability > 0.0 && uniform(rng) < f.duplicate_probability) ? 2 : 1;
          if (copies == 2) ++local.sensor_duplicated_injected;
          for (int k = 0; k < copies; ++k) {
            double delay = f.delay_s;
            if (f.jitter_s > 0.0) delay += f.jitter_s * uniform(rng);
            schedule(out.data(), deadline + static_cast<std::int64_t>(delay * 1e9));
          }
        }
      }
      local.max_tick_us =
          std::max(local.max_tick_us, (detail::monotonic_ns() - tick_start) * 1e-3);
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
        const long n = socket.receive(buf, from, rx_ns, until - mono);
        if (n > 0) handle_datagram(buf, n, from, detail::monotonic_ns());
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
void Emulator::run(const std::atomic<bool>& stop) { impl_->run(stop); }
EmulatorStats Emulator::stats() const {
  std::lock_guard<std::mutex> lock(impl_->stats_mutex);
  return impl_->stats;
}

}  // namespace flexid::rig
