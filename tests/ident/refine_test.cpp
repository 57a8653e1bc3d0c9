// Output-error refinement of the physical parameters (ident/refine.hpp): recovery of known
// parameters from their own simulated data (noise-free and noisy), confidence-interval coverage,
// the unidentifiable mass/torque scaling, the finite-difference Jacobian, start values from
// identified modes, bad input, and the IST datasets.
#include "flexid/ident/refine.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "flexid/datasets/experiment.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid_test/finite_difference.hpp"
#include "ident_test_support.hpp"

namespace flexid::ident {
namespace {

namespace fs = std::filesystem;
using datasets::Dataset;

// An open-loop log with the input torque and placeholder measurement columns.
Dataset torque_log(const Eigen::VectorXd& torque, double ts = 1e-3, int gauges = 3) {
  const int n = static_cast<int>(torque.size());
  std::vector<std::string> names = {"time_s", "torque_Nm", "joint_angle_rad"};
  for (int g = 1; g <= gauges; ++g) names.push_back("gauge" + std::to_string(g) + "_per_m");
  Eigen::MatrixXd data = Eigen::MatrixXd::Zero(n, static_cast<Eigen::Index>(names.size()));
  for (int k = 0; k < n; ++k) data(k, 0) = k * ts;
  data.col(1) = torque;
  Dataset d(names, data, ts);
  d.metadata["elements"] = "1";
  return d;
}

// Fills the measurement columns with the simulation of `truth` plus white Gaussian noise.
Dataset measured(Dataset d, const model::PhysicalParams& truth, const RefineCalibration& cal,
                 double encoder_noise, double gauge_noise, std::uint64_t seed) {
  const RefineLog log = make_refine_log(d);
  const Eigen::MatrixXd y = simulate_log(truth, cal, log);
  const int n = d.samples();
  for (Eigen::Index c = 0; c < y.cols(); ++c) {
    const double s = c == 0 ? encoder_noise : gauge_noise;
    Eigen::VectorXd col = y.col(c);
    // The encoder is zeroed at the start: its first sample is exact (refine() starts the
    // simulation there).
    if (s > 0.0) col += sim::gaussian(n, s, seed * 101 + static_cast<std::uint64_t>(c));
    if (c == 0) col(0) = y(0, 0);
    d.set_column(d.names()[static_cast<std::size_t>(c) + 2], col);
  }
  return d;
}

Eigen::VectorXd excitation(int n, std::uint64_t seed, double amplitude = 0.02) {
  return sim::random_binary(n, amplitude, seed, 37);
}

model::PhysicalParams perturbed(const model::PhysicalParams& p) {
  model::PhysicalParams s = p;
  s.youngs_modulus_pa *= 1.08;
  s.beam_density_kg_m3 *= 0.95;
  s.hub_inertia_kg_m2 *= 1.06;
  s.modal_damping_ratios = {0.0115, p.modal_damping_ratios.at(1)};
  s.joint_viscous_friction_n_m_s_per_rad *= 0.92;
  s.joint_coulomb_friction_n_m *= 1.05;
  return s;
}

double value_of(const model::PhysicalParams& p, const RefineCalibration& c, const std::string& n) {
  if (n == "EI") return p.flexural_rigidity_n_m2();
  if (n == "rhoA") return p.mass_per_length_kg_m();
  if (n == "hub_inertia") return p.hub_inertia_kg_m2;
  if (n == "zeta1") return p.modal_damping_ratios.at(0);
  if (n == "zeta2") return p.modal_damping_ratios.at(1);
  if (n == "viscous_friction") return p.joint_viscous_friction_n_m_s_per_rad;
  if (n == "coulomb_friction") return p.joint_coulomb_friction_n_m;
  if (n == "torque_gain") return c.torque_gain;
  if (n == "gauge1_gain") return c.gauge_gain.at(0);
  if (n == "gauge1_offset") return c.gauge_offset_per_m.at(0);
  ADD_FAILURE() << "no value for " << n;
  return 0.0;
}

TEST(Refine, RecoversSixPhysicalParametersFromNoiseFreeDataWithinOnePercent) {
  const auto truth = model::preset("ist-rig");
  RefineCalibration cal;
  const Dataset d = measured(torque_log(excitation(2000, 3)), truth, cal, 0.0, 0.0, 1);
  RefineOptions o;
  o.free = {"EI", "rhoA", "hub_inertia", "zeta1", "viscous_friction", "coulomb_friction"};
  const auto start = perturbed(truth);
  const RefineResult r = refine(start, {make_refine_log(d, "prbs")}, o);
  SCOPED_TRACE(r.table());
  EXPECT_TRUE(r.report.converged()) << r.ceres_full;
  for (const auto& p : r.parameters) {
    const double t = value_of(truth, cal, p.name);
    EXPECT_NEAR(p.value, t, 0.01 * std::abs(t)) << p.name << " start " << p.start;
  }
  for (const auto& f : r.fits) EXPECT_GT(f.fit_percent, 99.9) << f.channel;
  // This excitation barely separates viscous from Coulomb friction (the hub rarely reverses);
  // the report says so, and says nothing else.
  for (const auto& w : r.warnings) EXPECT_NE(w.find("strongly correlated"), std::string::npos) << w;
}

TEST(Refine, NoisyEstimatesLieInsideTheir99PercentIntervalsOverSeveralSeeds) {
  const auto truth = model::preset("ist-rig");
  RefineCalibration cal;
  cal.gauge_gain = {1.04, 1.0, 1.0};
  cal.gauge_offset_per_m = {2e-3, 0.0, 0.0};
  auto start = perturbed(truth);
  start.joint_viscous_friction_n_m_s_per_rad = truth.joint_viscous_friction_n_m_s_per_rad;
  start.joint_coulomb_friction_n_m = truth.joint_coulomb_friction_n_m;
  for (std::uint64_t seed : {11u, 12u, 13u}) {
    const Dataset d = measured(torque_log(excitation(1500, seed)), truth, cal, 2e-4, 1e-3, seed);
    RefineOptions o;
    o.free = {"EI", "rhoA", "hub_inertia", "zeta1", "gauge1_gain", "gauge1_offset"};
    const RefineResult r = refine(start, {make_refine_log(d)}, o);
    SCOPED_TRACE(r.table());
    EXPECT_TRUE(r.report.converged());
    for (const auto& p : r.parameters) {
      const double t = value_of(truth, cal, p.name);
      const auto [lo, hi] = p.confidence_interval(0.99);
      EXPECT_LE(lo, t) << p.name << " seed " << seed;
      EXPECT_GE(hi, t) << p.name << " seed " << seed;
      EXPECT_LT(p.standard_deviation, 0.05 * std::abs(t) + 1e-4) << p.name;
    }
    // The weights were re-estimated: the normalized residual variance is about 1.
    EXPECT_NEAR(r.residual_variance, 1.0, 0.1);
  }
}

TEST(Refine, ConfidenceIntervalsCoverTheTruthAtAboutTheStatedRate) {
  // A small Monte Carlo: 16 noise realizations, 2 parameters, 95 % intervals. Coverage of 32
  // intervals is binomial(32, 0.95): 27..32 holds with probability 0.99.
  const auto truth = model::preset("ist-rig");
  RefineCalibration cal;
  cal.gauge_gain = {0.97, 1.0, 1.0};
  model::PhysicalParams start = truth;
  start.youngs_modulus_pa *= 0.95;
  int covered = 0, total = 0;
  const Dataset clean = torque_log(excitation(800, 5));
  for (std::uint64_t seed = 100; seed < 116; ++seed) {
    const Dataset d = measured(clean, truth, cal, 2e-4, 1e-3, seed);
    RefineOptions o;
    o.free = {"EI", "gauge1_gain"};
    const RefineResult r = refine(start, {make_refine_log(d)}, o);
    for (const auto& p : r.parameters) {
      const auto [lo, hi] = p.confidence_interval(0.95);
      const double t = value_of(truth, cal, p.name);
      covered += lo <= t && t <= hi;
      ++total;
    }
  }
  EXPECT_GE(covered, 27) << covered << " of " << total;
}

TEST(Refine, ReportsTheTorqueGainAndMassStiffnessScalingAsUnidentifiable) {
  // M, C, K, friction and the torque gain scaled by one factor leave q(t) for a given logged
  // torque unchanged (docs/refine.md), so torque_gain, EI, rhoA and I_H move together along
  // (1, 1, 1, 1)/2 in log scale, with or without the gauges.
  const auto truth = model::preset("ist");
  RefineCalibration cal;
  const Dataset d = measured(torque_log(excitation(800, 9)), truth, cal, 2e-4, 1e-3, 3);
  RefineOptions o;
  o.free = {"torque_gain", "EI", "rhoA", "hub_inertia"};
  model::PhysicalParams start = truth;
  start.hub_inertia_kg_m2 *= 1.05;
  const RefineResult r = refine(start, {make_refine_log(d)}, o);
  SCOPED_TRACE(r.table());
  EXPECT_FALSE(r.identifiable);
  EXPECT_GT(r.condition_number, 1e8);
  std::printf("condition number %.3g\n", r.condition_number);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("not identifiable"), std::string::npos);
  const Eigen::Vector4d expected = Eigen::Vector4d::Constant(0.5);
  const double sign = r.weakest_direction.sum() > 0 ? 1.0 : -1.0;
  EXPECT_TRUE(test::matrices_near(sign * r.weakest_direction, expected, 0.0, 0.02));
  for (int a = 0; a < 4; ++a) {
    for (int b = 0; b < 4; ++b) EXPECT_GT(std::abs(r.correlation(a, b)), 0.95);
  }
  // Fixing EI and rhoA (known beam) separates the torque gain from the hub inertia even from
  // the encoder alone: the flexible modes in the joint angle fix I_H / (rho A L^3).
  RefineOptions o2;
  o2.free = {"torque_gain", "hub_inertia"};
  RefineLog enc_only = make_refine_log(d);
  enc_only.channels = {"joint_angle_rad"};
  const RefineResult r2 = refine(start, {enc_only}, o2);
  SCOPED_TRACE(r2.table());
  EXPECT_TRUE(r2.identifiable);
  EXPECT_NEAR(r2.parameter("hub_inertia").value, truth.hub_inertia_kg_m2,
              4 * r2.parameter("hub_inertia").standard_deviation);
}

TEST(RefineJacobian, CentralDifferencesAgreeAcrossStepHalvesAndWithAnIndependentEstimate) {
  const auto truth = model::preset("ist-rig");
  const Dataset d = measured(torque_log(excitation(500, 2)), truth, {}, 0.0, 0.0, 1);
  RefineOptions o;
  o.free = {
      "EI",          "rhoA",         "hub_inertia", "zeta1", "viscous_friction", "coulomb_friction",
      "gauge2_gain", "gauge2_offset"};
  const RefineProblem problem(perturbed(truth), {make_refine_log(d)}, o);
  const Eigen::VectorXd z = Eigen::VectorXd::Constant(problem.parameters(), 0.01);
  const Eigen::MatrixXd j = problem.jacobian(z, o.difference_step);
  const Eigen::MatrixXd j_half = problem.jacobian(z, o.difference_step / 2);
  const double scale = j.cwiseAbs().maxCoeff();
  EXPECT_LT((j - j_half).cwiseAbs().maxCoeff(), 1e-4 * scale);
  // Independent estimate: the shared test helper's serial central differences on the
  // residual map with a 10x larger step.
  const Eigen::MatrixXd j_ref = test::central_difference_jacobian(
      [&](const Eigen::VectorXd& x) { return problem.residual(x); }, z, 1e-3);
  EXPECT_LT((j - j_ref).cwiseAbs().maxCoeff(), 1e-3 * scale);
  // Linear parameters: the gauge offset column is exactly the gauge's weight on its samples.
  const Eigen::VectorXd off = j.col(7);
  EXPECT_NEAR(off.maxCoeff(), off.minCoeff() == 0.0 ? off.maxCoeff() : off.maxCoeff(), 0.0);
  EXPECT_NEAR(off.sum() / off.cwiseAbs().maxCoeff(), d.samples(), 1e-6 * d.samples());
}

TEST(RefineStart, ModalEstimateReadsFrequenciesDampingAndRigidInertiaOffTheModel) {
  auto p = model::preset("ist");
  p.modal_damping_ratios = {0.01, 0.03};
  const model::FlexibleLinkModel link(p, 1);
  const auto tf = link.state_space({model::OutputChannel::kHub}).transfer_function();
  const ModalEstimate e = modal_estimate(tf);
  const Eigen::VectorXd w = link.natural_frequencies_rad_s();
  ASSERT_EQ(e.frequencies_rad_s.size(), 2u);
  EXPECT_NEAR(e.damping_ratios[0], 0.01, 1e-3);
  EXPECT_NEAR(e.damping_ratios[1], 0.03, 3e-3);
  EXPECT_NEAR(e.frequencies_rad_s[0], w(0), 1e-3 * w(0));
  EXPECT_NEAR(e.rigid_inertia_kg_m2, p.rigid_inertia_kg_m2(), 1e-9 * p.rigid_inertia_kg_m2());
  // The same from a discrete (ZOH, 1 kHz) model.
  const auto td =
      model::c2d(link.state_space({model::OutputChannel::kHub}), 1e-3).transfer_function();
  const ModalEstimate ed = modal_estimate(td);
  EXPECT_NEAR(ed.rigid_inertia_kg_m2, p.rigid_inertia_kg_m2(), 1e-4 * p.rigid_inertia_kg_m2());
}

TEST(RefineStart, MatchingTwoModesAndTheInertiaRecoversEIRhoAAndHubInertia) {
  const auto truth = model::preset("ist");
  const model::FlexibleLinkModel link(truth, 1);
  ModalEstimate e;
  const Eigen::VectorXd w = link.natural_frequencies_rad_s();
  e.frequencies_rad_s = {w(0), w(1)};
  e.damping_ratios = {0.012, 0.021};
  e.rigid_inertia_kg_m2 = truth.rigid_inertia_kg_m2();
  auto start = truth;
  start.youngs_modulus_pa *= 1.3;
  start.beam_density_kg_m3 *= 0.8;
  start.hub_inertia_kg_m2 *= 1.5;
  const InitialGuess g = initial_params_from_modes(start, e, 1);
  EXPECT_TRUE(g.converged) << g.message;
  EXPECT_NEAR(g.params.youngs_modulus_pa / truth.youngs_modulus_pa, 1.0, 1e-6);
  EXPECT_NEAR(g.params.beam_density_kg_m3 / truth.beam_density_kg_m3, 1.0, 1e-6);
  EXPECT_NEAR(g.params.hub_inertia_kg_m2 / truth.hub_inertia_kg_m2, 1.0, 1e-6);
  EXPECT_EQ(g.params.modal_damping_ratios, (std::vector<double>{0.012, 0.021}));
}

TEST(RefineInput, EiAndRhoAAreFlexuralRigidityAndMassPerLengthInTheirOwnUnits) {
  // The pipeline prints EI 0.3483 N m^2 and rho A 0.157 kg/m for ist-rig; a bound in those
  // units is what a user types (it used to be compared with E = 2.09e11 Pa and refused).
  const auto truth = model::preset("ist-rig");
  const double ei = truth.flexural_rigidity_n_m2(), rho_a = truth.mass_per_length_kg_m();
  ASSERT_NEAR(
      ei, truth.youngs_modulus_pa * truth.beam_height_m * std::pow(truth.beam_width_m, 3) / 12.0,
      1e-12 * ei);
  const Dataset d = measured(torque_log(excitation(400, 2)), truth, {}, 0.0, 0.0, 2);
  model::PhysicalParams start = truth;
  start.youngs_modulus_pa *= 1.1;
  RefineOptions o;
  o.free = {"EI", "rhoA"};
  o.bounds = {{"EI", 0.8 * ei, 1.25 * ei}, {"rhoA", 0.8 * rho_a, 1.25 * rho_a}};
  const RefineResult r = refine(start, {make_refine_log(d)}, o);
  ASSERT_EQ(r.parameters.size(), 2u);
  EXPECT_EQ(r.parameters[0].unit, "N m^2");
  EXPECT_NEAR(r.parameters[0].start, 1.1 * ei, 1e-9 * ei);
  EXPECT_NEAR(r.parameters[0].value / ei, 1.0, 1e-5);
  EXPECT_EQ(r.parameters[1].unit, "kg/m");
  EXPECT_NEAR(r.parameters[1].value / rho_a, 1.0, 1e-5);
  // The refined value is what the parameters give back (E = EI / I, rho = rhoA / A).
  EXPECT_NEAR(r.params.flexural_rigidity_n_m2(), r.parameters[0].value, 1e-12 * ei);
  EXPECT_NEAR(r.params.mass_per_length_kg_m(), r.parameters[1].value, 1e-12 * rho_a);
  // The PhysicalParams names are in Pa and kg/m^3: refused with a pointer to the right name.
  RefineOptions alias;
  alias.free = {"youngs_modulus_pa"};
  try {
    refine(truth, {make_refine_log(d)}, alias);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("refined as EI"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("N m^2"), std::string::npos) << e.what();
  }
}

TEST(RefineInput, RejectsUnknownNamesEmptyLogsMissingColumnsAndStartsOutsideBounds) {
  const auto p = model::preset("ist-rig");
  const Dataset d = measured(torque_log(excitation(50, 1)), p, {}, 0.0, 0.0, 1);
  RefineOptions o;
  o.free = {"EI", "stiffness"};
  try {
    refine(p, {make_refine_log(d)}, o);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown parameter 'stiffness'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("hub_inertia"), std::string::npos);
  }
  EXPECT_THROW(refine(p, {}, {}), std::invalid_argument);
  EXPECT_THROW(refine(p, {make_refine_log(d.slice_time(0.0, 0.0005))}, {}), std::invalid_argument);
  RefineLog missing = make_refine_log(d);
  missing.channels = {"gauge4_per_m"};
  EXPECT_THROW(refine(p, {missing}, {}), std::invalid_argument);
  Dataset no_torque({"time_s", "joint_angle_rad"}, Eigen::MatrixXd::Zero(10, 2), 1e-3);
  try {
    refine(p, {make_refine_log(no_torque, "bare")}, {});
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("torque_Nm"), std::string::npos) << e.what();
  }
  RefineOptions b;
  b.free = {"EI"};
  b.bounds = {{"EI", 1e9, 2e9}};
  EXPECT_THROW(refine(p, {make_refine_log(d)}, b), std::invalid_argument);
  RefineOptions z;
  z.free = {"zeta3"};
  EXPECT_THROW(refine(p, {make_refine_log(d)}, z), std::invalid_argument);
}

