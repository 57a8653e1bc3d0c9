// Time to design each controller from a model (target < 1 ms each, issue 5).
#include <benchmark/benchmark.h>

#include "flexid/control/designs.hpp"
#include "flexid/control/normal_form.hpp"
#include "flexid/control/riccati.hpp"
#include "flexid/control/stable_inversion.hpp"
#include "flexid/model/flexible_link.hpp"

namespace {

using namespace flexid;

model::LinearModel ist() {
  using model::OutputChannel;
  return model::FlexibleLinkModel(model::preset("ist"), 1)
      .state_space({OutputChannel::kTip, OutputChannel::kHub, OutputChannel::kGauge1,
                    OutputChannel::kGauge2, OutputChannel::kGauge3});
}

void BM_InversionPlan(benchmark::State& s) {
  const model::TransferFunction tf = ist().transfer_function(0, 0);
  control::InversionTask t;
  t.tf_s = 2.7;
  t.yf = -0.35;
  for (auto _ : s) benchmark::DoNotOptimize(control::plan_stable_inversion(tf, t));
}
BENCHMARK(BM_InversionPlan)->Unit(benchmark::kMicrosecond);

void BM_InversionDesignWithTables(benchmark::State& s) {
  const model::LinearModel g = ist();
  control::InversionDesignOptions o;
  o.task.tf_s = 2.7;
  o.task.yf = -0.35;
  for (auto _ : s) benchmark::DoNotOptimize(control::design_inversion(g, o));
}
BENCHMARK(BM_InversionDesignWithTables)->Unit(benchmark::kMicrosecond);

const std::vector<model::OutputChannel> kAllOutputs = {
    model::OutputChannel::kTip, model::OutputChannel::kHub, model::OutputChannel::kGauge1,
    model::OutputChannel::kGauge2, model::OutputChannel::kGauge3};

// What `flexid model --elements 32` computes (issue 13, target < 50 ms): the FE matrices, the
// modal realization and the tip's poles and zeros.
void BM_ModelThirtyTwoElementsPolesAndZeros(benchmark::State& s) {
  for (auto _ : s) {
    const model::FlexibleLinkModel link(model::preset("ist"), 32);
    const model::LinearModel m = link.modal_state_space({model::OutputChannel::kTip}).model;
    benchmark::DoNotOptimize(m.poles());
    benchmark::DoNotOptimize(m.zeros());
  }
}
BENCHMARK(BM_ModelThirtyTwoElementsPolesAndZeros)->Unit(benchmark::kMillisecond);

// A design on an 8-element model's K lowest modes (argument K): FE model, modal truncation,
// stable-inversion plan and tables. K = 2: the issue-13 target (< 50 ms). K = 7 (every mode of
// 8 elements below pi / T): the transfer-function form's conditions are dependent, so the plan is
// made in special coordinates with the fastest unstable zeros replaced by end pins (several
// attempts), on Bernstein control points.
void BM_InversionDesignEightElements(benchmark::State& s) {
  control::InversionDesignOptions o;
  o.task.tf_s = 2.7;
  o.task.yf = -0.35;
  const int modes = static_cast<int>(s.range(0));
  for (auto _ : s) {
    const model::FlexibleLinkModel link(model::preset("ist-rig"), 8);
    const model::LinearModel g = link.modal_state_space(kAllOutputs, modes).model;
    benchmark::DoNotOptimize(control::design_inversion(g, o));
  }
}
BENCHMARK(BM_InversionDesignEightElements)->Arg(2)->Arg(7)->Unit(benchmark::kMillisecond);

void BM_PlannedTrajectoryClosedForm(benchmark::State& s) {
  const model::LinearModel g = ist();
  control::InversionTask t;
  t.tf_s = 2.7;
  t.yf = -0.35;
  const control::InversionPlan plan = control::plan_stable_inversion(g, t, 0, 0);
  for (auto _ : s) benchmark::DoNotOptimize(control::planned_trajectory(plan, g, 1e-3, 3700));
}
BENCHMARK(BM_PlannedTrajectoryClosedForm)->Unit(benchmark::kMicrosecond);

void BM_PfNormalDesign(benchmark::State& s) {
  const model::LinearModel g = ist();
  control::NormalFormDesignOptions o;
  o.task.tf_s = 2.7;
  o.task.yf = -0.35;
  for (auto _ : s) benchmark::DoNotOptimize(control::design_pf_normal(g, o));
}
BENCHMARK(BM_PfNormalDesign)->Unit(benchmark::kMicrosecond);

void BM_PfNormalUpdate(benchmark::State& s) {
  const model::LinearModel g = ist();
  control::NormalFormDesignOptions o;
  o.task.tf_s = 2.7;
  o.task.yf = -0.35;
  const control::NormalFormDesign d = control::design_pf_normal(g, o);
  auto ws = d.controller->make_workspace();
  control::Measurement m;
  d.controller->reset(m, *ws);
  long k = 0;
  for (auto _ : s) {
    m.time_s = 1e-3 * static_cast<double>(k % 3000);
    m.joint_angle_rad = 1e-3 * static_cast<double>(k % 7);
    benchmark::DoNotOptimize(d.controller->update(m, *ws));
    if (++k % 3000 == 0) d.controller->reset(m, *ws);
  }
}
BENCHMARK(BM_PfNormalUpdate)->Unit(benchmark::kNanosecond);

void BM_Lqr(benchmark::State& s) {
  const model::LinearModel g = ist();
  const Eigen::MatrixXd c = g.c().row(0);
  for (auto _ : s)
    benchmark::DoNotOptimize(
        control::lqr(g.a(), g.b(), 100 * c.transpose() * c, Eigen::MatrixXd::Constant(1, 1, 1e-3)));
}
BENCHMARK(BM_Lqr)->Unit(benchmark::kMicrosecond);

void BM_PfImcDesign(benchmark::State& s) {
  const model::LinearModel g = ist();
  control::ImcDesignOptions o;
  o.path.kind = control::PathKind::kArc;
  for (auto _ : s) benchmark::DoNotOptimize(control::design_pf_imc(g, o));
}
BENCHMARK(BM_PfImcDesign)->Unit(benchmark::kMicrosecond);

void BM_SpecialCoordinateBasis(benchmark::State& s) {
  const model::LinearModel g = ist().select({0}, {0});
  for (auto _ : s) benchmark::DoNotOptimize(control::special_coordinate_basis(g));
}
BENCHMARK(BM_SpecialCoordinateBasis)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
