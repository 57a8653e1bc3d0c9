// The 1 kHz loop never allocates (issue 6): counted, not assumed. malloc and friends are
// interposed for this test binary (flexid_test/allocation_counter.hpp) and counted on the
// calling thread only, which is the loop thread of run_loop. Set-up and tear-down allocate about
// the same in every run; a loop that allocated per tick would allocate 1500 times more in a run 1.5
// s longer. Eigen's heap goes through malloc too, so it is seen.
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <thread>
#include <utility>

#include "flexid/control/controller.hpp"
#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/rig/emulator.hpp"
#include "flexid/rig/loop.hpp"
#include "flexid/rig/sim_backend.hpp"
#include "flexid/rig/udp_backend.hpp"
#include "flexid_test/allocation_counter.hpp"
#include "flexid_test/param_name.hpp"
#include "rig_test_support.hpp"

namespace flexid::rig {
namespace {

// Allocations made by this thread while f runs.
template <class F>
long allocations_of(F&& f) {
  return ::flexid::test::allocations_of(std::forward<F>(f)).all;
}

TEST(AllocationCounter, SeesMallocNewAndEigen) {
  if (!::flexid::test::allocation_counting_available())
    GTEST_SKIP() << "malloc belongs to the sanitizer in this build";
  // volatile: the compiler may elide a malloc/free or new/delete pair it can see through.
  void* volatile p = nullptr;
  const long n = allocations_of([&] {
    p = std::malloc(16);
    std::free(p);
    p = new int(1);
    delete static_cast<int*>(p);
    Eigen::MatrixXd m = Eigen::MatrixXd::Random(40, 40);
    p = m.data();
  });
  EXPECT_GE(n, 3);
}

std::unique_ptr<control::Controller> designed(const std::string& type, const std::string& dir) {
  const model::LinearModel plant =
      model::FlexibleLinkModel(model::preset("ist-rig"), 1)
          .state_space({model::OutputChannel::kTip, model::OutputChannel::kHub,
                        model::OutputChannel::kGauge1, model::OutputChannel::kGauge2,
                        model::OutputChannel::kGauge3});
  std::shared_ptr<const control::Controller> c;
  if (type == "pf-imc") {
    control::ImcDesignOptions o;
    o.path.yf = -0.2;
    o.path.wd = 7.0;
    c = control::design_pf_imc(plant, o).controller;
  } else if (type == "pf-normal") {
    control::NormalFormDesignOptions o;
    o.task.tf_s = 1.0;
    o.task.yf = -0.2;
    c = control::design_pf_normal(plant, o).controller;
  } else {
    control::InversionDesignOptions o;
    o.task.tf_s = 1.0;
    o.task.yf = -0.2;
    o.joint_input = type == "inversion-joint";
    c = control::design_inversion(plant, o).controller;
  }
  datasets::YamlWriter w;
  control::YamlRecordWriter<datasets::YamlWriter> rec(w);
  c->save(rec);
  const std::string path = dir + "/" + type + ".yaml";
  w.save(path, true);
  return load_controller(path, 1e-3);
}

long loop_allocations(const std::string& controller, double duration_s) {
  const auto dir = test::scratch_dir("alloc-" + controller);
  SimBackendOptions so;
  so.realtime = false;
  SimBackend sim(so);
  // "udp": the same loop against the emulator on loopback (its thread is not counted).
  std::optional<Emulator> emulator;
  std::optional<UdpBackend> udp;
  std::atomic<bool> stop{false};
  std::thread server;
  if (controller == "udp") {
    // Protocol v2: the per-packet HMAC must not allocate either.
    emulator.emplace(test::secure_emulator());
    server = std::thread([&] { emulator->run(stop); });
    udp.emplace(test::udp_to(emulator->port()));
  }
  Backend& b = udp ? static_cast<Backend&>(*udp) : sim;
  std::unique_ptr<control::Controller> c =
      controller == "excitation" || controller == "udp"
          ? make_excitation_controller("prbs:amplitude=0.01,hold=0.01", 1e-3)
          : designed(controller, dir);
  LoopOptions o = test::quick_options(dir + "/run.csv", duration_s);
  o.live_rls = true;  // The estimator runs in the writer thread: it must not add to the loop's.
  RunReport r;
  if (udp) o.limits.sensor_timeout_periods = 200;  // A shared machine delays loopback packets.
  const long n = allocations_of([&] { r = run_loop(b, *c, o); });
  stop = true;
  if (server.joinable()) server.join();
  EXPECT_TRUE(r.clean) << r.stop_reason;
  return n;
}

class LoopAllocations : public ::testing::TestWithParam<std::string> {};

TEST_P(LoopAllocations, DoNotGrowWithTheNumberOfTicks) {
  if (!::flexid::test::allocation_counting_available())
    GTEST_SKIP() << "malloc belongs to the sanitizer in this build";
  const long short_run = loop_allocations(GetParam(), 0.5);
  const long long_run = loop_allocations(GetParam(), 2.0);
  EXPECT_GT(short_run, 0);  // Set-up allocates (log writer, ring, threads): the counter works.
  // Set-up and tear-down vary by a few allocations between runs (strings formatted from the
  // timing figures are short enough for the small-string buffer or not); one allocation per
  // tick would add 1500.
  EXPECT_LT(std::abs(long_run - short_run), 100)
      << "1500 more ticks allocated " << long_run - short_run << " more times on the loop thread";
}

INSTANTIATE_TEST_SUITE_P(Controllers, LoopAllocations,
                         ::testing::Values("excitation", "udp", "inversion", "inversion-joint",
                                           "pf-imc", "pf-normal"),
                         flexid::test::DashesToUnderscores());

}  // namespace
}  // namespace flexid::rig
