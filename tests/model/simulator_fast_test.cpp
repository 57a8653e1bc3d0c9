// IntegrationMethod::kExponential against the CVODES reference at tight tolerances, closed
// forms and invariants. The accuracy bounds asserted here are the ones documented in
// simulator.hpp and docs/simulator.md.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <functional>
#include <vector>

#include "energy_drift.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/model/simulator.hpp"

// Allocation counter: malloc (which operator new and Eigen's aligned_malloc call) is interposed
// in this test binary and forwards to glibc; it counts only while g_count_allocations is set.
// Not with sanitizers, which interpose malloc themselves.
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#define FLEXID_COUNT_ALLOCATIONS 1
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<long> g_allocations{0};
}  // namespace
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* malloc(std::size_t size) {
  if (g_count_allocations.load(std::memory_order_relaxed)) ++g_allocations;
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  if (g_count_allocations.load(std::memory_order_relaxed)) ++g_allocations;
  return __libc_calloc(count, size);
}
void* realloc(void* p, std::size_t size) {
  if (g_count_allocations.load(std::memory_order_relaxed)) ++g_allocations;
  return __libc_realloc(p, size);
}
}
#endif

namespace flexid::model {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

SimulatorOptions fast_options(int elements) {
  SimulatorOptions o;
  o.elements = elements;
  o.method = IntegrationMethod::kExponential;
  return o;
}

// The reference: CVODES Adams at tolerances 1000 times tighter than the default (Adams at
// these tolerances is accuracy-limited, not stability-limited, also for N = 4).
SimulatorOptions reference_options(int elements) {
  SimulatorOptions o;
  o.elements = elements;
  o.method = IntegrationMethod::kAdams;
  o.relative_tolerance = 1e-11;
  o.absolute_tolerance = 1e-14;
  return o;
}

struct Trace {
  std::vector<VectorXd> y;           // [q; q'] after each sample
  std::vector<double> switch_times;  // last friction switch of each sample that had one
  int switches = 0;
  long substeps = 0;
};

Trace run(const PhysicalParams& p, const SimulatorOptions& o,
          const std::function<double(int)>& input, int samples, const SimState& s0 = {}) {
  Simulator sim(p, o);
  sim.reset(s0);
  Trace t;
  t.y.reserve(samples);
  for (int k = 0; k < samples; ++k) {
    const SimStep s = sim.step(input(k));
    t.switches += s.friction_switches;
    t.substeps += s.integrator_steps;
    if (s.friction_switches > 0) t.switch_times.push_back(s.last_friction_switch_time_s);
    VectorXd y(2 * sim.link().dofs());
    y << sim.state().q, sim.state().qdot;
    t.y.push_back(y);
  }
  return t;
}

// max over samples and state components of |fast - ref| / (range of that component in ref).
double worst_relative_error(const Trace& fast, const Trace& ref) {
  const int ny = static_cast<int>(ref.y.front().size());
  VectorXd lo = ref.y.front(), hi = ref.y.front();
  for (const auto& y : ref.y) {
    lo = lo.cwiseMin(y);
    hi = hi.cwiseMax(y);
  }
  double worst = 0.0;
  for (std::size_t k = 0; k < ref.y.size(); ++k) {
    for (int i = 0; i < ny; ++i) {
      worst = std::max(worst, std::abs(fast.y[k](i) - ref.y[k](i)) / (hi(i) - lo(i)));
    }
  }
  return worst;
}

double prbs_input(int k) {
  // 16-bit maximal LFSR, 20 ms clock, +-0.02 N m (an identification experiment).
  static thread_local std::uint32_t lfsr = 0xACE1u;
  static thread_local double u = 0.02;
  if (k == 0) lfsr = 0xACE1u;
  if (k % 20 == 0) {
    const std::uint32_t bit = ((lfsr >> 0) ^ (lfsr >> 2) ^ (lfsr >> 3) ^ (lfsr >> 5)) & 1u;
    lfsr = (lfsr >> 1) | (bit << 15);
    u = (lfsr & 1u) ? 0.02 : -0.02;
  }
  return u;
}

TEST(SimulatorFast, MatchesCvodesOnTorqueStepWithinOneTenthPpmOfRange) {
  const PhysicalParams p = preset("ist-rig");
  for (int elements : {1, 2, 4}) {
    auto u = [](int) { return 0.05; };
    const Trace fast = run(p, fast_options(elements), u, 1000);
    const Trace ref = run(p, reference_options(elements), u, 1000);
    EXPECT_LT(worst_relative_error(fast, ref), 1e-7) << "elements " << elements;
  }
}

TEST(SimulatorFast, MatchesCvodesOnPrbsWithinOneTenthPpmOfRange) {
  const PhysicalParams p = preset("ist-rig");
  for (int elements : {1, 2, 4}) {
    const Trace fast = run(p, fast_options(elements), prbs_input, 2000);
    const Trace ref = run(p, reference_options(elements), prbs_input, 2000);
    EXPECT_LT(worst_relative_error(fast, ref), 1e-7) << "elements " << elements;
  }
}

// The seed's step experiment samples at 0.5 ms (sec. 4.3): the transitions are per period.
TEST(SimulatorFast, MatchesCvodesAtHalfMillisecondSampling) {
  const PhysicalParams p = preset("ist-rig");
  SimulatorOptions fast = fast_options(2), ref = reference_options(2);
  fast.sample_period_s = ref.sample_period_s = 5e-4;
  auto u = [](int k) { return k < 200 ? 0.0 : -0.06; };
  EXPECT_LT(worst_relative_error(run(p, fast, u, 2800), run(p, ref, u, 2800)), 1e-7);
}

// A hub spun up and reversed by a sinusoid against strong joint friction: slip, stop, stick,
// break away, reverse. The switch times agree with CVODES's root finding.
TEST(SimulatorFast, SpinUpWithStickSlipMatchesCvodesStatesAndSwitchTimes) {
  PhysicalParams p = preset("ist-rig");
  p.joint_coulomb_friction_n_m = 0.02;
  p.joint_static_friction_n_m = 0.025;
  auto u = [](int k) { return 0.06 * std::sin(2.0 * M_PI * 1.0 * k * 1e-3); };
  for (int elements : {1, 2, 4}) {
    const Trace fast = run(p, fast_options(elements), u, 2000);
    const Trace ref = run(p, reference_options(elements), u, 2000);
    ASSERT_GE(ref.switches, 4) << "the case must exercise stick and slip";
    ASSERT_EQ(fast.switches, ref.switches) << "elements " << elements;
    ASSERT_EQ(fast.switch_times.size(), ref.switch_times.size());
    double worst_dt = 0.0;
    for (std::size_t i = 0; i < ref.switch_times.size(); ++i) {
      worst_dt = std::max(worst_dt, std::abs(fast.switch_times[i] - ref.switch_times[i]));
    }
    EXPECT_LT(worst_dt, 1e-9) << "elements " << elements;
    EXPECT_LT(worst_relative_error(fast, ref), 1e-7) << "elements " << elements;
  }
}

TEST(SimulatorFast, EnergyDriftBelowOnePpmOverTenSecondsWithoutDampingFrictionOrTorque) {
  for (int elements : {1, 2, 4}) {
    const test::EnergyDrift d = test::energy_drift_of_a_spinning_release(fast_options(elements));
    EXPECT_LT(d.worst_relative, 1e-6) << "elements " << elements;
    EXPECT_GT(std::abs(d.final_hub_angle_rad), 20.0);  // it really did spin
  }
}

// nonlinear = false: the ZOH transition is the exact discretization. Against CVODES at tight
// tolerances and, for N = 1 where its unbalanced matrix exponential is accurate, against c2d.
// (For N = 4, c2d of the model deviates from both by 2e-8 relative: A = [[0, I], [-M^-1 K, .]]
// has a norm ~ omega_max^2 there; the fast path takes its exponentials in scaled coordinates.)
TEST(SimulatorFast, LinearModelIsTheExactZohDiscretization) {
  PhysicalParams p = preset("ist-rig");
  p.joint_coulomb_friction_n_m = 0.0;
  p.joint_static_friction_n_m = 0.0;
  for (int elements : {1, 2, 4}) {
    SimulatorOptions o = fast_options(elements);
    o.nonlinear = false;
    SimulatorOptions r = reference_options(elements);
    r.nonlinear = false;
    Simulator sim(p, o), ref(p, r);
    const LinearModel d = c2d(sim.link().state_space({OutputChannel::kTip}), o.sample_period_s);
    VectorXd x = VectorXd::Zero(d.states());
    double worst_ref = 0.0, worst_c2d = 0.0, scale = 0.0;
    for (int k = 0; k < 2000; ++k) {
      const double u = (k / 50) % 2 ? -0.05 : 0.08;
      EXPECT_EQ(sim.step(u).integrator_steps, 1);
      ref.step(u);
      x = d.a() * x + d.b() * u;
      worst_ref =
          std::max(worst_ref, std::abs(sim.tip_displacement_m() - ref.tip_displacement_m()));
      worst_c2d = std::max(worst_c2d, std::abs(sim.tip_displacement_m() - (d.c() * x)(0)));
      scale = std::max(scale, std::abs(ref.tip_displacement_m()));
    }
    EXPECT_LT(worst_ref, 1e-10 * scale) << "elements " << elements;
    if (elements == 1) EXPECT_LT(worst_c2d, 1e-10 * scale);
  }
}

// Rigid limit (stiff, heavily damped beam): the coasting hub stops at
// t = J/b ln(1 + b w0 / Fc) and sticks; the switch time matches CVODES's root.
TEST(SimulatorFast, CoastingHubStopsAtCvodesRootTimeAndSticks) {
  PhysicalParams p = preset("ist");
  p.youngs_modulus_pa *= 1e4;
  p.damping_model = DampingModel::kModal;
  p.modal_damping_ratios = {0.3};
  const double fc = 0.01, b = 0.005, w0 = 2.0;
  p.joint_coulomb_friction_n_m = fc;
  p.joint_static_friction_n_m = 0.012;
  p.joint_viscous_friction_n_m_s_per_rad = b;
  VectorXd q = VectorXd::Zero(3), qd = VectorXd::Zero(3);
  qd(0) = w0;
  const SimState s0{q, qd, 0.0};
  auto zero = [](int) { return 0.0; };
  const Trace fast = run(p, fast_options(1), zero, 2000, s0);
  const Trace ref = run(p, reference_options(1), zero, 2000, s0);
  ASSERT_EQ(fast.switches, 1);
  ASSERT_EQ(ref.switches, 1);
  const double j = p.rigid_inertia_kg_m2();
  const double t_stop = j / b * std::log(1.0 + b * w0 / fc);
  EXPECT_NEAR(fast.switch_times[0], ref.switch_times[0], 1e-9);
  EXPECT_NEAR(fast.switch_times[0], t_stop, 1e-4 * t_stop);  // rigid limit of a stiff beam
  EXPECT_EQ(fast.y.back()(3), 0.0);                          // theta' held at exactly 0
}

TEST(SimulatorFast, HubStaysExactlyStillBelowBreakawayAndMovesAbove) {
  Simulator sim(preset("ist-rig"), fast_options(2));  // Coulomb 5e-3, stiction 6e-3 N m
  for (int k = 0; k < 500; ++k) {
    const SimStep s = sim.step(5.5e-3);
    ASSERT_TRUE(s.stuck);
    ASSERT_EQ(sim.hub_angle_rad(), 0.0);
    ASSERT_NEAR(s.friction_torque_n_m, -5.5e-3, 1e-12);
  }
  const SimStep s = sim.step(6.5e-3);
  EXPECT_FALSE(s.stuck);
  for (int k = 0; k < 100; ++k) sim.step(6.5e-3);
  EXPECT_GT(sim.hub_angle_rad(), 0.0);
}

TEST(SimulatorFast, AccelerationAndFrictionAgreeWithTheEquationsOfMotion) {
  Simulator sim(preset("ist-rig"), fast_options(2));
  for (int k = 0; k < 300; ++k) sim.step(0.05);
  const int n = sim.link().dofs();
  VectorXd y(2 * n);
  y << sim.state().q, sim.state().qdot;
  const VectorXd f = sim.rhs(y, 0.05);
  EXPECT_LT((sim.acceleration() - f.tail(n)).norm(), 1e-12 * f.tail(n).norm());
}

TEST(SimulatorFast, ValidityWatchStillStopsLargeDeflection) {
  Simulator sim(preset("ist"), fast_options(1));
  bool thrown = false;
  for (int k = 0; k < 2000 && !thrown; ++k) {
    try {
      sim.step(2.0);
    } catch (const ValidityError& e) {
      thrown = true;
      EXPECT_NE(std::string(e.what()).find("tip deflection"), std::string::npos) << e.what();
      EXPECT_LE(std::abs(sim.tip_deflection_m()), 0.1 * sim.params().beam_length_m);
    }
  }
  EXPECT_TRUE(thrown);
  sim.reset();
  EXPECT_NO_THROW(sim.step(0.01));
}

TEST(SimulatorFast, OtherElementCountsUseTheDynamicKernelWithTheSameAccuracy) {
  const PhysicalParams p = preset("ist-rig");
  const Trace fast = run(p, fast_options(3), prbs_input, 500);
  const Trace ref = run(p, reference_options(3), prbs_input, 500);
  EXPECT_LT(worst_relative_error(fast, ref), 1e-7);
}

// The commands' default integrator (model::kDefaultIntegrator) must meet this check at the
// element counts users simulate: 8 is the elements test's rig (tests/cli/elements_test.cpp).
TEST(SimulatorFast, EightElementsMatchCvodesOnPrbsWithinOneTenthPpmOfRange) {
  const PhysicalParams p = preset("ist-rig");
  const Trace fast = run(p, fast_options(8), prbs_input, 1000);
  SimulatorOptions ro = reference_options(8);
  ro.method = IntegrationMethod::kBdf;  // 8 elements are stiff (top mode ~1e5 rad/s)
  const Trace ref = run(p, ro, prbs_input, 1000);
  EXPECT_LT(worst_relative_error(fast, ref), 1e-7);
}

TEST(SimulatorFast, SameInputsGiveBitIdenticalTrajectories) {
  PhysicalParams p = preset("ist-rig");
  Simulator a(p, fast_options(4)), b(p, fast_options(4));
  for (int k = 0; k < 500; ++k) {
    const double u = 0.02 * std::sin(0.05 * k) + (k % 37 == 0 ? 0.01 : 0.0);
    a.step(u);
    b.step(u);
  }
  EXPECT_EQ(a.state().q, b.state().q);
  EXPECT_EQ(a.state().qdot, b.state().qdot);
}

TEST(SimulatorFast, RejectsBadOptionsNamingThem) {
  SimulatorOptions o = fast_options(1);
  o.exponential_max_level = 40;
  try {
    Simulator sim(preset("ist"), o);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("exponential_max_level"), std::string::npos);
  }
  o = fast_options(1);
  o.exponential_relative_tolerance = 0.0;
  EXPECT_THROW(Simulator(preset("ist"), o), std::invalid_argument);
}

#ifdef FLEXID_COUNT_ALLOCATIONS
TEST(SimulatorFast, StepDoesNotAllocate) {
  PhysicalParams p = preset("ist-rig");
  p.joint_coulomb_friction_n_m = 0.02;
  p.joint_static_friction_n_m = 0.025;
  for (int elements : {1, 2, 3, 4}) {
    Simulator sim(p, fast_options(elements));
    sim.step(0.0);
    long switches = 0;
    g_allocations = 0;
    g_count_allocations = true;
    for (int k = 0; k < 3000; ++k) {
      // Slip, stick, break-away and reversals, and input changes every sample.
      switches +=
          sim.step(0.06 * std::sin(2.0 * M_PI * k * 1e-3) + prbs_input(k) * 0.1).friction_switches;
    }
    g_count_allocations = false;
    EXPECT_EQ(g_allocations.load(), 0) << "elements " << elements;
    EXPECT_GT(switches, 4);
  }
}
#endif

}  // namespace
}  // namespace flexid::model
