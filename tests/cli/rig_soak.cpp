// Soak (ctest label `soak`, not in CI): 10 s at 1 kHz of every controller the pipeline designs,
// against `flexid rig-emulator` as a separate process on loopback, each compared with the same
// controller on the in-process `sim:fast` backend (issue 6).
//
// Both watchdogs are relaxed here (rig: 200 periods, emulator: 200 ms): this machine is a
// shared 2-vCPU guest whose threads can wake tens of ms late (docs/benchmarks.md, platform
// baseline), and a 10 s run per controller would otherwise measure the host, not the loop.
// The 2-period watchdog has its own tests in rig_test.cpp and tests/rig.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid_test/param_name.hpp"

namespace flexid::test {
namespace {

constexpr double kDurationS = 10.0;

pid_t spawn_emulator(int port, const std::string& key, const std::string& output_file) {
  return spawn_flexid({"rig-emulator", "--preset", "ist-rig", "--listen",
                       "127.0.0.1:" + std::to_string(port), "--watchdog-ms", "200", "--key", key},
                      output_file);
}

double linear_interpolate(const Eigen::VectorXd& t, const Eigen::VectorXd& y, double at) {
  if (at <= t(0)) return y(0);
  const Eigen::Index n = t.size();
  if (at >= t(n - 1)) return y(n - 1);
  const auto it = std::upper_bound(t.data(), t.data() + n, at);
  const Eigen::Index k = (it - t.data()) - 1;
  const double w = (at - t(k)) / (t(k + 1) - t(k));
  return (1.0 - w) * y(k) + w * y(k + 1);
}

class RigLoopbackSoak : public ::testing::TestWithParam<std::string> {};

// Designs `name` with the pipeline's task (yf = -0.35 m, tf = 2.7 s) on ist-rig.
std::string design(const std::string& name, const TempDir& dir) {
  const std::string out = dir.file(name + ".yaml");
  if (name == "joint-pd") {
    std::ofstream(out) << "type: joint-pd\nkp: 2.0\nkv: 0.1\n"
                          "reference: \"joint-square:amplitude=0.02,period=1\"\n";
    return out;
  }
  std::string args;
  if (name == "inversion-torque") args = "inversion";
  if (name == "inversion-joint") args = "inversion --joint-input";
  if (name == "pf-imc") args = "pf-imc --path smooth-step --wd 7";
  if (name == "pf-normal") args = "pf-normal";
  const CommandResult r =
      run_flexid("design " + args + " --preset ist-rig --yf -0.35 --tf 2.7 --out " + out);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return out;
}

TEST_P(RigLoopbackSoak, TenSecondsAgainstTheEmulatorLogEverySequenceAndMatchTheInProcessSim) {
  TempDir dir;
  const std::string controller = design(GetParam(), dir);
  const int port = 30000 + static_cast<int>(getpid() % 20000);
  const std::string key = make_rig_key(dir.file("rig.key"));
  const pid_t emu = spawn_emulator(port, key, dir.file("emu.txt"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::string d = std::to_string(kDurationS);
  const CommandResult udp =
      run_flexid("rig run --backend udp://127.0.0.1:" + std::to_string(port) + " --key " + key +
                 " --controller " + controller + " --duration " + d +
                 " --sensor-timeout 200 --out " + dir.file("udp.csv"));
  kill(emu, SIGTERM);
  waitpid(emu, nullptr, 0);
  ASSERT_EQ(udp.exit_code, 0) << udp.output;
  const CommandResult sim =
      run_flexid("rig run --backend sim:fast --controller " + controller + " --duration " + d +
                 " --no-realtime --out " + dir.file("sim.csv"));
  ASSERT_EQ(sim.exit_code, 0) << sim.output;

  datasets::LogReadOptions gaps_ok;  // A superseded packet is a one-period gap in time_s.
  gaps_ok.jitter_tolerance = 100.0;
  const datasets::LoadedLog u = datasets::load_log(dir.file("udp.csv"), gaps_ok);
  const datasets::LoadedLog s = datasets::load_log(dir.file("sim.csv"));
  const auto& meta = u.metadata.extra;
  EXPECT_EQ(meta.at("rig_status"), "completed");

  // Log complete: every sensor sequence from the first to the last is a logged row, or a
  // packet counted lost or superseded.
  const Eigen::VectorXd seq = u.data.column("ctrl_sequence_counts");
  const double span = seq(seq.size() - 1) - seq(0) + 1;
  double gaps = 0;
  for (Eigen::Index k = 1; k < seq.size(); ++k) gaps += seq(k) - seq(k - 1) - 1;
  EXPECT_EQ(static_cast<double>(u.data.samples()) + gaps, span);
  EXPECT_LE(gaps,
            std::stod(meta.at("rig_sensor_lost")) + std::stod(meta.at("rig_sensor_superseded")));
  EXPECT_GE(u.data.samples(), static_cast<Eigen::Index>(0.98 * kDurationS * 1000));

  // The tip follows the in-process run within the timing noise: a superseded packet means a
  // command one period late, which for these trajectories moves the tip by well under 5 % of
  // its excursion.
  const Eigen::VectorXd tu = u.data.column("time_s"), yu = u.data.column("tip_m");
  const Eigen::VectorXd ts = s.data.column("time_s"), ys = s.data.column("tip_m");
  double worst = 0.0;
  for (Eigen::Index k = 0; k < tu.size(); ++k) {
    worst = std::max(worst, std::abs(yu(k) - linear_interpolate(ts, ys, tu(k))));
  }
  const double excursion = ys.maxCoeff() - ys.minCoeff();
  ASSERT_GT(excursion, 1e-4);
  std::printf("%s: %ld rows, %g gaps, worst tip difference %.3g m (%.2f %% of the excursion)\n",
              GetParam().c_str(), static_cast<long>(u.data.samples()), gaps, worst,
              100.0 * worst / excursion);
  EXPECT_LT(worst, 0.05 * excursion)
      << GetParam() << ": excursion " << excursion << " m; " << udp.output;
}

INSTANTIATE_TEST_SUITE_P(EveryController, RigLoopbackSoak,
                         ::testing::Values("joint-pd", "inversion-torque", "inversion-joint",
                                           "pf-imc", "pf-normal"),
                         flexid::test::DashesToUnderscores());

}  // namespace
}  // namespace flexid::test
