// Against the emulator on loopback (127.0.0.1 only), served from a thread of this process.
#include "flexid/rig/emulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>
#include <vector>

#include "../../rig/src/udp_socket.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/rig/sim_backend.hpp"
#include "flexid/rig/udp_backend.hpp"
#include "rig_test_support.hpp"

namespace flexid::rig::test {
// Loopback runs need a real-time loop thread when permitted (restored after each run).
inline LoopOptions udp_options(const std::string& log, double duration_s) {
  LoopOptions o = quick_options(log, duration_s);
  o.realtime = true;
  o.realtime_request.lock_memory = false;
  return o;
}
}  // namespace flexid::rig::test

namespace flexid::rig {
namespace {

namespace col = datasets::columns;

using test::EmulatorThread;

using test::secure_emulator;
using test::udp_to;

// The accounting holds on every run; the match with the in-process sim needs a run in which
// the guest did not stall the loop thread (a skipped sample holds a command one period longer:
// measured worst 1.4 mm against a 1 mm bound once under a parallel ctest). So, as for the
// stall test below, up to three runs, one of which must match.
TEST(Emulator, OpenLoopRunOverUdpLogsEverySampleAndMatchesTheInProcessSim) {
  const auto dir = test::scratch_dir("emu-run");
  const std::string input = "multisine:amplitude=0.02,f0=0.5,f1=20,count=8";
  SimBackendOptions so;
  so.realtime = false;
  SimBackend sim(so);
  auto c2 = make_excitation_controller(input, 1e-3);
  LoopOptions o2 = test::quick_options(dir + "/sim.csv", 2.0);
  ASSERT_TRUE(run_loop(sim, *c2, o2).clean);
  const datasets::Dataset s = datasets::read_log(o2.log_path);
  const Eigen::VectorXd tip_s = s.column(col::kTip);
  const double peak = tip_s.cwiseAbs().maxCoeff();
  ASSERT_GT(peak, 1e-4);
  std::string misses;
  for (int attempt = 0; attempt < 3; ++attempt) {
    EmulatorThread emu(secure_emulator());
    UdpBackend udp(udp_to(emu.port()));
    auto c1 = make_excitation_controller(input, 1e-3);
    LoopOptions o = test::udp_options(dir + "/udp.csv", 2.0);
    // The watchdog has its own test; a loaded shared machine can delay loopback packets by ms.
    o.limits.sensor_timeout_periods = 20;
    const RunReport r = run_loop(udp, *c1, o);
    if (!r.clean) {
      // Under a parallel ctest beside a full build (load ~4 on 2 cores) the loopback once went
      // 20 ms without a sensor packet: a scheduling miss, retried like the accuracy misses.
      misses += r.stop_reason + " (emulator overruns " + std::to_string(emu.stats().overruns) +
                ", max step " + std::to_string(emu.stats().max_tick_us) + " us); ";
      continue;
    }
    // A lost sensor packet leaves a gap of one period in time_s: read with a tolerance for it.
    datasets::LogReadOptions gaps_ok;
    gaps_ok.jitter_tolerance = 100.0;
    const datasets::Dataset d = datasets::read_log(o.log_path, gaps_ok);
    EXPECT_EQ(d.samples(), r.rows_logged);
    // Every sensor sequence accounted for: logged rows + lost + superseded span first..last.
    const auto& sc = r.counters.sensor;
    const Eigen::VectorXd seq = d.column("ctrl_sequence_counts");
    const double span = seq(seq.size() - 1) - seq(0) + 1;
    std::uint64_t gaps = 0;
    for (int k = 1; k < seq.size(); ++k)
      gaps += static_cast<std::uint64_t>(seq(k) - seq(k - 1) - 1);
    EXPECT_EQ(static_cast<double>(d.samples() + gaps), span);
    EXPECT_LE(gaps, sc.lost + sc.superseded);
    const Eigen::VectorXd tip_u = d.column(col::kTip);
    const Eigen::VectorXd t_u = d.column(col::kTime);
    const int n = std::min<int>(tip_u.size(), tip_s.size());
    double worst = 0.0;
    for (int k = 0; k < n; ++k) {
      const int j = static_cast<int>(std::lround(t_u(k) / 1e-3));
      if (j < tip_s.size()) worst = std::max(worst, std::abs(tip_u(k) - tip_s(j)));
    }
    // Loopback loses nothing; a gap is a packet superseded while the loop thread was not
    // scheduled (measured 0-24 in 2 s on this shared machine under a parallel build).
    if (gaps < static_cast<std::uint64_t>(0.03 * span) && worst < 0.05 * peak) return;
    misses += "gaps " + std::to_string(gaps) + " of " + std::to_string(span) + ", worst " +
              std::to_string(worst) + " m; ";
  }
  ADD_FAILURE() << "no run in three ran clean and matched the in-process sim within 5 % of the "
                   "peak tip "
                << peak << " m with < 3 % samples skipped: " << misses;
}

TEST(Emulator, TurnsTorqueOffWhenCommandsStop) {
  // Protocol v1 (the watchdog is the same in both; v1 lets a raw socket drive it).
  EmulatorOptions eo;
  eo.insecure = true;
  eo.rig.watchdog_s = 0.02;
  EmulatorThread emu(eo);
  detail::UdpSocket sock;
  sock.bind("127.0.0.1", 0);
  const sockaddr_in peer = detail::resolve_ipv4("127.0.0.1", emu.port());
  std::array<std::uint8_t, 64> buf{};
  protocol::CommandPacket c{0, 0, CommandMode::kTorque, true, 0.0};
  const auto n = protocol::encode(c, buf);
  ASSERT_TRUE(sock.send_to({buf.data(), n}, peer));
  // Then silence: sensor packets must report the watchdog trip within 20 ms + a period.
  protocol::SensorPacket s;
  bool armed_seen = false, tripped = false;
  double trip_time = 0.0;
  for (int i = 0; i < 200 && !tripped; ++i) {
    sockaddr_in from{};
    std::int64_t rx = 0;
    std::array<std::uint8_t, 256> in{};
    std::size_t m = 0;
    ASSERT_EQ(sock.receive(in, m, from, rx, 50000000), detail::UdpSocket::Rx::kDatagram);
    ASSERT_EQ(protocol::decode({in.data(), m}, s), protocol::DecodeError::kNone);
    armed_seen |= (s.status & protocol::kStatusTorqueOn) != 0;
    if (s.status & protocol::kStatusWatchdogTripped) {
      tripped = true;
      trip_time = s.target_time_ns * 1e-9;
      EXPECT_EQ(s.status & protocol::kStatusTorqueOn, 0u);
    }
  }
  EXPECT_TRUE(armed_seen);
  ASSERT_TRUE(tripped);
  EXPECT_LE(trip_time, 0.02 + 0.003);
  EXPECT_GE(emu.stats().watchdog_trips, 1u);
}

// Back-to-back runs: a host that closed (its last command disabled the drive) releases the
// session after 50 ms of silence, without waiting out the 1 s peer timeout; a host that is
// commanding the drive keeps it, and the newcomer's datagrams are counted as foreign.
TEST(Emulator, ANewHostTakesOverAClosedSessionButNotAnActiveOne) {
  EmulatorThread emu(secure_emulator());
  SensorSample s;
  {
    UdpBackend first(udp_to(emu.port()));
    first.open();
    ASSERT_EQ(first.read(s, 0.1), ReadStatus::kOk);
    first.close();
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(80));
  UdpBackend second(udp_to(emu.port()));
  const auto t0 = std::chrono::steady_clock::now();
  second.open();
  const double connect_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(connect_s, 0.5) << "waited for the peer timeout";

  second.calibrate(5);
  second.arm();
  UdpBackendOptions third_options = udp_to(emu.port());
  third_options.connect_timeout_s = 0.3;
  UdpBackend third(third_options);
  std::atomic<bool> done{false};
  std::thread intruder([&] {
    EXPECT_THROW(third.open(), std::runtime_error);
    done = true;
  });
  while (!done) {  // The session's host commands the drive every period meanwhile.
    if (second.read(s, 0.05) == ReadStatus::kOk) {
      second.write(Command{CommandMode::kTorque, 0.0, true});
    }
  }
  intruder.join();
  // The newcomer authenticates its hello but the established session is not handed over.
  EXPECT_GT(emu.stats().sessions_refused, 0u);
}

// Torque off no later than 2 periods after the last sample (+ 0.5 period of scheduling
// slack). The loop arms its read timeout for exactly that instant; whether the thread wakes
// then is the platform's doing, and this guest sometimes wakes it milliseconds late
// (docs/benchmarks.md, platform baseline; measured once 4.3 periods under a parallel ctest).
// So the stall is repeated up to three times: every run must trip for the right reason, and
// one run on time proves the deadline logic.
TEST(Emulator, RigStopsWithinTwoPeriodsWhenTheDeviceStalls) {
  const auto dir = test::scratch_dir("emu-stall");
  std::vector<double> latencies;
  for (int attempt = 0; attempt < 3; ++attempt) {
    EmulatorOptions eo = secure_emulator();
    eo.faults.stall_at_s = 0.6;  // Device time: after calibration (0.02 s) and some run.
    eo.faults.stall_duration_s = 0.3;
    EmulatorThread emu(eo);
    UdpBackend udp(udp_to(emu.port()));
    auto c = make_excitation_controller("sine:amplitude=0.02,frequency=2", 1e-3);
    LoopOptions o = test::udp_options(dir + "/stall.csv", 5.0);
    const RunReport r = run_loop(udp, *c, o);
    EXPECT_FALSE(r.clean);
    EXPECT_EQ(r.trip, Trip::kSensorTimeout);
    EXPECT_NE(r.stop_reason.find("no fresh sensor data within 2 periods"), std::string::npos)
        << r.stop_reason;
    latencies.push_back(r.stop_latency_periods);
    if (r.stop_latency_periods <= 2.5) break;
  }
  EXPECT_LE(*std::min_element(latencies.begin(), latencies.end()), 2.5)
      << "torque off " << ::testing::PrintToString(latencies) << " periods after the last sample";
}

// Isolated losses must not stop a run with a 5-period watchdog. A fresh-clone ctest once
// tripped it anyway: the guest stalled the thread (docs/benchmarks.md, platform baseline), not
// five packets in a row lost (5 % loss: 3e-7). So, as for the stall test, up to three runs, and
// one must finish cleanly with the losses and duplicates counted.
TEST(Emulator, InjectedLossAndDuplicatesAreDroppedAndCounted) {
  const auto dir = test::scratch_dir("emu-loss");
  std::string reasons;
  for (int attempt = 0; attempt < 3; ++attempt) {
    EmulatorOptions eo = secure_emulator();
    eo.faults.loss_probability = 0.05;
    eo.faults.duplicate_probability = 0.05;
    EmulatorThread emu(eo);
    UdpBackend udp(udp_to(emu.port()));
    auto c = make_excitation_controller("zero", 1e-3);
    LoopOptions o = test::udp_options(dir + "/loss.csv", 1.0);
    o.limits.sensor_timeout_periods = 5;
    const RunReport r = run_loop(udp, *c, o);
    if (!r.clean) {
      reasons += r.stop_reason + "; ";
      continue;
    }
    EXPECT_GT(r.counters.sensor.duplicates, 0u);
    EXPECT_GT(r.counters.sensor.lost, 0u);
    EXPECT_GT(emu.stats().sensor_lost_injected, 0u);
    return;
  }
  ADD_FAILURE() << "no clean run in three: " << reasons;
}

}  // namespace
}  // namespace flexid::rig