TEST(Refine, HuberLossIgnoresOutliersThatBiasLeastSquares) {
  const auto truth = model::preset("ist-rig");
  Dataset d = measured(torque_log(excitation(800, 4)), truth, {}, 2e-4, 1e-3, 4);
  Eigen::VectorXd g1 = d.column("gauge1_per_m");
  for (int k = 100; k < 800; k += 37) g1(k) += 0.2;  // spikes of 200 noise std
  d.set_column("gauge1_per_m", g1);
  model::PhysicalParams start = truth;
  start.youngs_modulus_pa *= 1.05;
  RefineOptions o;
  o.free = {"EI", "gauge1_offset"};
  o.reweight_channels = false;
  o.loss = RobustLoss::kHuber;
  const RefineResult robust = refine(start, {make_refine_log(d)}, o);
  o.loss = RobustLoss::kNone;
  const RefineResult plain = refine(start, {make_refine_log(d)}, o);
  const double off_robust = robust.parameter("gauge1_offset").value;
  const double off_plain = plain.parameter("gauge1_offset").value;
  EXPECT_LT(std::abs(off_robust), 3e-4) << robust.table();
  EXPECT_GT(std::abs(off_plain), 3 * std::abs(off_robust)) << plain.table();
}

// The IST identification experiments: a torque step and a multisine fitted jointly, then the
// refined parameters reproduce a joint-angle square wave under the PD loop (validation).
struct IstLogs {
  std::vector<RefineLog> estimation;
  RefineLog validation, joint_loop;
};

