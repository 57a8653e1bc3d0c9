// End-to-end: `flexid rig-emulator` as a separate process, `flexid rig run/excite` against it on
// loopback, SIGSTOP of the emulator, kill -9 of the rig.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"

namespace flexid::test {
namespace {

int free_udp_port() {
  // The pid keeps parallel test processes apart.
  return 20000 + static_cast<int>(getpid() % 20000);
}

long csv_rows(const std::string& path) {
  std::ifstream f(path);
  long n = -1;
  std::string line;
  while (std::getline(f, line)) ++n;
  return n;
}

void write_pd_controller(const std::string& path) {
  std::ofstream(path)
      << "type: joint-pd\nkp: 2.0\nkv: 0.1\nreference: \"joint-square:amplitude=0.02,period=1\"\n";
}

// The 2-period sensor watchdog is tested below; here it is relaxed to 200 periods because on a
// shared, loaded machine loopback packets can wait several ms in ksoftirqd (SCHED_OTHER) even
// when both processes run SCHED_FIFO, and the emulator process itself can be held off a core by
// the SCHED_FIFO loops of the tests running beside it (20 periods tripped once in CI, at
// t = 0.99 s). For the same reason the target's 20 ms watchdog (its own test:
// Emulator.TurnsTorqueOffWhenCommandsStop) is 200 ms here: under a parallel ctest it once
// tripped. This test is about every sample being logged or counted, not about the watchdog.
TEST(CliRig, RunsAControllerAgainstTheEmulatorProcessAndLogsEverySample) {
  TempDir dir;
  const int port = free_udp_port();
  const std::string key = make_rig_key(dir.file("rig.key"));
  const pid_t emu =
      spawn_flexid({"rig-emulator", "--preset", "ist-rig", "--listen",
                    "127.0.0.1:" + std::to_string(port), "--key", key, "--watchdog-ms", "200"},
                   dir.file("emu.txt"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  write_pd_controller(dir.file("pd.yaml"));
  const CommandResult r = run_flexid(
      "rig run --backend udp://127.0.0.1:" + std::to_string(port) + " --key " + key +
      " --controller " + dir.file("pd.yaml") +
      " --duration 2 --sensor-timeout 200 --platform-check 0.2 --out " + dir.file("run.csv"));
  kill(emu, SIGTERM);
  waitpid(emu, nullptr, 0);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  datasets::LogReadOptions gaps_ok;  // A lost packet is a one-period gap in time_s.
  gaps_ok.jitter_tolerance = 100.0;
  const datasets::LoadedLog log = datasets::load_log(dir.file("run.csv"), gaps_ok);
  // Every tick the controller acted on is a row, and every sequence number the target sent in
  // the run is either a row or counted (lost: never arrived; superseded: a newer one was already
  // queued). Loopback loses packets when this guest stalls (50 of 2000 once under a parallel
  // ctest), so the test checks the accounting and the coverage of the 2 s, not zero loss.
  const auto count = [&](const char* key) { return std::stol(log.metadata.extra.at(key)); };
  EXPECT_EQ(log.data.samples(), count("rig_timing_ticks"));
  EXPECT_EQ(count("rig_ring_overflows"), 0);
  const long span = count("rig_sensor_last_sequence") - count("rig_sensor_first_sequence") + 1;
  // (The counters also cover the handshake's first packets, hence >=.)
  EXPECT_GE(log.data.samples() + count("rig_sensor_lost") + count("rig_sensor_superseded"), span);
  EXPECT_GE(span, 1990);
  EXPECT_GE(log.data.samples(), 0.9 * span);
  EXPECT_EQ(log.metadata.extra.at("rig_status"), "completed");
  EXPECT_EQ(log.metadata.extra.at("rig_backend"), "udp://127.0.0.1:" + std::to_string(port));
  EXPECT_EQ(log.metadata.extra.at("rig_controller_sha256").size(), 64u);
  EXPECT_TRUE(log.metadata.extra.count("rig_timing_latency_p999_us"));
  EXPECT_EQ(log.metadata.extra.at("rig_link_protocol"), "v2 hmac-sha256-128");
  EXPECT_EQ(log.metadata.extra.at("rig_link_key_id").size(), 16u);
  EXPECT_TRUE(log.metadata.extra.count("rig_platform_wakeup_p999_us"));
  const std::string emu_out = slurp(dir.file("emu.txt"));
  EXPECT_NE(emu_out.find("serving"), std::string::npos);
  // Both ends name the same key id, so a user can compare them without revealing the key.
  EXPECT_NE(emu_out.find("key id " + log.metadata.extra.at("rig_link_key_id")), std::string::npos)
      << emu_out;
}

TEST(CliRig, StoppingTheEmulatorWithSigstopStopsTheRigWithinTwoPeriods) {
  TempDir dir;
  const int port = free_udp_port() + 1;
  const std::string key = make_rig_key(dir.file("rig.key"));
  const pid_t emu =
      spawn_flexid({"rig-emulator", "--listen", "127.0.0.1:" + std::to_string(port), "--key", key},
                   dir.file("emu.txt"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  write_pd_controller(dir.file("pd.yaml"));
  const pid_t rig =
      spawn_flexid({"rig", "run", "--backend", "udp://127.0.0.1:" + std::to_string(port), "--key",
                    key, "--controller", dir.file("pd.yaml"), "--duration", "20",
                    "--platform-check", "0", "--out", dir.file("run.csv")},
                   dir.file("rig.txt"));
  // Wait for 500 logged samples; on a loaded machine a natural packet delay of 2 periods can
  // trip the watchdog first: then the rig has already stopped, for the same reason and with the
  // same message this test expects, and the stop below is skipped. Never wait unbounded.
  int status = 0;
  bool exited_early = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (csv_rows(dir.file("run.csv")) < 500 && std::chrono::steady_clock::now() < deadline) {
    if (waitpid(rig, &status, WNOHANG) == rig) {
      exited_early = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (!exited_early) {
    kill(emu, SIGSTOP);
    waitpid(rig, &status, 0);
  }
  kill(emu, SIGCONT);
  kill(emu, SIGTERM);
  waitpid(emu, nullptr, 0);
  const std::string out = slurp(dir.file("rig.txt"));
  // A stalled target is a device fault: exit 4 (docs/cli.md).
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 4) << out;
  EXPECT_NE(out.find("no fresh sensor data within 2 periods"), std::string::npos) << out;
  datasets::LogReadOptions gaps_ok;
  gaps_ok.jitter_tolerance = 100.0;
  const datasets::LoadedLog log = datasets::load_log(dir.file("run.csv"), gaps_ok);
  EXPECT_EQ(log.metadata.extra.at("rig_trip"), "sensor timeout");
}

TEST(CliRig, KillNineLosesAtMostTheLastHundredMillisecondsAndTheLogStaysReadable) {
  TempDir dir;
  const std::string log_path = dir.file("run.csv");
  const pid_t rig =
      spawn_flexid({"rig", "excite", "--backend", "sim", "--input", "prbs:amplitude=0.02,hold=0.01",
                    "--duration", "30", "--no-realtime", "--out", log_path},
                   dir.file("rig.txt"));
  long n0 = 0;
  auto t0 = std::chrono::steady_clock::now();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while ((n0 = csv_rows(log_path)) < 1) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "the rig wrote no sample in 20 s";
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    t0 = std::chrono::steady_clock::now();
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const auto tk = std::chrono::steady_clock::now();
  kill(rig, SIGKILL);
  waitpid(rig, nullptr, 0);
  const double elapsed_ms = std::chrono::duration<double, std::milli>(tk - t0).count();
  std::vector<std::string> warnings;
  const datasets::Dataset d = datasets::read_log(log_path, {}, &warnings);
  // At least what the file held at t0 plus one sample per ms since, minus 100 ms.
  EXPECT_GE(d.samples(), n0 + static_cast<long>(elapsed_ms) - 100)
      << "elapsed " << elapsed_ms << " ms, first rows " << n0;
}

TEST(CliRig, BadBackendSpecIsAUsageErrorNamingTheForms) {
  TempDir dir;
  const CommandResult r =
      run_flexid("rig excite --backend tcp://x --input zero --out " + dir.file("x.csv"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("udp://HOST:PORT"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace flexid::test

namespace flexid::test {
namespace {

// rig run --controller C.yaml --out C.csv --force would write the log's sidecar C.yaml over the
// controller the run reads: refused, naming the file, and the controller stays as it was.
TEST(CliRig, AnOutWhoseSidecarIsTheControllerItReadsIsRefusedAndTheControllerKept) {
  TempDir dir;
  const std::string ctrl = dir.file("c.yaml");
  ASSERT_EQ(
      run_flexid("design inversion --preset ist-rig --yf -0.1 --tf 1 --out " + ctrl).exit_code, 0);
  const std::string before = slurp(ctrl);
  const CommandResult r = run_flexid("rig run --backend sim:fast --no-realtime --controller " +
                                     ctrl + " --duration 0.2 --force --out " + dir.file("c.csv"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("is the --controller file this run reads"), std::string::npos)
      << r.output;
  EXPECT_EQ(slurp(ctrl), before);
}

}  // namespace
}  // namespace flexid::test
