// The one closed-loop metrics definition against closed forms, and the runner against the
// simulator it drives.
#include "flexid/control/closed_loop.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "flexid/model/params.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::control {
namespace {

Eigen::MatrixXd loop_log(int n) { return Eigen::MatrixXd::Zero(n, kLoopColumns); }

// tau = torque_n_m from t >= start_s: the smallest controller there is.
class ConstantTorque final : public Controller {
 public:
  ConstantTorque(double torque_n_m, double start_s) : torque_(torque_n_m), start_(start_s) {}
  std::string type() const override { return "constant"; }
  std::string description() const override { return "constant torque"; }
  double sample_period_s() const override { return 1e-3; }
  std::unique_ptr<Workspace> make_workspace() const override {
    return std::make_unique<Workspace>();
  }
  void reset(const Measurement&, Workspace&) const override {}
  double update(const Measurement& m, Workspace&) const override {
    return m.time_s >= start_ ? torque_ : 0.0;
  }
  void save(RecordWriter&) const override {}

 private:
  double torque_, start_;
};

// Tip y = yf (1 - e^{-t/tau}) after a reference yf; torque -0.7 sin(2 pi t); deflection 0.05
// before t = 2 s and 1e-4 cos(40 t) after.
TEST(ClosedLoopMetrics, MatchClosedFormsForExponentialApproachAndSettling) {
  const int n = 4001;
  const double ts = 1e-3, tau = 0.3, yf = -0.35, band = 0.005;
  Eigen::MatrixXd log = loop_log(n);
  for (int k = 0; k < n; ++k) {
    const double t = k * ts;
    log(k, kLoopTime) = t;
    log(k, kLoopTipRef) = yf;
    log(k, kLoopTip) = yf * (1.0 - std::exp(-t / tau));
    log(k, kLoopTorque) = -0.7 * std::sin(2 * M_PI * t);
    log(k, kLoopDeflection) = t >= 2.0 ? 1e-4 * std::cos(40 * t) : 0.05;
  }
  ClosedLoopMetricsOptions o;
  o.sample_period_s = ts;
  o.motion_end_s = 2.0;
  o.settle_band_m = band;
  const ClosedLoopMetrics m = closed_loop_metrics(log, o);
  // |yf| e^{-t/tau} = band  =>  t = tau ln(|yf| / band).
  EXPECT_NEAR(m.settling_time_s, tau * std::log(0.35 / band), 1.5 * ts);
  EXPECT_NEAR(m.peak_error_m, 0.35, 1e-12);
  // RMS of yf e^{-t/tau} over [0, T]: sqrt(yf^2 tau (1 - e^{-2T/tau}) / (2 T)).
  const double T = 4.0;
  const double rms = std::sqrt(yf * yf * tau * (1 - std::exp(-2 * T / tau)) / (2 * T));
  EXPECT_NEAR(m.rms_error_m, rms, 2e-3 * rms);
  // L2 = sqrt(int e^2 dt) = rms sqrt(T) (to the rectangle rule's accuracy).
  EXPECT_NEAR(m.l2_error, rms * std::sqrt(T), 3e-3 * rms * std::sqrt(T));
  // Mean |e| over the last 10 %: yf e^{-t/tau} averaged over [3.6, 4] s.
  const double tail = 0.35 * tau * (std::exp(-3.6 / tau) - std::exp(-4.0 / tau)) / 0.4;
  EXPECT_NEAR(m.stationary_error_m, tail, 2e-2 * tail);
  EXPECT_NEAR(m.peak_torque_n_m, 0.7, 1e-6);
  EXPECT_NEAR(m.residual_vibration_m, 1e-4, 1e-7);
  // With a grace period the vibration window starts later: still the 1e-4 tail, never the 0.05.
  o.vibration_grace_s = 0.5;
  EXPECT_NEAR(closed_loop_metrics(log, o).residual_vibration_m, 1e-4, 1e-7);
  o.motion_end_s = 1.0;
  o.vibration_grace_s = 0.0;
  EXPECT_DOUBLE_EQ(closed_loop_metrics(log, o).residual_vibration_m, 0.05);
}

TEST(ClosedLoopMetrics, NeverSettlingIsInfiniteAndAnEmptyRunScoresInfinity) {
  Eigen::MatrixXd log = loop_log(100);
  log.col(kLoopTime) = Eigen::VectorXd::LinSpaced(100, 0, 0.099);
  log.col(kLoopTipRef).setConstant(1.0);
  ClosedLoopMetricsOptions o;
  o.settle_band_m = 0.01;
  EXPECT_TRUE(std::isinf(closed_loop_metrics(log, o).settling_time_s));
  const ClosedLoopMetrics empty = closed_loop_metrics(loop_log(0), o);
  EXPECT_TRUE(std::isinf(empty.rms_error_m));
  EXPECT_TRUE(std::isinf(empty.peak_torque_n_m));
  EXPECT_THROW(closed_loop_metrics(Eigen::MatrixXd::Zero(3, 2), o), std::invalid_argument);
}

// A torque step on the arm at rest: the log's torque column is what was applied over each tick,
// and the noise hooks see every tick once.
TEST(RunClosedLoop, LogsTheAppliedTorqueAndCallsThePerturbationsOncePerTick) {
  const model::PhysicalParams p = model::preset("ist-rig");
  model::SimulatorOptions so;
  so.sample_period_s = 1e-3;
  model::Simulator sim(p, so);
  const ConstantTorque c(0.05, 0.002);
  ClosedLoopOptions o;
  o.duration_s = 0.2;
  int measured = 0, commanded = 0;
  o.measurement_noise = [&](Measurement&) { ++measured; };
  o.command_noise = [&](double u) {
    ++commanded;
    return u;
  };
  const ClosedLoopReport r = run_closed_loop(c, sim, o);
  ASSERT_TRUE(r.fault.empty()) << r.fault;
  ASSERT_EQ(r.log.rows(), 200);
  EXPECT_EQ(measured, 200);  // the first tick's sample serves reset() and update()
  EXPECT_EQ(commanded, 200);
  EXPECT_DOUBLE_EQ(r.log(0, kLoopTorque), 0.0);
  EXPECT_NEAR(r.log(10, kLoopTorque), 0.05, 1e-12);
  EXPECT_DOUBLE_EQ(r.peak_torque_n_m, 0.05);
  EXPECT_TRUE(std::isnan(r.log(10, kLoopTipRef)));  // an open-loop controller has no tip plan
  EXPECT_EQ(r.log(10, kLoopGamma), 0.0);
}

}  // namespace
}  // namespace flexid::control