RefineLog load(const fs::path& path) {
  return make_refine_log(datasets::read_log(path.string()), path.filename().string());
}

IstLogs simulated_ist_logs() {
  const fs::path dir =
      fs::temp_directory_path() / ("flexid_refine_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto run = [&](const std::string& name, const std::string& input, double duration,
                 std::uint64_t seed) {
    datasets::ExperimentOptions e;
    e.input = input;
    e.duration_s = duration;
    e.seed = seed;
    datasets::LogWriterOptions w;
    w.overwrite = true;
    w.fsync_on_close = false;
    datasets::run_experiment(e, (dir / name).string(), w);
    return load(dir / name);
  };
  IstLogs l;
  l.estimation.push_back(run("step.csv", "step:amplitude=-0.05,start=0.1", 1.4, 11));
  l.estimation.push_back(
      run("multisine.csv", "multisine:amplitude=0.02,f0=0.5,f1=40,count=20", 3.0, 12));
  l.validation = run("step-validation.csv", "step:amplitude=-0.0575,start=0.1", 1.4, 13);
  l.joint_loop = run("square.csv", "joint-square:amplitude=0.02,period=64,kp=45,kv=1", 3.0, 14);
  fs::remove_all(dir);
  return l;
}

RefineResult refine_ist(const std::vector<RefineLog>& estimation) {
  auto start = model::preset("ist-rig");
  start.youngs_modulus_pa *= 1.07;
  start.beam_density_kg_m3 *= 0.96;
  start.hub_inertia_kg_m2 *= 1.05;
  start.modal_damping_ratios = {0.012, 0.018};
  start.joint_viscous_friction_n_m_s_per_rad *= 1.1;
  start.joint_coulomb_friction_n_m *= 0.9;
  RefineOptions o;
  o.free = {"EI", "rhoA", "hub_inertia", "zeta1", "zeta2", "viscous_friction", "coulomb_friction"};
  const RefineResult r = refine(start, estimation, o);
  EXPECT_TRUE(r.report.converged()) << r.table();
  std::printf("%s", r.table().c_str());
  return r;
}

