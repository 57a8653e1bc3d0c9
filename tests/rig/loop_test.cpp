#include "flexid/rig/loop.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <thread>

#include "flexid/datasets/log_io.hpp"
#include "flexid/rig/replay_backend.hpp"
#include "flexid/rig/sim_backend.hpp"
#include "rig_test_support.hpp"

namespace flexid::rig {
namespace {

namespace col = datasets::columns;

SimBackendOptions fast_sim() {
  SimBackendOptions o;
  o.realtime = false;
  return o;
}

TEST(Backend, CalibrationRemovesEncoderOffsetAndGaugeOffsets) {
  SimBackendOptions o = fast_sim();
  SimBackend b(o);
  b.open();
  const Calibration c = b.calibrate(50);
  EXPECT_EQ(c.encoder_zero_counts, o.rig.encoder_offset_counts);
  for (int g = 0; g < kGaugeCount; ++g)
    EXPECT_NEAR(c.gauge_offsets[g], o.rig.gauge_offsets[g], 1e-12);
  SensorSample s;
  ASSERT_EQ(b.read(s, 0.1), ReadStatus::kOk);
  EXPECT_EQ(s.joint_angle_rad, 0.0);
  for (double k : s.curvature_per_m) EXPECT_NEAR(k, 0.0, 1e-12);
}

// The paced sim's schedule restarts at arm: what the host did between calibration and the first
// tick (here 40 ms of sleep, in the CLI log files, threads, mlockall, a live-view server) does
// not make the first samples late. Before, the first loop sample arrived 40 ms "late" and every
// sample after it was late until the schedule had caught up.
TEST(SimBackend, PacedScheduleRestartsAtArmSoTheFirstTicksAreOnTime) {
  SimBackendOptions o;
  o.realtime = true;
  SimBackend b(o);
  b.open();
  b.calibrate(5);
  std::this_thread::sleep_for(std::chrono::milliseconds(40));
  b.arm();
  SensorSample s;
  const auto lateness_ms = [&] {
    timespec now{};
    clock_gettime(CLOCK_REALTIME, &now);
    const std::int64_t now_ns = now.tv_sec * 1000000000LL + now.tv_nsec;
    return static_cast<double>(now_ns - s.raw.host_receive_ns) * 1e-6;
  };
  ASSERT_EQ(b.read(s, 0.1), ReadStatus::kOk);
  EXPECT_LT(lateness_ms(), 20.0);  // 40 without the restart; a loaded guest can add a few ms
  b.write(Command{CommandMode::kTorque, 0.0, true});
  ASSERT_EQ(b.read(s, 0.1), ReadStatus::kOk);
  EXPECT_LT(lateness_ms(), 20.0);  // one period (1 ms) after the first, not 39 ms overdue
}

TEST(Backend, FirstCommandAfterArmThatJumpsLatchesABumpFaultAndAppliesNoTorque) {
  SimBackend b(fast_sim());
  b.open();
  b.calibrate(5);
  b.arm();
  SensorSample s;
  ASSERT_EQ(b.read(s, 0.1), ReadStatus::kOk);
  b.write(Command{CommandMode::kTorque, 1.0, true});
  EXPECT_EQ(b.fault().code, FaultCode::kBumpViolation);
  ASSERT_EQ(b.read(s, 0.1), ReadStatus::kFault);
  EXPECT_EQ(b.rig().applied_torque_n_m(), 0.0);
  // Latched: later commands stay off until clear_fault + re-arm.
  b.write(Command{CommandMode::kTorque, 0.0, true});
  b.read(s, 0.1);
  EXPECT_EQ(b.rig().applied_torque_n_m(), 0.0);
  EXPECT_THROW(b.arm(), std::runtime_error);
  b.clear_fault();
  b.arm();
  b.read(s, 0.1);
  b.write(Command{CommandMode::kTorque, 0.0, true});
  EXPECT_FALSE(b.fault());
}

TEST(Backend, JointReferenceStartingAtTheMeasuredAngleIsBumpless) {
  SimBackend b(fast_sim());
  b.open();
  b.calibrate(5);
  b.arm();
  SensorSample s;
  ASSERT_EQ(b.read(s, 0.1), ReadStatus::kOk);
  b.write(Command{CommandMode::kJointReference, s.joint_angle_rad, true});
  EXPECT_FALSE(b.fault());
}

TEST(RigLoop, StepRunLogsEverySampleWithTimingMetadata) {
  const auto dir = test::scratch_dir("step");
  SimBackend b(fast_sim());
  OpenLoopController c(datasets::Excitation::parse("step:amplitude=0.1,start=0.05"), 1e-3);
  LoopOptions o = test::quick_options(dir + "/run.csv", 0.5);
  const RunReport r = run_loop(b, c, o);
  EXPECT_TRUE(r.clean) << r.stop_reason;
  EXPECT_EQ(r.trip, Trip::kStopRequested);
  const datasets::LoadedLog log = datasets::load_log(o.log_path);
  EXPECT_EQ(log.data.samples(), r.rows_logged);
  EXPECT_EQ(static_cast<std::uint64_t>(log.data.samples()), r.timing.ticks);
  // Sequence numbers consecutive: nothing lost between loop and file.
  const Eigen::VectorXd seq = log.data.column("ctrl_sequence_counts");
  for (int k = 1; k < seq.size(); ++k) ASSERT_EQ(seq(k), seq(k - 1) + 1) << "row " << k;
  EXPECT_GE(log.data.samples(), 500);
  EXPECT_EQ(log.metadata.extra.at("rig_status"), "completed");
  EXPECT_TRUE(log.metadata.extra.count("rig_timing_latency_p999_us"));
  EXPECT_EQ(log.metadata.extra.at("rig_backend"), "sim:fast");
  // The step was applied through the rate limiter: 0.1 N m reached within 0.1/400 s.
  const Eigen::VectorXd tau = log.data.column(col::kTorque);
  const Eigen::VectorXd t = log.data.column(col::kTime);
  for (int k = 0; k < t.size(); ++k) {
    if (t(k) > 0.06 && t(k) < 0.5) ASSERT_NEAR(tau(k), 0.1, 1e-12) << "t = " << t(k);
    if (t(k) < 0.05) ASSERT_EQ(tau(k), 0.0);
  }
}

// A writer slower than the loop: an observer that takes 20 us a row against a 16-row ring.
class SlowObserver : public LoopObserver {
 public:
  void start(const std::vector<std::string>&, double) override {}
  void sample(const double*, Trip) override {
    ++rows;
    std::this_thread::sleep_for(std::chrono::microseconds(20));
  }
  void progress(const ident::LiveRls*, std::uint64_t) override {}
  void finish(const RunReport&) override {}
  std::uint64_t rows = 0;
};

// sim:fast has no clock to keep: a full ring makes the loop wait for the writer, it does not
// drop rows (it used to: 60 s of sim:fast excitation logged 51 594 of 60 050 ticks).
TEST(RigLoop, UnpacedBackendLogsEveryTickWhenTheWriterFallsBehind) {
  const auto dir = test::scratch_dir("slow_writer");
  SimBackend b(fast_sim());
  ASSERT_FALSE(b.paced());
  OpenLoopController c(datasets::Excitation::parse("step:amplitude=0.1,start=0.05"), 1e-3);
  LoopOptions o = test::quick_options(dir + "/run.csv", 0.4);
  o.ring_capacity = 16;
  SlowObserver slow;
  o.observers.push_back(&slow);
  const RunReport r = run_loop(b, c, o);
  EXPECT_TRUE(r.clean) << r.stop_reason;
  EXPECT_EQ(r.ring_overflows, 0u);
  EXPECT_GE(r.timing.ticks, 400u);
  EXPECT_EQ(r.rows_logged, r.timing.ticks);
  EXPECT_EQ(slow.rows, r.timing.ticks);
  const datasets::LoadedLog log = datasets::load_log(o.log_path);
  EXPECT_EQ(static_cast<std::uint64_t>(log.data.samples()), r.timing.ticks);
  EXPECT_EQ(log.metadata.extra.at("rig_ring_overflows"), "0");
}

TEST(RigLoop, TorqueLimitClampsAndRateLimitSlews) {
  const model::PhysicalParams p = model::preset("ist-rig");
  SafetyLimits l;
  l.torque_limit_n_m = 0.5;
  l.torque_rate_limit_n_m_per_s = 100.0;  // 0.1 N m per 1 ms tick
  SafetySupervisor s(l, tip_deflection_weights(p), 1e-3);
  SensorSample x;
  EXPECT_NEAR(s.filter_torque(2.0, x), 0.1, 1e-15);
  EXPECT_NEAR(s.filter_torque(2.0, x), 0.2, 1e-15);
  for (int i = 0; i < 10; ++i) s.filter_torque(2.0, x);
  EXPECT_EQ(s.filter_torque(2.0, x), 0.5);
  EXPECT_EQ(s.tripped(), Trip::kNone);
}

TEST(Safety, JointSoftLimitTripsLatchesAndRampsToZero) {
  const model::PhysicalParams p = model::preset("ist-rig");
  SafetyLimits l;
  l.joint_max_rad = 0.1;
  l.stop_ramp_s = 0.01;  // 10 ticks
  SafetySupervisor s(l, tip_deflection_weights(p), 1e-3);
  SensorSample x;
  for (int i = 0; i < 10; ++i) s.filter_torque(0.4, x);
  EXPECT_NEAR(s.last_torque_n_m(), 0.4, 1e-12);
  x.joint_angle_rad = 0.11;
  const double first = s.filter_torque(0.4, x);
  EXPECT_EQ(s.tripped(), Trip::kJointLimit);
  EXPECT_NEAR(first, 0.36, 1e-12);
  x.joint_angle_rad = 0.0;  // Back inside: the trip stays latched.
  double u = first;
  int ticks = 1;
  while (u != 0.0 && ticks < 100) {
    u = s.filter_torque(0.4, x);
    ++ticks;
  }
  EXPECT_EQ(ticks, 10);
  EXPECT_TRUE(s.stopped());
  EXPECT_EQ(s.filter_torque(0.4, x), 0.0);
  EXPECT_NE(std::string(s.message()).find("joint angle 0.1100"), std::string::npos) << s.message();
  s.clear();
  EXPECT_EQ(s.tripped(), Trip::kNone);
}

TEST(Safety, TipDeflectionFromGaugesMatchesTheStaticBeamShape) {
  // A static tip load F on a clamped beam: nu(L) = F L^3/(3EI), curvature
  // nu''(s) = F (L - s)/EI. The N = 1 Hermite element is exact for this cubic.
  const model::PhysicalParams p = model::preset("ist-rig");
  const double ei = p.flexural_rigidity_n_m2(), len = p.beam_length_m, f = 0.3;
  std::array<double, 3> kappa;
  for (int g = 0; g < 3; ++g) kappa[g] = f * (len - p.gauge_positions_m[g]) / ei;
  const Eigen::Vector3d w = tip_deflection_weights(p);
  const double est = w(0) * kappa[0] + w(1) * kappa[1] + w(2) * kappa[2];
  EXPECT_NEAR(est, f * len * len * len / (3 * ei), 1e-9);
}

TEST(RigLoop, TipDeflectionLimitTripsOnAStepAndTheLogSaysWhy) {
  const auto dir = test::scratch_dir("tiptrip");
  SimBackend b(fast_sim());
  OpenLoopController c(datasets::Excitation::parse("step:amplitude=0.05"), 1e-3);
  LoopOptions o = test::quick_options(dir + "/run.csv", 1.0);
  o.limits.tip_deflection_limit_m = 0.005;
  const RunReport r = run_loop(b, c, o);
  EXPECT_FALSE(r.clean);
  EXPECT_EQ(r.trip, Trip::kTipDeflection);
  EXPECT_NE(r.stop_reason.find("tip deflection"), std::string::npos);
  const auto meta = datasets::read_log_metadata(datasets::sidecar_path(o.log_path));
  EXPECT_EQ(meta.extra.at("rig_trip"), "tip deflection limit");
  // The ramp ends at zero torque.
  const datasets::Dataset d = datasets::read_log(o.log_path);
  EXPECT_EQ(d.column(col::kTorque)(d.samples() - 1), 0.0);
}

TEST(RigLoop, ReplayOfASimRunReproducesItsCommandsBitForBit) {
  const auto dir = test::scratch_dir("replay");
  SimBackendOptions so = fast_sim();
  so.rig.gauge_noise_std = 1e-3;
  SimBackend sim(so);
  auto ctrl = make_excitation_controller("joint-square:amplitude=0.01,period=0.4", 1e-3);
  LoopOptions o = test::quick_options(dir + "/sim.csv", 0.8);
  const RunReport r1 = run_loop(sim, *ctrl, o);
  ASSERT_TRUE(r1.clean) << r1.stop_reason;

  ReplayBackend replay({.path = o.log_path});
  auto ctrl2 = make_excitation_controller("joint-square:amplitude=0.01,period=0.4", 1e-3);
  LoopOptions o2 = test::quick_options(dir + "/replay.csv", 100.0);
  o2.calibration_samples = 0;
  const RunReport r2 = run_loop(replay, *ctrl2, o2);
  EXPECT_EQ(r2.stop_reason, "end of the replayed log");
  const datasets::Dataset a = datasets::read_log(o.log_path);
  const datasets::Dataset b = datasets::read_log(o2.log_path);
  ASSERT_EQ(a.samples(), b.samples());
  const Eigen::VectorXd ca = a.column(col::kTorqueCommand), cb = b.column(col::kTorqueCommand);
  for (int k = 0; k < a.samples(); ++k) ASSERT_EQ(ca(k), cb(k)) << "sample " << k;
  EXPECT_GT(ca.cwiseAbs().maxCoeff(), 0.05);
}

TEST(RigLoop, StopRequestRampsToZeroAndClosesTheLogCleanly) {
  const auto dir = test::scratch_dir("stop");
  SimBackend b(fast_sim());
  OpenLoopController c(datasets::Excitation::parse("step:amplitude=0.3"), 1e-3);
  std::atomic<bool> stop{true};
  LoopOptions o = test::quick_options(dir + "/run.csv", 5.0);
  o.stop_request = &stop;
  const RunReport r = run_loop(b, c, o);
  EXPECT_TRUE(r.clean);
  EXPECT_NE(r.stop_reason.find("stop signal"), std::string::npos);
  EXPECT_LT(r.timing.ticks, 200u);
}

// Issue 6: live RLS converges to the model's parameters within 2 %. The default estimator is
// the ZOH-exact discrete regression (ident/grey_box_zoh.hpp): the loop holds each torque over
// one period, which the sampled model represents exactly.
// A live-RLS run on the simulated IST arm (linear model, so the regression's structure is exact)
// under the joint PD kp = 600 with a 0.005 rad PRBS reference; checks the stiffness (H) and input
// (g) parameters, rows 0, 1 and 5 of each column, and both modal frequencies against the model.
void expect_live_rls_converges(double encoder_counts_per_rev, double gauge_noise_std,
                               const ident::LiveRlsOptions& rls, double tolerance) {
  const auto dir = test::scratch_dir("rls");
  SimBackendOptions so = fast_sim();
  so.rig.params = model::preset("ist");
  so.rig.simulator.nonlinear = false;
  so.rig.scaling.encoder_counts_per_rev = encoder_counts_per_rev;
  so.rig.gauge_noise_std = gauge_noise_std;
  SimBackend b(so);
  auto ctrl =
      make_excitation_controller("joint-prbs:amplitude=0.005,hold=0.02,bits=8,kp=600,kv=8", 1e-3);
  LoopOptions o = test::quick_options(dir + "/run.csv", 6.0);
  o.metadata.params = so.rig.params;
  o.live_rls = true;
  o.live_rls_options = rls;
  o.limits.torque_limit_n_m = 5.0;
  o.limits.torque_rate_limit_n_m_per_s = 1e5;
  const RunReport r = run_loop(b, *ctrl, o);
  ASSERT_TRUE(r.clean) << r.stop_reason;
  ASSERT_TRUE(r.rls_model.has_value());
  const Eigen::Matrix<double, 7, 3> truth = ident::LiveRls::model_parameters(so.rig.params);
  double worst_parameter = 0.0;
  for (int i = 0; i < 3; ++i) {
    for (int j : {0, 1, 5}) {
      if (std::abs(truth(j, i)) < 1e-9) continue;
      EXPECT_NEAR(r.rls_parameters(j, i), truth(j, i), tolerance * std::abs(truth(j, i)))
          << "parameter " << j << " of row " << i;
      worst_parameter = std::max(
          worst_parameter, std::abs(r.rls_parameters(j, i) - truth(j, i)) / std::abs(truth(j, i)));
    }
  }
  const model::FlexibleLinkModel link(so.rig.params, 1);
  const Eigen::VectorXd w = link.natural_frequencies_rad_s();
  EXPECT_NEAR(r.rls_modes->frequencies_rad_s.at(0), w(0), tolerance * w(0));
  EXPECT_NEAR(r.rls_modes->frequencies_rad_s.at(1), w(1), tolerance * w(1));
  std::printf("%.0f counts/rev, gauge noise %g: worst H/g error %.3g %%, modes %.3g %% / %.3g %%\n",
              encoder_counts_per_rev, gauge_noise_std, 100.0 * worst_parameter,
              100.0 * std::abs(r.rls_modes->frequencies_rad_s.at(0) - w(0)) / w(0),
              100.0 * std::abs(r.rls_modes->frequencies_rad_s.at(1) - w(1)) / w(1));
  const datasets::Dataset d = datasets::read_log(o.log_path);
  EXPECT_TRUE(d.has("ctrl_rls_omega1_rad_s"));
  EXPECT_TRUE(d.has("ctrl_rls_ptrace_1"));
}

// The rig's encoder (8000 counts/rev, 0.785 mrad) and gauge noise of 1e-3 1/m (the IST gauges'
// figure, model/sensors.hpp, as in the shipped logs). The stiff joint PD holds theta within a
// few counts of the reference, so theta_k - theta_k-1 is mostly quantization; unfiltered
// equation-error least squares put the second rigid pole at z = -0.09 (no ZOH equivalent). The
// 50 Hz prefilter and the delayed-regressor IV (the defaults) give 0.57 % on H, g and 0.014 % on
// the modes (measured; noise seeds 2-6: 0.4-1.9 %, < 0.03 %). No special experiment design is
// needed: this is the stiff-PD PRBS of the 2^24 test. The margin is not large: with the default
// 2 N m torque limit 1.1-2.6 % over seeds 1-6, with 3e-3 gauge noise 1.0-5.4 %.
TEST(LiveRls, ConvergesWithinTwoPercentWithTheRigsEncoderAndGaugeNoise) {
  expect_live_rls_converges(8000.0, 1e-3, {}, 0.02);
}

// Least squares on the prefiltered signals alone (no IV) also meets 2 % here (measured 0.95 %,
// seeds 2-6: 0.7-1.9 %); the prefilter does most of the work, the IV adds a little against gauge
// noise (3e-3, seeds 1-6: LS 2.2-5.4 %, mean 3.7 %; IV 1.0-5.4 %, mean 2.6 %).
TEST(LiveRls, PrefilteredLeastSquaresAloneConvergesWithTheRigsEncoder) {
  ident::LiveRlsOptions o;
  o.instrument_delay = 0;
  expect_live_rls_converges(8000.0, 1e-3, o, 0.02);
}

// A 2^24-count encoder and noise-free gauges: the regression is exact, so the estimate is the
// model's to rounding (measured < 0.01 %); the tolerance stays the 2 %.
TEST(LiveRls, ConvergesNearTheModelParametersOnASimulatedRun) {
  expect_live_rls_converges(16777216.0, 0.0, {}, 0.02);
}

// The summary line people read after a run: latencies in fixed notation ("2e+04 us" was what a
// 20 ms stall printed).
TEST(RunReport, SummaryPrintsLatenciesInFixedMicroseconds) {
  RunReport r;
  r.timing.ticks = 5000;
  r.timing.p50_us = 1.0;
  r.timing.p99_us = 20000.0;
  r.timing.p999_us = 15.74;
  r.timing.max_us = 123456.7;
  r.stop_reason = "duration reached";
  const std::string s = r.summary();
  EXPECT_NE(s.find("latency p50 1.0 us, p99 20000.0 us, p99.9 15.7 us, max 123456.7 us"),
            std::string::npos)
      << s;
  EXPECT_EQ(s.find("e+"), std::string::npos) << s;
}

}  // namespace
}  // namespace flexid::rig
