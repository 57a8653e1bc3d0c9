// The rig link as a security boundary (issue 14): forged, replayed, empty and foreign datagrams
// injected on loopback while a real host runs against the emulator. A forged packet must never
// move the arm or reach the controller; the run completes and its log and events file are
// complete. Spoofing another socket's source address needs a raw socket (root): those cases are
// skipped with a message elsewhere.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/ip.h>
#include <netinet/udp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "../../rig/src/udp_socket.hpp"
#include "flexid/datasets/event_log.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/rig/emulator.hpp"
#include "flexid/rig/sim_backend.hpp"
#include "flexid/rig/udp_backend.hpp"
#include "rig_test_support.hpp"

namespace flexid::rig {
namespace {

namespace col = datasets::columns;
using test::secure_emulator;
using test::udp_to;

using test::EmulatorThread;

int free_port() {
  detail::UdpSocket s;
  s.bind("127.0.0.1", 0);
  return s.local_port();
}

// Sends a UDP datagram with any source address and port (IP_HDRINCL raw socket).
class Spoofer {
 public:
  Spoofer() : fd_(::socket(AF_INET, SOCK_RAW, IPPROTO_RAW)) {}
  ~Spoofer() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool available() const { return fd_ >= 0; }
  void send(int src_port, int dst_port, std::span<const std::uint8_t> payload) {
    std::array<std::uint8_t, 1500> pkt{};
    auto* ip = reinterpret_cast<iphdr*>(pkt.data());
    auto* udp = reinterpret_cast<udphdr*>(pkt.data() + sizeof(iphdr));
    const std::size_t len = sizeof(iphdr) + sizeof(udphdr) + payload.size();
    ip->version = 4;
    ip->ihl = 5;
    ip->ttl = 64;
    ip->protocol = IPPROTO_UDP;
    ip->tot_len = htons(static_cast<std::uint16_t>(len));
    ip->saddr = htonl(INADDR_LOOPBACK);
    ip->daddr = htonl(INADDR_LOOPBACK);
    udp->source = htons(static_cast<std::uint16_t>(src_port));
    udp->dest = htons(static_cast<std::uint16_t>(dst_port));
    udp->len = htons(static_cast<std::uint16_t>(sizeof(udphdr) + payload.size()));
    udp->check = 0;  // Optional in IPv4.
    std::copy(payload.begin(), payload.end(), pkt.begin() + sizeof(iphdr) + sizeof(udphdr));
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::sendto(fd_, pkt.data(), len, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  }

 private:
  int fd_;
};

// Forged traffic for `seconds` at about 1 kHz from a thread; `make` fills one datagram.
class Attack {
 public:
  template <typename F>
  Attack(double seconds, F make) {
    thread_ = std::thread([=, this]() mutable {
      const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
      std::uint64_t k = 0;
      while (std::chrono::steady_clock::now() < end && !stop_) {
        make(k++);
        std::this_thread::sleep_for(std::chrono::microseconds(1000));
      }
      sent_ = k;
    });
  }
  ~Attack() {
    stop_ = true;
    join();
  }
  /// Waits for the attack to end; returns the datagrams sent. Idempotent.
  std::uint64_t join() {
    if (thread_.joinable()) thread_.join();
    return sent_;
  }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> sent_{0};
  std::thread thread_;
};

std::vector<std::string> event_kinds(const std::string& log) {
  std::ifstream f(datasets::events_path(log));
  std::vector<std::string> kinds;
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line, "host_time_unix_s,kind,bytes,peer,sequence,value");
  while (std::getline(f, line)) {
    const auto a = line.find(','), b = line.find(',', a + 1);
    kinds.push_back(line.substr(a + 1, b - a - 1));
  }
  return kinds;
}
std::size_t count(const std::vector<std::string>& v, const std::string& s) {
  return static_cast<std::size_t>(std::count(v.begin(), v.end(), s));
}

struct RunResult {
  RunReport report;
  datasets::Dataset log;
  std::vector<std::string> events;
};

// A 1 s run of the zero controller: the arm must stay at rest (tip and joint ~0), so any
// forged torque or sample shows.
RunResult run_zero(UdpBackend& udp, const std::string& log, double duration_s = 1.0) {
  auto c = make_excitation_controller("zero", 1e-3);
  LoopOptions o = test::quick_options(log, duration_s);
  o.realtime = true;
  o.realtime_request.lock_memory = false;
  o.limits.sensor_timeout_periods = 200;  // A shared machine delays loopback packets.
  RunResult r;
  r.report = run_loop(udp, *c, o);
  datasets::LogReadOptions gaps_ok;
  gaps_ok.jitter_tolerance = 1000.0;
  r.log = datasets::read_log(log, gaps_ok);
  r.events = event_kinds(log);
  return r;
}

double max_abs(const Eigen::VectorXd& v) { return v.cwiseAbs().maxCoeff(); }

// Issue 14: spoofed commands with the host's source address, sequence +100000, enable = 1,
// +2 N m at 1 kHz drove the arm 62 mm. Now every one is dropped and the host's run is
// undisturbed.
TEST(LinkSecurity, ForgedCommandsFromTheHostsOwnAddressNeverMoveTheArm) {
  Spoofer spoof;
  if (!spoof.available()) GTEST_SKIP() << "needs a raw socket (root) to spoof the host's address";
  const auto dir = test::scratch_dir("forged-commands");
  EmulatorThread emu(secure_emulator());
  UdpBackendOptions u = udp_to(emu.port());
  u.local_port = free_port();
  UdpBackend udp(u);
  const int emu_port = emu.port(), host_port = u.local_port;
  std::mt19937_64 rng(3);
  Attack attack(0.6, [&, rng](std::uint64_t k) mutable {
    std::array<std::uint8_t, protocol::kMaxPacketSize> b{};
    protocol::CommandPacket c{100000 + k, 100000 + k, CommandMode::kTorque, true, 2.0};
    // v1 with a valid CRC, v2 with a random tag, v2 under a wrong key: one of each per ms.
    spoof.send(host_port, emu_port, {b.data(), protocol::encode(c, b)});
    std::size_t n = protocol::encode(c, protocol::MacKey(test::test_key()), b);
    for (std::size_t i = n - protocol::kTagSize; i < n; ++i)
      b[i] = static_cast<std::uint8_t>(rng());
    spoof.send(host_port, emu_port, {b.data(), n});
    protocol::Key wrong = test::test_key();
    wrong[0] ^= 1;
    n = protocol::encode(c, protocol::MacKey(wrong), b);
    spoof.send(host_port, emu_port, {b.data(), n});
  });
  const RunResult r = run_zero(udp, dir + "/run.csv");
  const std::uint64_t sent = attack.join();
  ASSERT_TRUE(r.report.clean) << r.report.stop_reason;
  ASSERT_GT(sent, 50u);
  const EmulatorStats es = emu.stats();
  EXPECT_GE(es.commands.wrong_version, sent / 2);
  EXPECT_GE(es.commands.unauthenticated, sent);
  EXPECT_LT(max_abs(r.log.column(col::kTip)), 1e-4) << "a forged command moved the arm";
  EXPECT_EQ(r.log.samples(), r.report.rows_logged);
  EXPECT_EQ(static_cast<std::uint64_t>(r.report.rows_logged), r.report.timing.ticks);
}

// Issue 14: spoofed sensor packets (source = the emulator, sequence +100000, joint +1000
// counts) made the controller command -2 N m and stopped the log. Now they never reach it.
TEST(LinkSecurity, ForgedSensorPacketsFromTheTargetsAddressNeverReachTheController) {
  Spoofer spoof;
  if (!spoof.available()) GTEST_SKIP() << "needs a raw socket (root) to spoof the target's address";
  const auto dir = test::scratch_dir("forged-sensors");
  EmulatorThread emu(secure_emulator());
  UdpBackendOptions u = udp_to(emu.port());
  u.local_port = free_port();
  UdpBackend udp(u);
  const int emu_port = emu.port(), host_port = u.local_port;
  Attack attack(0.6, [&](std::uint64_t k) {
    std::array<std::uint8_t, protocol::kMaxPacketSize> b{};
    protocol::SensorPacket s;
    s.sequence = 100000 + k;
    s.target_time_ns = 1'000'000'000'000ull;
    s.encoder_counts = 1000;
    s.command_sequence = 0;
    spoof.send(emu_port, host_port, {b.data(), protocol::encode(s, b)});
    const std::size_t n = protocol::encode(s, protocol::MacKey(test::test_key()), b);
    spoof.send(emu_port, host_port, {b.data(), n});
  });
  const RunResult r = run_zero(udp, dir + "/run.csv");
  const std::uint64_t sent = attack.join();
  ASSERT_TRUE(r.report.clean) << r.report.stop_reason;
  const auto& sc = r.report.counters.sensor;
  EXPECT_GE(sc.wrong_version + sc.unauthenticated, sent);
  EXPECT_GE(count(r.events, "unauthenticated") + count(r.events, "wrong_version"), sent);
  EXPECT_LT(max_abs(r.log.column(col::kJointAngle)), 1e-3) << "a forged joint angle was used";
  EXPECT_LT(max_abs(r.log.column(col::kTorque)), 1e-9) << "the controller acted on forged data";
  // The whole run is logged: no time anomaly, one row per tick.
  EXPECT_EQ(static_cast<std::uint64_t>(r.report.rows_logged), r.report.timing.ticks);
  EXPECT_GT(r.report.rows_logged, 900);
}

// Issue 14: one zero-length datagram read as "nothing queued" aborted every UDP run.
TEST(LinkSecurity, ZeroLengthAndOversizedDatagramsChangeNothingAndAreCounted) {
  const auto dir = test::scratch_dir("empty-datagrams");
  EmulatorThread emu(secure_emulator());
  UdpBackendOptions u = udp_to(emu.port());
  u.local_port = free_port();
  UdpBackend udp(u);
  detail::UdpSocket attacker;
  attacker.bind("127.0.0.1", 0);
  const sockaddr_in host = detail::resolve_ipv4("127.0.0.1", u.local_port);
  const sockaddr_in target = detail::resolve_ipv4("127.0.0.1", emu.port());
  Attack attack(0.6, [&](std::uint64_t) {
    const std::array<std::uint8_t, 4000> big{};
    attacker.send_to({big.data(), 0}, host);
    attacker.send_to({big.data(), 0}, target);
    attacker.send_to(big, host);
    attacker.send_to(big, target);
  });
  const RunResult r = run_zero(udp, dir + "/run.csv");
  const std::uint64_t sent = attack.join();
  ASSERT_TRUE(r.report.clean) << r.report.stop_reason;
  EXPECT_GT(r.report.timing.ticks, 900u);
  // From another address they are foreign before anything else; the target counts them too.
  EXPECT_GE(r.report.counters.sensor.foreign_peer, sent);
  EXPECT_GE(count(r.events, "foreign_peer"), sent);
  EXPECT_GE(emu.stats().commands.received, 2 * sent);
}

TEST(LinkSecurity, ZeroLengthDatagramsFromTheTargetsOwnAddressAreShortPacketsNotTimeouts) {
  Spoofer spoof;
  if (!spoof.available()) GTEST_SKIP() << "needs a raw socket (root) to spoof the target's address";
  const auto dir = test::scratch_dir("empty-spoofed");
  EmulatorThread emu(secure_emulator());
  UdpBackendOptions u = udp_to(emu.port());
  u.local_port = free_port();
  UdpBackend udp(u);
  const int emu_port = emu.port(), host_port = u.local_port;
  Attack attack(0.6, [&](std::uint64_t) { spoof.send(emu_port, host_port, {}); });
  const RunResult r = run_zero(udp, dir + "/run.csv");
  const std::uint64_t sent = attack.join();
  ASSERT_TRUE(r.report.clean) << r.report.stop_reason;
  // The datagrams sent before the host bound its port, or after it closed, never arrive.
  EXPECT_GE(r.report.counters.sensor.short_packets, sent - sent / 10);
  EXPECT_GE(count(r.events, "short"), r.report.counters.sensor.short_packets);
}

// Issue 14: a local process sending enable = 0 before the host started locked it out, and a
// process waiting on the port got the session after a run. Without the key, neither works.
TEST(LinkSecurity, ASquatterWithoutTheKeyCannotTakeOrBlockTheSession) {
  const auto dir = test::scratch_dir("squat");
  EmulatorThread emu(secure_emulator());
  detail::UdpSocket squatter;
  squatter.bind("127.0.0.1", 0);
  const sockaddr_in target = detail::resolve_ipv4("127.0.0.1", emu.port());
  Attack attack(3.0, [&](std::uint64_t k) {
    std::array<std::uint8_t, protocol::kMaxPacketSize> b{};
    protocol::CommandPacket off{k, 0, CommandMode::kTorque, false, 0.0};
    squatter.send_to({b.data(), protocol::encode(off, b)}, target);
    protocol::Key wrong = test::test_key();
    wrong[5] ^= 0x20;
    squatter.send_to({b.data(), protocol::encode(protocol::Hello{protocol::random_nonce()},
                                                 protocol::MacKey(wrong), b)},
                     target);
    protocol::CommandPacket on{k, 0, CommandMode::kTorque, true, 0.5};
    squatter.send_to({b.data(), protocol::encode(on, protocol::MacKey(wrong), b)}, target);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // The squatter is first.
  {
    UdpBackend udp(udp_to(emu.port()));
    const RunResult r = run_zero(udp, dir + "/run.csv", 0.5);
    ASSERT_TRUE(r.report.clean) << r.report.stop_reason;
  }
  // After the host has gone, the squatter keeps sending: it never gets a session, so the
  // emulator streams nothing to it and applies nothing.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::array<std::uint8_t, 256> in{};
  std::size_t n = 0;
  sockaddr_in from{};
  std::int64_t rx = 0;
  EXPECT_EQ(squatter.receive(in, n, from, rx, 200'000'000), detail::UdpSocket::Rx::kTimeout)
      << "the target answered a host without the key";
  attack.join();
  const EmulatorStats es = emu.stats();
  EXPECT_EQ(es.peers, 1u) << "only the keyed host had a session";
  EXPECT_GT(es.commands.wrong_version, 0u);
  EXPECT_GT(es.commands.unauthenticated, 0u);
}

// A replayed hello (recorded from a real host) opens only a pending session, which the next
// authenticated hello replaces: it cannot keep the real host out.
TEST(LinkSecurity, AReplayedHelloCannotKeepTheRealHostOut) {
  const auto dir = test::scratch_dir("replayed-hello");
  EmulatorThread emu(secure_emulator());
  detail::UdpSocket replayer;
  replayer.bind("127.0.0.1", 0);
  const sockaddr_in target = detail::resolve_ipv4("127.0.0.1", emu.port());
  std::array<std::uint8_t, protocol::kHelloSize> hello{};
  protocol::encode(protocol::Hello{protocol::random_nonce()}, protocol::MacKey(test::test_key()),
                   hello);
  Attack attack(1.5, [&](std::uint64_t) { replayer.send_to(hello, target); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  UdpBackend udp(udp_to(emu.port()));
  const RunResult r = run_zero(udp, dir + "/run.csv", 0.5);
  ASSERT_TRUE(r.report.clean) << r.report.stop_reason;
  attack.join();
  EXPECT_EQ(emu.stats().peers, 1u);
}

// A minimal v2 target in a thread: it answers the handshake with the test key, then streams
// sensor packets whose command echo claims a command the host never sent.
TEST(LinkSecurity, ATargetReportingACommandThisHostNeverSentStopsTheRun) {
  const auto dir = test::scratch_dir("echo");
  detail::UdpSocket target;
  target.bind("127.0.0.1", 0);
  std::atomic<bool> stop{false};
  std::thread t([&] {
    const protocol::MacKey key(test::test_key());
    protocol::SessionKeys s;
    sockaddr_in host{};
    bool session = false;
    std::uint64_t seq = 0;
    std::array<std::uint8_t, 2048> in{};
    std::array<std::uint8_t, protocol::kMaxPacketSize> out{};
    while (!stop) {
      std::size_t n = 0;
      sockaddr_in from{};
      std::int64_t rx = 0;
      if (target.receive(in, n, from, rx, 1'000'000) == detail::UdpSocket::Rx::kDatagram) {
        protocol::Hello h;
        if (protocol::decode({in.data(), n}, key, h) == protocol::DecodeError::kNone) {
          const protocol::Nonce tn = protocol::random_nonce();
          s = protocol::derive_session_keys(key, h.host_nonce, tn);
          target.send_to(
              {out.data(), protocol::encode(protocol::Welcome{h.host_nonce, tn}, key, out)}, from);
          host = from;
          session = true;
        }
      }
      if (session) {
        protocol::SensorPacket p;
        p.sequence = seq;
        p.target_time_ns = (seq + 1) * 1'000'000;
        p.command_sequence = seq < 300 ? protocol::kNoCommand : 1'000'000;  // never sent
        ++seq;
        target.send_to({out.data(), protocol::encode(p, s.target_to_host, out)}, host);
      }
    }
  });
  UdpBackend udp(udp_to(target.local_port()));
  auto c = make_excitation_controller("zero", 1e-3);
  LoopOptions o = test::quick_options(dir + "/run.csv", 5.0);
  o.limits.sensor_timeout_periods = 200;
  const RunReport r = run_loop(udp, *c, o);
  stop = true;
  t.join();
  EXPECT_FALSE(r.clean);
  EXPECT_EQ(r.trip, Trip::kBackendFault);
  EXPECT_NE(r.stop_reason.find("target reports applying command 1000000"), std::string::npos)
      << r.stop_reason;
  EXPECT_EQ(count(event_kinds(o.log_path), "command_echo"), 1u);
}

// A host without the key, or with another, is told why the handshake failed.
TEST(LinkSecurity, AHostWithTheWrongKeyIsToldTheKeysDiffer) {
  EmulatorThread emu(secure_emulator());
  UdpBackendOptions u = udp_to(emu.port());
  protocol::Key wrong = test::test_key();
  wrong[9] ^= 4;
  u.key = wrong;
  u.connect_timeout_s = 0.3;
  UdpBackend udp(u);
  try {
    udp.open();
    FAIL() << "opened with the wrong key";
  } catch (const std::runtime_error& e) {
    // The target does not answer a hello it cannot authenticate: the host sees silence.
    EXPECT_NE(std::string(e.what()).find("no authenticated welcome"), std::string::npos)
        << e.what();
  }
  EXPECT_GT(emu.stats().commands.unauthenticated, 0u);
  UdpBackendOptions none = udp_to(emu.port());
  none.key.reset();
  EXPECT_THROW(UdpBackend{none}, std::invalid_argument);
}

// Options that once were silently wrong (issue 14): each is refused, naming the fix.
TEST(LinkSecurity, UnsafeEmulatorOptionsAreRefusedNamingTheFlag) {
  auto message = [](EmulatorOptions o) -> std::string {
    try {
      Emulator e(o);
    } catch (const std::exception& ex) {
      return ex.what();
    }
    return "(accepted)";
  };
  EmulatorOptions o = secure_emulator();
  o.listen_host = "0.0.0.0";
  EXPECT_NE(message(o).find("--listen-public"), std::string::npos);
  o = secure_emulator();
  o.rig.watchdog_s = 0.0;
  EXPECT_NE(message(o).find("--no-watchdog"), std::string::npos);
  o.rig.watchdog_s = -0.02;
  EXPECT_NE(message(o).find("--no-watchdog"), std::string::npos);
  o = secure_emulator();
  o.faults.loss_probability = 1.5;
  EXPECT_NE(message(o).find("--loss must be in [0, 1]"), std::string::npos);
  o = secure_emulator();
  o.faults.duplicate_probability = std::nan("");
  EXPECT_NE(message(o).find("--duplicate"), std::string::npos);
  o = EmulatorOptions{};
  EXPECT_NE(message(o).find("--key"), std::string::npos);
  o = secure_emulator();
  o.listen_port = 70000;
  EXPECT_NE(message(o).find("0..65535"), std::string::npos);
  EXPECT_THROW(parse_host_port("127.0.0.1:99999", "--listen", true), std::invalid_argument);
  EXPECT_THROW(parse_host_port("127.0.0.1:-5", "--listen", true), std::invalid_argument);
  EXPECT_THROW(parse_host_port("127.0.0.1:+5", "--listen", true), std::invalid_argument);
  EXPECT_EQ(parse_host_port("127.0.0.1:0", "--listen", true).port, 0);
  EXPECT_THROW(parse_host_port("127.0.0.1:0", "udp://", false), std::invalid_argument);
}

// A backend whose device clock jumps back at sample 300: the sample becomes an event, the run
// stops with torque off, and every row before it stays in a readable log.
class BackwardsClockBackend final : public Backend {
 public:
  std::string describe() const override { return "test:backwards-clock"; }
  double period_s() const override { return 1e-3; }
  bool paced() const override { return false; }
  void open() override {}
  void close() override {}

 protected:
  ReadStatus read_raw(RawSample& out, double) override {
    out = RawSample{};
    out.sequence = k_;
    out.device_time_s = (k_ == 300 ? 100 : static_cast<double>(k_)) * 1e-3;
    out.host_receive_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                              std::chrono::system_clock::now().time_since_epoch())
                              .count();
    ++k_;
    return ReadStatus::kOk;
  }
  void write_raw(const Command& c) override {
    if (armed() && !c.enable) ++disables_;
  }

 public:
  int disables_ = 0;

 private:
  std::uint64_t k_ = 0;
};

TEST(RigLoop, ADeviceTimeThatGoesBackIsAnEventAndAFaultNotTheEndOfTheLog) {
  const auto dir = test::scratch_dir("time-anomaly");
  BackwardsClockBackend b;
  auto c = make_excitation_controller("zero", 1e-3);
  LoopOptions o = test::quick_options(dir + "/run.csv", 5.0);
  o.calibration_samples = 10;
  const RunReport r = run_loop(b, *c, o);
  EXPECT_FALSE(r.clean);
  EXPECT_EQ(r.trip, Trip::kSensorAnomaly);
  EXPECT_NE(r.stop_reason.find("not after the previous sample"), std::string::npos)
      << r.stop_reason;
  EXPECT_GE(b.disables_, 1);
  const datasets::Dataset d = datasets::read_log(o.log_path);
  EXPECT_EQ(d.samples(), r.rows_logged);
  EXPECT_GT(r.rows_logged, 180);  // Samples 11 (after calibration and probe) .. 299.
  const auto kinds = event_kinds(o.log_path);
  ASSERT_EQ(count(kinds, "time_anomaly"), 1u);
  std::ifstream f(datasets::events_path(o.log_path));
  std::string header, line;
  std::getline(f, header);
  std::getline(f, line);
  EXPECT_NE(line.find(",time_anomaly,0,,300,"), std::string::npos) << line;
}

// The platform check (rig check, and the first second of a paced run) by closed forms: a host
// whose worst wake-up is 3 ms cannot hold a 2-period timeout at 1 ms; the suggestion holds.
TEST(Platform, VerdictFollowsTheMeasuredLatencyAndTheSuggestedTimeoutHolds) {
  WakeupLatency w;
  w.period_s = 1e-3;
  w.duration_s = 1.0;
  w.samples = 1000;
  w.p50_us = 60;
  w.p99_us = 200;
  w.p999_us = 450;
  w.max_us = 3000;
  const PlatformVerdict v = assess_platform(w, RealtimeStatus{}, 2);
  EXPECT_TRUE(v.holds_period);
  EXPECT_FALSE(v.holds_sensor_timeout);
  EXPECT_NE(v.advice.find("--sensor-timeout " + std::to_string(v.suggested_sensor_timeout_periods)),
            std::string::npos)
      << v.advice;
  EXPECT_TRUE(assess_platform(w, RealtimeStatus{}, v.suggested_sensor_timeout_periods)
                  .holds_sensor_timeout);
  w.p999_us = 600;
  EXPECT_FALSE(assess_platform(w, RealtimeStatus{}, 100).holds_period);
  w.max_us = 100;
  w.p999_us = 90;
  EXPECT_TRUE(assess_platform(w, RealtimeStatus{}, 2).advice.empty());
}

TEST(Platform, APacedRunMeasuresWakeUpLatencyFirstAndLogsIt) {
  const auto dir = test::scratch_dir("platform");
  SimBackendOptions so;
  so.realtime = true;
  SimBackend sim(so);
  auto c = make_excitation_controller("zero", 1e-3);
  LoopOptions o = test::quick_options(dir + "/run.csv", 0.2);
  o.platform_check_s = 0.25;
  const RunReport r = run_loop(sim, *c, o);
  ASSERT_TRUE(r.platform.has_value());
  EXPECT_NEAR(static_cast<double>(r.platform->samples), 250.0, 1.0);
  EXPECT_GE(r.platform->p99_us, r.platform->p50_us);
  EXPECT_GE(r.platform->max_us, r.platform->p999_us);
  const datasets::LoadedLog log = datasets::load_log(o.log_path);
  EXPECT_TRUE(log.metadata.extra.count("rig_platform_wakeup_p999_us"));
  EXPECT_NE(log.metadata.extra.at("rig_platform_verdict").find("wake-up latency"),
            std::string::npos);
}

}  // namespace
}  // namespace flexid::rig