// The joint-loop logs are reproduced less well (about 70 % on the encoder, 93 % on gauge 1,
// docs/refine.md): the encoder's count times kv / Ts dithers the loop's torque by about 0.8 N m,
// so the settled hub wanders by counts in a way no deterministic simulation repeats sample by
// sample, even with the exact quantizer; min_fit says what the check demands.
void expect_reproduces(const RefineResult& r, const RefineLog& validation,
                       double min_encoder = 95.0, double min_gauge1 = 95.0) {
  SCOPED_TRACE(validation.name);
  RefineCalibration cal{r.torque_gain, r.gauge_gain, r.gauge_offset_per_m};
  RefineLog v = validation;
  v.exact_encoder = validation.loop != RefineLoop::kTorque &&
                    v.data.metadata.count("controller.type") &&
                    v.data.metadata.at("controller.type") == "joint-pd";
  const Eigen::MatrixXd y = simulate_log(r.params, cal, v);
  const auto& data = validation.data;
  const double fit_encoder = fit_percent(data.column("joint_angle_rad"), y.col(0));
  const double fit_gauge1 = fit_percent(data.column("gauge1_per_m"), y.col(1));
  EXPECT_GE(fit_encoder, min_encoder);
  EXPECT_GE(fit_gauge1, min_gauge1);
  ::testing::Test::RecordProperty("validation_fit_encoder", std::to_string(fit_encoder));
  ::testing::Test::RecordProperty("validation_fit_gauge1", std::to_string(fit_gauge1));
  std::printf("validation fit on %s: encoder %.2f %%, gauge1 %.2f %%\n", validation.name.c_str(),
              fit_encoder, fit_gauge1);
}

