// End-to-end: flexid identify / flexid validate on a log simulated from a known ARMAX system.
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/yaml_io.hpp"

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

void write(const std::string& path, const datasets::Dataset& d) {
  datasets::LogMetadata m;
  m.source = "import";
  datasets::write_log(path, d, m);
}

TEST(IdentifyCli, ArmaxRecoversTheSystemAndWritesAModelThatValidates) {
  test::TempDir dir;
  const std::string log = dir.file("run.csv"), model = dir.file("model.yaml");
  write(log, armax_log(6000, 1));
  const test::CommandResult r = test::run_flexid(
      "identify armax " + log + " --orders 2,2,2,1 --input torque_Nm --output tip_m "
      "--estimate 0:3 --validate 3:6 --out " + model);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("ARMAX(2,2,2,1)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("converged"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("simulation"), std::string::npos) << r.output;
  const datasets::YamlReader doc = datasets::YamlReader::open(model);
  const Eigen::MatrixXd a = doc.matrix("a"), b = doc.matrix("b"), c = doc.matrix("c");
  EXPECT_NEAR(a(1), -1.5, 0.02);
  EXPECT_NEAR(a(2), 0.7, 0.02);
  EXPECT_NEAR(b(1), 1.0, 0.02);
  EXPECT_NEAR(c(1), -1.0, 0.05);
  EXPECT_GT(doc.number("fit_percent"), 90.0);
  EXPECT_EQ(doc.text("fit_data"), "validation");
  for (const char* key : {"num", "den", "poles", "zeros"}) EXPECT_TRUE(doc.has(key)) << key;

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
    const test::CommandResult r = test::run_flexid(std::string("identify ") + m + " " + log +
                                                   " --orders 4,4,1 --out " + dir.file(m) + ".yaml");
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  const Eigen::MatrixXd a1 = datasets::YamlReader::open(dir.file("arx.yaml")).matrix("a");
  const Eigen::MatrixXd a2 = datasets::YamlReader::open(dir.file("rls.yaml")).matrix("a");
  EXPECT_LT((a1 - a2).cwiseAbs().maxCoeff(), 1e-5);
  const test::CommandResult oe = test::run_flexid("identify oe " + log + " --orders 2,2,1");
  EXPECT_EQ(oe.exit_code, 0) << oe.output;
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
  const test::CommandResult big = test::run_flexid("identify armax " + log + " --orders 100,100,40,1");
  EXPECT_EQ(big.exit_code, 2);
  EXPECT_NE(big.output.find("too few"), std::string::npos) << big.output;
}

}  // namespace
}  // namespace flexid
