// The comparison the seed leaves as future work (sec. 6.3): stable inversion + joint PD,
// path following with internal model control and normal-form path following on the same
// point-to-point task and the same torque disturbances, on the nonlinear simulated rig
// (preset ist-rig: joint friction, the rig's parameters), each designed from the linear model
// of the same preset. The table printed here is the one in docs/control.md.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>

#include "flexid/control/closed_loop.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/simulator.hpp"

namespace flexid::control {
namespace {

model::LinearModel rig_model() {
  using model::OutputChannel;
  return model::FlexibleLinkModel(model::preset("ist-rig"), 1)
      .state_space({OutputChannel::kTip, OutputChannel::kHub, OutputChannel::kGauge1,
                    OutputChannel::kGauge2, OutputChannel::kGauge3});
}

constexpr double kTf = 2.7, kYf = -0.35, kDuration = 8.0;

// Seed sec. 4.1.3 "white noise with the noise power of 0.1 and sample time of 0.1 s", which the
// seed says is "5 times greater than the normal input torque": held levels with variance
// power x sample time = 0.01 (std 0.1 N m, about 5x the nominal peak torques of 0.02-0.035 N m
// here), on during [0, 4] s. Simulink's power / sample time (std 1 N m) contradicts that
// sentence and bends the beam past the model's validity (docs/seed-deviations.md C9).
std::function<double(double)> white_noise_torque() {
  auto levels = std::make_shared<std::vector<double>>();
  std::mt19937 rng(2007);
  std::normal_distribution<double> nd(0.0, std::sqrt(0.1 * 0.1));
  for (int i = 0; i < 40; ++i) levels->push_back(nd(rng));
  return [levels](double t) {
    const int i = static_cast<int>(std::floor(t / 0.1));
    return (i >= 0 && i < 40) ? (*levels)[i] : 0.0;
  };
}
// Seed fig. 4.18: a 1 N m step, here held for 2 s (1-3 s, during the motion).
std::function<double(double)> step_torque() {
  return [](double t) { return (t >= 1.0 && t < 3.0) ? 1.0 : 0.0; };
}

struct Row {
  double rms = 0, peak = 0, vibration = 0, torque = 0, final_error = 0;
  bool finite = false;
  std::string failure;  // the simulator's validity watch, if it tripped
};

Row run(const Controller& c, const std::function<double(double)>& dist) {
  model::Simulator sim(model::preset("ist-rig"), {});
  ClosedLoopOptions co;
  co.duration_s = kDuration;
  co.motion_end_s = kTf;
  co.disturbance_torque = dist;
  Row row;
  ClosedLoopReport r;
  try {
    r = run_closed_loop(c, sim, co);
  } catch (const std::runtime_error& e) {
    row.failure = e.what();
    return row;
  }
  if (!r.fault.empty()) {  // the simulator's validity watch tripped
    row.failure = r.fault;
    return row;
  }
  row.finite = r.log.allFinite();
  row.rms = r.l2_error / std::sqrt(kDuration);
  row.peak = r.peak_error_m;
  row.torque = r.peak_torque_n_m;
  // Residual vibration after the disturbances are gone and the motion is over (t >= 4.5 s).
  for (Eigen::Index k = 0; k < r.log.rows(); ++k) {
    if (r.log(k, kLoopTime) >= 4.5)
      row.vibration = std::max(row.vibration, std::abs(r.log(k, kLoopDeflection)));
  }
  row.final_error = std::abs(r.log(r.log.rows() - 1, kLoopTip) - kYf);
  return row;
}

struct Controllers {
  std::shared_ptr<const Controller> inversion, imc, normal;
};
Controllers design_all() {
  const model::LinearModel g = rig_model();
  Controllers c;
  InversionDesignOptions io;
  io.task.tf_s = kTf;
  io.task.yf = kYf;
  c.inversion = design_inversion(g, io).controller;
  ImcDesignOptions mo;
  mo.path.kind = PathKind::kSmoothStep;
  mo.path.yf = kYf;
  mo.path.speed = 1.0;
  mo.path.wd = 6.638 / kTf;  // (1 + x) e^-x = 1 % at gamma = tf: reaches 99 % of yf at tf
  c.imc = design_pf_imc(g, mo).controller;
  NormalFormDesignOptions no;
  no.task.tf_s = kTf;
  no.task.yf = kYf;
  c.normal = design_pf_normal(g, no).controller;
  return c;
}

// The leader's feedback on the sampled unstable zero dynamics (eq. 4.35) against the nominal
// timing gamma' = 1/tf, same follower, under the 1 N m step.
TEST(NormalForm, LeaderFeedbackReducesTheErrorUnderATorqueStep) {
  double rms[2];
  for (int i = 0; i < 2; ++i) {
    NormalFormDesignOptions no;
    no.task.tf_s = kTf;
    no.task.yf = kYf;
    no.leader_weight = i == 0 ? 1.0 : -1.0;
    const Row r = run(*design_pf_normal(rig_model(), no).controller, step_torque());
    ASSERT_TRUE(r.failure.empty()) << r.failure;
    rms[i] = r.rms;
  }
  std::printf(
      "pf-normal under the 1 N m step: RMS error %.3g m with the leader feedback, %.3g m "
      "with the nominal timing\n",
      rms[0], rms[1]);
  EXPECT_LT(rms[0], 0.9 * rms[1]);
}

TEST(Comparison, ThreeControllersOnTheSameTaskAndDisturbancesAreBounded) {
  const Controllers c = design_all();
  const char* names[3] = {"inversion + PD", "pf-imc", "pf-normal"};
  const Controller* ctl[3] = {c.inversion.get(), c.imc.get(), c.normal.get()};
  const char* scen[3] = {"none", "white noise", "1 N m step"};
  const std::function<double(double)> dist[3] = {{}, white_noise_torque(), step_torque()};
  Row rows[3][3];
  std::printf(
      "| disturbance | controller | RMS error [m] | peak error [m] | vibration after 4.5 s [m] "
      "| peak torque [N m] | final |y - yf| [m] |\n|---|---|---|---|---|---|---|\n");
  for (int s = 0; s < 3; ++s) {
    for (int i = 0; i < 3; ++i) {
      rows[s][i] = run(*ctl[i], dist[s]);
      const Row& r = rows[s][i];
      if (!r.failure.empty()) {
        std::printf("| %s | %s | %s |\n", scen[s], names[i], r.failure.c_str());
        continue;
      }
      std::printf("| %s | %s | %.3g | %.3g | %.3g | %.3g | %.3g |\n", scen[s], names[i], r.rms,
                  r.peak, r.vibration, r.torque, r.final_error);
    }
  }
  for (int s = 0; s < 3; ++s) {
    for (int i = 0; i < 3; ++i) {
      const Row& r = rows[s][i];
      // Inversion + PD (Kp = 4, Kv = 0.03) has no authority against torques 5-50x its own: the
      // beam leaves the model's validity (|nu(L)| > 0.1 L) under both disturbances, the seed's
      // own conclusion about reference tracking (sec. 6.1). Asserted so that a change shows.
      if (i == 0 && s > 0) {
        EXPECT_FALSE(r.failure.empty()) << scen[s];
        continue;
      }
      ASSERT_TRUE(r.failure.empty()) << scen[s] << " " << names[i] << ": " << r.failure;
      EXPECT_TRUE(r.finite) << scen[s] << " " << names[i];
      EXPECT_LT(r.rms, 0.01) << scen[s] << " " << names[i];
      EXPECT_LT(r.peak, 0.03) << scen[s] << " " << names[i];
      EXPECT_LT(r.torque, 2.0) << scen[s] << " " << names[i];
      EXPECT_LT(r.final_error, 1e-3) << scen[s] << " " << names[i];
      EXPECT_LT(r.vibration, 2e-4) << scen[s] << " " << names[i];
    }
  }
  // Undisturbed: every controller reaches the target.
  for (int i = 0; i < 3; ++i) EXPECT_LT(rows[0][i].final_error, 5e-3) << names[i];
}

// Seed sec. 4.1.3 validation of pf-imc on path (4.21), wd = 7, yf = pi/8: white-noise torque
// (power 0.1, 0.1 s) and 1 N m steps (period 2 s: on for 1 s, off for 1 s, during 2-8 s).
TEST(PathFollowingImc, SeedDisturbancesKeepErrorBoundedAndItRecovers) {
  ImcDesignOptions o;
  o.path.kind = PathKind::kSmoothStep;
  o.path.yf = M_PI / 8;
  o.path.wd = 7;
  o.path.speed = 1.0;
  const ImcDesign d = design_pf_imc(rig_model(), o);
  const auto noise = white_noise_torque();
  const std::function<double(double)> dists[2] = {
      noise,
      [](double t) { return (t >= 2.0 && t < 8.0 && std::fmod(t - 2.0, 2.0) < 1.0) ? 1.0 : 0.0; }};
  const char* names[2] = {"white noise (0-4 s)", "1 N m steps of period 2 s (2-8 s)"};
  for (int s = 0; s < 2; ++s) {
    model::Simulator sim(model::preset("ist-rig"), {});
    ClosedLoopOptions co;
    co.duration_s = 12.0;
    co.disturbance_torque = dists[s];
    const ClosedLoopReport r = run_closed_loop(*d.controller, sim, co);
    double late = 0;
    for (Eigen::Index k = 0; k < r.log.rows(); ++k) {
      if (r.log(k, kLoopTime) >= 11.0)
        late = std::max(late, std::abs(r.log(k, kLoopTip) - r.log(k, kLoopTipRef)));
    }
    std::printf(
        "pf-imc (4.21, wd = 7) with %s: max error %.3g m, error after 11 s %.3g m, peak "
        "torque %.3g N m\n",
        names[s], r.peak_error_m, late, r.peak_torque_n_m);
    EXPECT_TRUE(r.log.allFinite());
    EXPECT_LT(r.peak_error_m, 0.2) << names[s];
    EXPECT_LT(late, 5e-3) << names[s];
  }
}

}  // namespace
}  // namespace flexid::control
