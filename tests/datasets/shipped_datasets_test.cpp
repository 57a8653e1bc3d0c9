// The logs in datasets/ are reproducible: each sidecar records the preset, input, seed, sample
// period and elements; regenerating a prefix with those must give the shipped numbers.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "flexid/datasets/experiment.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

const std::vector<std::string> kShipped = {"ist-step-identification.csv",
                                           "ist-step-validation.csv",
                                           "ist-joint-square-kp600.csv",
                                           "ist-joint-square-kp45.csv",
                                           "ist-prbs.csv",
                                           "ist-joint-prbs-kp45.csv"};

std::string shipped(const std::string& name) {
  return std::string(FLEXID_SOURCE_DIR) + "/datasets/" + name;
}

class ShippedDataset : public ::testing::TestWithParam<std::string> {};

TEST_P(ShippedDataset, ReadsCleanlyAndRegeneratesFromItsSidecar) {
  const std::string path = shipped(GetParam());
  const LoadedLog log = load_log(path);
  EXPECT_TRUE(log.warnings.empty());
  const LogMetadata& m = log.metadata;
  ASSERT_EQ(m.source, "simulation");
  ASSERT_FALSE(m.preset.empty());

  ExperimentOptions o;
  o.preset = m.preset;
  o.params = m.params;
  o.input = m.input;
  o.sample_period_s = m.sample_period_s;
  o.elements = m.elements;
  o.seed = std::stoull(m.seed);
  // The integrator the log was simulated with; logs from before the sidecar recorded it were
  // simulated by CVODES.
  o.integrator = flexid::model::parse_integrator(
      m.extra.count("simulator_integrator") ? m.extra.at("simulator_integrator") : "cvodes");
  if (m.controller.gains.count("velocity_filter_hz")) {
    o.velocity_filter_hz = m.controller.gains.at("velocity_filter_hz");
  }
  o.duration_s = 0.3;  // a prefix keeps the test fast; the simulation is causal
  flexid::test::TempDir dir;
  run_experiment(o, dir.file("again.csv"));
  const Dataset again = read_log(dir.file("again.csv"));
  ASSERT_EQ(again.names(), log.data.names());
  const Dataset prefix = log.data.slice_time(-1.0, 0.3 + 0.5 * o.sample_period_s);
  ASSERT_EQ(again.samples(), prefix.samples());
  const double count = 2.0 * 3.14159265358979 / m.sensors.encoder_counts_per_rev;
  for (int j = 0; j < again.column_count(); ++j) {
    const std::string& name = again.names()[j];
    const double tol = name == columns::kJointAngle ? count * 1.0001 : 1e-9;
    for (int i = 0; i < again.samples(); ++i) {
      const double a = again.data()(i, j), b = prefix.data()(i, j);
      ASSERT_LE(std::abs(a - b), tol * (1.0 + std::abs(b)))
          << GetParam() << " column " << name << " sample " << i << ": regenerated " << a
          << ", shipped " << b;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Datasets, ShippedDataset, ::testing::ValuesIn(kShipped),
                         [](const auto& info) {
                           std::string n = info.param.substr(0, info.param.size() - 4);
                           for (auto& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

TEST(ShippedDatasets, StayUnderFiveMegabytesInTotal) {
  std::uintmax_t total = 0;
  for (const auto& e :
       std::filesystem::directory_iterator(std::string(FLEXID_SOURCE_DIR) + "/datasets")) {
    const auto ext = e.path().extension();
    if (ext == ".csv" || ext == ".yaml") total += e.file_size();
  }
  EXPECT_LT(total, 5u << 20);
}

TEST(ShippedDatasets, TorqueStepsMatchTheRigidBodyAccelerationOfTheArm) {
  // Independent check of the whole chain: after the step the hub angle follows
  // theta = tau (t - t0)^2 / (2 I) on average (the beam's vibration averages out), minus the
  // friction; a 15 % window covers the Coulomb/viscous losses of the ist-rig preset.
  const LoadedLog log = load_log(shipped("ist-step-identification.csv"));
  const model::PhysicalParams& p = log.metadata.params;
  const double inertia = p.rigid_inertia_kg_m2();
  const double tau = -0.05, t0 = 0.1, t1 = 1.4;
  const double net = tau + p.joint_coulomb_friction_n_m;  // friction opposes the motion
  const double expected = net * (t1 - t0) * (t1 - t0) / (2.0 * inertia);
  const Eigen::VectorXd theta = log.data.column(columns::kJointAngle);
  EXPECT_NEAR(theta(theta.size() - 1), expected, 0.15 * std::abs(expected));
  EXPECT_EQ(log.data.column(columns::kTorque)(0), 0.0);
}

}  // namespace
}  // namespace flexid::datasets
