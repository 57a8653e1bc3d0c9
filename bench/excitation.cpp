// Multisine design (datasets/excitation.hpp: Schroeder phases, the crest-factor design by
// iterative clipping, the peak by one inverse FFT) and the uncertainty of a stable-inversion plan
// (studies/design_uncertainty.hpp: designs on models drawn from an identified covariance).
#include "flexid/datasets/excitation.hpp"

#include <benchmark/benchmark.h>

#include <string>

#include "flexid/model/flexible_link.hpp"
#include "flexid/studies/design_uncertainty.hpp"

namespace {

using namespace flexid;

std::string multisine(int lines, const char* phases) {
  // f0 = 0.1 Hz, `lines` consecutive harmonics.
  return "multisine:amplitude=0.02,f0=0.1,f1=" + std::to_string(0.1 * lines) +
         ",count=" + std::to_string(lines) + ",spacing=linear,phases=" + phases;
}

void BM_MultisineSchroeder(benchmark::State& s) {
  const std::string spec = multisine(static_cast<int>(s.range(0)), "schroeder");
  for (auto _ : s) benchmark::DoNotOptimize(datasets::Excitation::parse(spec));
}
BENCHMARK(BM_MultisineSchroeder)->Arg(80)->Arg(1000)->Unit(benchmark::kMillisecond);

void BM_MultisineCrestDesign(benchmark::State& s) {
  const std::string spec = multisine(static_cast<int>(s.range(0)), "crest");
  for (auto _ : s) benchmark::DoNotOptimize(datasets::Excitation::parse(spec));
}
BENCHMARK(BM_MultisineCrestDesign)->Arg(80)->Arg(1000)->Unit(benchmark::kMillisecond);

// The ist preset's torque -> tip model at 1 ms as a polynomial model, numerator coefficients
// with relative deviation 1e-6 (tests/studies/design_uncertainty_test.cpp's fixture).
datasets::ModelFile tip_model() {
  const model::LinearModel g = model::c2d(
      model::FlexibleLinkModel(model::preset("ist"), 1).state_space({model::OutputChannel::kTip}),
      1e-3);
  const model::TransferFunction tf = g.transfer_function();
  model::PolynomialModel p;
  p.a = tf.den / tf.den(0);
  p.b = tf.num / tf.den(0);
  p.b(0) = 0.0;
  p.nk = 1;
  p.sample_period_s = 1e-3;
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kPolynomial;
  f.inputs = {"torque_Nm"};
  f.outputs = {"tip_m"};
  f.sample_period_s = 1e-3;
  f.polynomial = p;
  f.estimate.names = p.parameter_names();
  f.estimate.values = p.parameters();
  f.estimate.standard_deviations = Eigen::VectorXd::Zero(p.parameter_count());
  for (int k = p.na(); k < p.na() + p.nb(); ++k) {
    f.estimate.standard_deviations(k) = 1e-6 * std::abs(f.estimate.values(k));
  }
  return f;
}

void BM_DesignUncertainty(benchmark::State& s) {
  const datasets::ModelFile f = tip_model();
  studies::DesignTask t;
  t.yf = 0.1;
  t.tf = 1.0;
  t.kp = t.kv = 0.0;
  studies::DesignUncertaintyOptions o;
  o.samples = static_cast<int>(s.range(0));
  for (auto _ : s) benchmark::DoNotOptimize(studies::design_uncertainty(f, "tip", t, o));
}
BENCHMARK(BM_DesignUncertainty)->Arg(200)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
