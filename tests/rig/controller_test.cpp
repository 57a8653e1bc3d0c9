// The rig's own controllers on the one controller interface (control::Controller): what they
// command against hand-computed values, and what they save against what load_controller reads.
#include "flexid/rig/controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "flexid/datasets/yaml_io.hpp"
#include "rig_test_support.hpp"

namespace flexid::rig {
namespace {

control::Measurement at(double t, double theta) {
  control::Measurement m;
  m.time_s = t;
  m.joint_angle_rad = theta;
  return m;
}

std::string saved(const control::Controller& c, const std::string& path) {
  datasets::YamlWriter w;
  control::YamlRecordWriter<datasets::YamlWriter> rec(w);
  c.save(rec);
  w.save(path, true);
  return path;
}

// tau = kp (theta0 + r(t) - theta) - kv v with v the 2 ms filtered difference written out:
// v_k = v_k-1 + Ts / (tau_f + Ts) (diff_k - v_k-1) (the rig's filter, model/joint_loop.hpp).
TEST(JointPdController, CommandsThePdOfTheOffsetReferenceWithTheRigsVelocityFilter) {
  const double ts = 1e-3, kp = 45.0, kv = 0.6, tau_f = 2e-3;
  const auto c = make_excitation_controller("joint-step:amplitude=0.01,kp=45,kv=0.6",
                                            ts);  // reference steps at t = 0
  auto ws = c->make_workspace();
  const double theta0 = 0.3;
  c->reset(at(0.0, theta0), *ws);
  EXPECT_DOUBLE_EQ(ws->joint_ref_rad, theta0);  // bumpless: the reference starts where the arm is
  EXPECT_TRUE(std::isnan(ws->tip_ref_m));
  double v = 0.0, last = theta0;
  const double angles[] = {0.3, 0.3004, 0.3011, 0.3020};
  for (int k = 0; k < 4; ++k) {
    const double theta = angles[k];
    const double u = c->update(at(k * ts, theta), *ws);
    v += ts / (tau_f + ts) * ((theta - last) / ts - v);
    last = theta;
    EXPECT_NEAR(u, kp * (theta0 + 0.01 - theta) - kv * v, 1e-9) << "tick " << k;
    EXPECT_DOUBLE_EQ(ws->joint_ref_rad, theta0 + 0.01);
  }
  const auto g = c->gains();
  EXPECT_DOUBLE_EQ(g.at("kp"), kp);
  EXPECT_DOUBLE_EQ(g.at("kv"), kv);
}

TEST(OpenLoopController, DelaysASignalThatIsNonzeroAtTheStartByOnePeriod) {
  const auto c = make_excitation_controller("step:amplitude=0.1", 1e-3);
  auto ws = c->make_workspace();
  c->reset(at(0.0, 0.0), *ws);
  EXPECT_EQ(c->update(at(0.0, 0.0), *ws), 0.0);  // a step at t = 0 would be a bump
  EXPECT_EQ(c->update(at(1e-3, 0.0), *ws), 0.1);
  EXPECT_TRUE(std::isnan(ws->joint_ref_rad));
  EXPECT_TRUE(std::isnan(ws->gamma_1));
}

// What save() writes, load_controller reads back into a controller that commands the same.
TEST(RigControllers, SaveAndLoadRoundTripToTheSameCommands) {
  const auto dir = test::scratch_dir("controller-files");
  for (const char* spec : {"joint-square:amplitude=0.02,period=0.1,kp=600,kv=8",
                           "prbs:amplitude=0.05,hold=0.004,bits=7"}) {
    const auto a = make_excitation_controller(spec, 1e-3);
    const auto b = load_controller(saved(*a, dir + "/c.yaml"), 1e-3);
    EXPECT_EQ(b->type(), a->type());
    EXPECT_EQ(b->description(), a->description());
    EXPECT_EQ(b->gains(), a->gains());
    auto wa = a->make_workspace(), wb = b->make_workspace();
    a->reset(at(0.0, 0.1), *wa);
    b->reset(at(0.0, 0.1), *wb);
    for (int k = 0; k < 300; ++k) {
      const control::Measurement m = at(k * 1e-3, 0.1 + 1e-4 * std::sin(0.05 * k));
      ASSERT_DOUBLE_EQ(b->update(m, *wb), a->update(m, *wa)) << spec << ", tick " << k;
    }
  }
}

TEST(RigControllers, AFileForAnotherPeriodIsRefusedNamingTheKey) {
  const auto dir = test::scratch_dir("controller-period");
  const auto a = make_excitation_controller("joint-step:amplitude=0.01", 1e-3);
  const std::string path = saved(*a, dir + "/pd.yaml");
  try {
    load_controller(path, 2e-3);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sample_period_s"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace flexid::rig