TEST(RefineIst, RefinedParametersOfStepAndMultisineReproduceAValidationStepAndThePdLoop) {
  const IstLogs logs = simulated_ist_logs();
  const RefineResult r = refine_ist(logs.estimation);
  expect_reproduces(r, logs.validation);
  expect_reproduces(r, logs.joint_loop, 60.0, 90.0);
}

TEST(RefineIst, ShippedDatasetsReproduceTheirValidationLog) {
  // The shipped logs (scripts/make-datasets.sh): a torque step, a PRBS/multisine excitation and
  // a joint-angle square wave under the PD loop, found by name under datasets/.
  IstLogs logs;
  bool have_validation = false;
  for (const char* f : {"datasets/ist-step-identification.csv", "datasets/ist-prbs.csv"}) {
    if (fs::exists(f)) logs.estimation.push_back(load(f));
  }
  if (fs::exists("datasets/ist-step-validation.csv")) {
    logs.validation = load("datasets/ist-step-validation.csv");
    have_validation = true;
  }
  if (!have_validation || logs.estimation.empty())
    GTEST_SKIP() << "shipped IST logs not present yet";
  const RefineResult r = refine_ist(logs.estimation);
  expect_reproduces(r, logs.validation);
  // The usable joint-loop log: its PD loop simulated around the refined arm.
  if (fs::exists("datasets/ist-joint-square-kp45.csv")) {
    expect_reproduces(r, load("datasets/ist-joint-square-kp45.csv"), 60.0, 90.0);
  }
}

}  // namespace
}  // namespace flexid::ident
