// End-to-end: flexid identify / flexid validate on a log simulated from a known ARMAX system.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <random>
#include <vector>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/params.hpp"

namespace flexid {
namespace {

// y = B/A u + C/A e, A = 1 - 1.5 q^-1 + 0.7 q^-2, B = q^-1 (1 + 0.5 q^-1), C = 1 - q^-1 + 0.2 q^-2.
datasets::Dataset armax_log(int n, std::uint64_t seed, double offset_s = 0.0) {
  std::mt19937_64 g(seed);
  std::normal_distribution<double> nd(0.0, 0.1);
  Eigen::MatrixXd data(n, 3);
  double y1 = 0, y2 = 0, u1 = 0, u2 = 0, e1 = 0, e2 = 0;
  for (int t = 0; t < n; ++t) {
    const double u = (g() & 1u) ? 1.0 : -1.0, e = nd(g);
    const double y = 1.5 * y1 - 0.7 * y2 + u1 + 0.5 * u2 + e - e1 + 0.2 * e2;
    data.row(t) << offset_s + t * 1e-3, u, y;
    y2 = y1, y1 = y, u2 = u1, u1 = u, e2 = e1, e1 = e;
  }
  return datasets::Dataset({"time_s", "torque_Nm", "tip_m"}, data, 1e-3);
}

std::string detail_text(const datasets::ModelFile& m, const std::string& key) {
  for (const auto& [k, v] : m.details) {
    if (k == key && std::holds_alternative<std::string>(v)) return std::get<std::string>(v);
  }
  return "(no " + key + ")";
}

void write(const std::string& path, const datasets::Dataset& d) {
  datasets::LogMetadata m;
  m.source = "import";
  datasets::write_log(path, d, m);
}

TEST(IdentifyCli, ArmaxRecoversTheSystemAndWritesAModelThatValidates) {
  test::TempDir dir;
  const std::string log = dir.file("run.csv"), model = dir.file("model.yaml");
  write(log, armax_log(6000, 1));
  const test::CommandResult r =
      test::run_flexid("identify armax " + log +
                       " --orders 2,2,2,1 --input torque_Nm --output tip_m "
                       "--estimate 0:3 --validate 3:6 --out " +
                       model);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("ARMAX(2,2,2,1)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("converged"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("simulation"), std::string::npos) << r.output;
  const datasets::ModelFile doc = datasets::load_model_file(model);
  ASSERT_EQ(doc.kind, datasets::ModelKind::kPolynomial);
  const Eigen::VectorXd a = doc.polynomial.a, b = doc.polynomial.b, c = doc.polynomial.c;
  EXPECT_NEAR(a(1), -1.5, 0.02);
  EXPECT_NEAR(a(2), 0.7, 0.02);
  EXPECT_NEAR(b(1), 1.0, 0.02);
  EXPECT_NEAR(c(1), -1.0, 0.05);
  EXPECT_GT(doc.fit_percent, 90.0);
  EXPECT_EQ(doc.fit_data, "validation");
  ASSERT_EQ(doc.estimate.standard_deviations.size(), 6);
  EXPECT_TRUE(doc.estimate.standard_deviations.allFinite());
  std::vector<std::string> details;
  for (const auto& [k, v] : doc.details) details.push_back(k);
  for (const char* key :
       {"continuous_num", "continuous_den", "continuous_poles", "continuous_zeros"}) {
    EXPECT_NE(std::find(details.begin(), details.end(), key), details.end()) << key;
  }

  const std::string log2 = dir.file("other.csv");
  write(log2, armax_log(3000, 2));
  const test::CommandResult v = test::run_flexid("validate " + model + " " + log2);
  ASSERT_EQ(v.exit_code, 0) << v.output;
  EXPECT_NE(v.output.find("simulation"), std::string::npos) << v.output;
  EXPECT_NE(v.output.find("1-step prediction"), std::string::npos) << v.output;
  EXPECT_NE(v.output.find("residuals white"), std::string::npos) << v.output;
}

TEST(IdentifyCli, ArxAndRlsAgreeAndOeRuns) {
  test::TempDir dir;
  const std::string log = dir.file("run.csv");
  write(log, armax_log(3000, 3));
  for (const char* m : {"arx", "rls"}) {
    const test::CommandResult r =
        test::run_flexid(std::string("identify ") + m + " " + log + " --orders 4,4,1 --out " +
                         dir.file(m) + ".yaml");
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  const Eigen::VectorXd a1 = datasets::load_model_file(dir.file("arx.yaml")).polynomial.a;
  const Eigen::VectorXd a2 = datasets::load_model_file(dir.file("rls.yaml")).polynomial.a;
  EXPECT_LT((a1 - a2).cwiseAbs().maxCoeff(), 1e-5);
  const test::CommandResult oe = test::run_flexid("identify oe " + log + " --orders 2,2,1");
  EXPECT_EQ(oe.exit_code, 0) << oe.output;
}

// Non-minimum-phase zeros (rad/s, by modulus) of joint reference -> tip of the shipped log's
// plant: ist-rig (one element) under tau = Kp (r - theta) - Kv theta'. PD on the joint is state
// feedback, which leaves the transmission zeros of torque -> tip where they are; the rig's
// filtered velocity estimate adds only a left-half-plane zero at its filter pole. The closed
// loop is formed here anyway, so the truth does not rest on that argument.
std::vector<double> joint_reference_to_tip_nmp_zeros(double kp, double kv) {
  const model::FlexibleLinkModel link(model::preset("ist-rig"), 1);
  const model::LinearModel plant = link.state_space({model::OutputChannel::kTip});
  const int dofs = link.dofs();
  Eigen::RowVectorXd k = Eigen::RowVectorXd::Zero(2 * dofs);
  k(0) = kp;     // theta
  k(dofs) = kv;  // theta'
  const model::LinearModel loop(plant.a() - plant.b() * k, kp * plant.b(), plant.c(), plant.d());
  const Eigen::VectorXcd z = loop.zeros();
  std::vector<double> nmp;
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    if (z(i).real() > 0.0 && z(i).imag() >= 0.0) nmp.push_back(std::abs(z(i)));
  }
  std::sort(nmp.begin(), nmp.end());
  return nmp;
}

TEST(FlexidIdentify,
     ArmaxTustinOfTheJointPrbsLogFindsTheNonMinimumPhaseZerosAndValidatesOnHeldOutData) {
  // Seed ch. 5: ARMAX(6,6,4,1) at 1 ms, joint angle (reference) -> tip, Tustin to continuous.
  test::TempDir dir;
  const std::string log = std::string(FLEXID_SOURCE_DIR) + "/datasets/ist-joint-prbs-kp45.csv";
  const std::string model = dir.file("joint.yaml");
  const std::string common = "identify armax " + log +
                             " --orders 6,6,4,1 --input joint_ref_rad --output tip_m "
                             "--estimate 0:3.5 --validate 3.5:5.1";
  const test::CommandResult r = test::run_flexid(common + " --out " + model);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // About 110 iterations (355 before the fits ran in the difference basis): within the default
  // limit (ident::kDefaultMaxIterations; the former 100 stopped it unconverged).
  EXPECT_EQ(detail_text(datasets::load_model_file(model), "termination"), "converged") << r.output;
  EXPECT_EQ(r.output.find("0.000000"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("simulation, x0 estimated"), std::string::npos) << r.output;

  const std::vector<double> truth = joint_reference_to_tip_nmp_zeros(45.0, 1.0);
  ASSERT_EQ(truth.size(), 2u);
  const datasets::ModelFile doc = datasets::load_model_file(model);
  // The zeros a design sees: the Tustin model with its artifact and fast zeros removed.
  const Eigen::VectorXcd nmp = ident::design_model(doc).unstable_zeros;
  std::vector<double> found;
  for (Eigen::Index i = 0; i < nmp.size(); ++i) {
    if (nmp(i).imag() >= 0.0) found.push_back(std::abs(nmp(i)));
  }
  std::sort(found.begin(), found.end());
  ASSERT_EQ(found.size(), truth.size()) << r.output;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    EXPECT_NEAR(found[i], truth[i], 0.05 * truth[i]) << "NMP zero " << i << "\n" << r.output;
  }

  EXPECT_EQ(doc.fit_data, "validation");
  EXPECT_EQ(doc.fit_kind, "simulation, x0 estimated");
  EXPECT_EQ(detail_text(doc, "validation_initial_condition"), "estimate");
  ASSERT_TRUE(doc.joint_loop);  // the log's PD, recorded for the joint-input design
  EXPECT_EQ(doc.joint_loop->kp_n_m_per_rad, 45.0);
  EXPECT_EQ(doc.joint_loop->kv_n_m_s_per_rad, 1.0);
  const double held_out = doc.fit_percent;
  EXPECT_GE(held_out, 90.0) << r.output;

  // From a zero state in mid-motion the same model scores far lower: the start, not the model.
  const std::string zero_model = dir.file("zero.yaml");
  const test::CommandResult z =
      test::run_flexid(common + " --initial-condition zero --out " + zero_model);
  ASSERT_EQ(z.exit_code, 0) << z.output;
  const datasets::ModelFile zdoc = datasets::load_model_file(zero_model);
  EXPECT_EQ(zdoc.fit_kind, "simulation");
  EXPECT_LT(zdoc.fit_percent, held_out);

  // flexid validate on the same range reproduces the held-out fit.
  const test::CommandResult v =
      test::run_flexid("validate " + model + " " + log + " --range 3.5:5.1");
  ASSERT_EQ(v.exit_code, 0) << v.output;
  char expected[64];
  std::snprintf(expected, sizeof expected, "%.2f%% simulation, x0 estimated", held_out);
  EXPECT_NE(v.output.find(expected), std::string::npos) << expected << "\n" << v.output;
}

TEST(IdentifyCli, MissingColumnAndBadOrdersAreClearErrors) {
  test::TempDir dir;
  const std::string log = dir.file("run.csv");
  write(log, armax_log(500, 4));
  const test::CommandResult r = test::run_flexid("identify arx " + log + " --output nope_m");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("nope_m"), std::string::npos) << r.output;
  const test::CommandResult o = test::run_flexid("identify armax " + log + " --orders 2,x,2,1");
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_NE(o.output.find("--orders"), std::string::npos) << o.output;
  const test::CommandResult big =
      test::run_flexid("identify armax " + log + " --orders 100,100,40,1");
  EXPECT_EQ(big.exit_code, 2);
  EXPECT_NE(big.output.find("too few"), std::string::npos) << big.output;
}

TEST(IdentifyCli, BadDataGiveClearErrorsOrReportWarnings) {
  test::TempDir dir;
  const datasets::Dataset good = armax_log(3000, 5);
  const std::string log = dir.file("run.csv");
  write(log, good);
  const auto run = [](const std::string& args) { return test::run_flexid(args); };
  const auto expect_error = [](const test::CommandResult& r, const std::string& text) {
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find(text), std::string::npos) << "expected '" << text << "' in\n"
                                                      << r.output;
  };
  // Constant input: nothing excites B.
  Eigen::MatrixXd constant = good.data();
  constant.col(1).setConstant(0.5);
  const std::string flat = dir.file("flat.csv");
  write(flat, datasets::Dataset(good.names(), constant, 1e-3));
  expect_error(run("identify armax " + flat + " --orders 2,2,2,1"), "input is constant");
  // NaN in a plain numeric file: rejected naming the line and column.
  const std::string plain = dir.file("nan.txt");
  {
    std::ofstream f(plain);
    for (Eigen::Index t = 0; t < good.samples(); ++t) {
      f << good.data()(t, 0) << "," << good.data()(t, 1) << ","
        << (t == 700 ? std::string("nan") : std::to_string(good.data()(t, 2))) << "\n";
    }
  }
  expect_error(run("identify armax " + plain + " --columns time_s,torque_Nm,tip_m --ts 0.001"),
               "701");
  // Too few samples for the orders, in the estimation range and in the validation range.
  expect_error(run("identify armax " + log + " --orders 2,2,2,1 --estimate 0:0.02"), "too few");
  expect_error(run("identify armax " + log + " --orders 2,2,2,1 --estimate 0:2 --validate 2:2.015"),
               "too few to validate");
  // A validation range outside the log.
  expect_error(run("identify armax " + log + " --orders 2,2,2,1 --estimate 0:2 --validate 5:6"),
               "holds no sample");
  // A second log without the columns.
  const std::string other = dir.file("other.csv");
  write(other, datasets::Dataset({"time_s", "torque_Nm", "joint_angle_rad"}, good.data(), 1e-3));
  expect_error(run("identify armax " + log + " --orders 2,2,2,1 --validate " + other), "tip_m");
  // Constant input in the validation log is legal (a free response) but warned about.
  const test::CommandResult w =
      run("identify armax " + log + " --orders 2,2,2,1 --estimate 0:3 --validate " + flat);
  EXPECT_EQ(w.exit_code, 0) << w.output;
  EXPECT_NE(w.output.find("warning: validation: the validation input is constant"),
            std::string::npos)
      << w.output;
}

}  // namespace
}  // namespace flexid
