// Out-of-tree consumer of an installed flexid: one call into each of the seven libraries, each
// checked against a number derived independently of flexid. Exit 0 when all hold.
#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "flexid/control/stable_inversion.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/ident/pem.hpp"
#include "flexid/model/linear_model.hpp"
#include "flexid/report/html.hpp"
#include "flexid/rig/protocol.hpp"
#include "flexid/studies/scenario_file.hpp"
#include "flexid/version.hpp"

namespace {
int failures = 0;
void check(bool ok, const std::string& what) {
  std::printf("%s: %s\n", ok ? "ok" : "FAILED", what.c_str());
  if (!ok) ++failures;
}
}  // namespace

int main() {
  std::printf("flexid %s\n", FLEXID_VERSION);

  // model: the poles of 1 / (s^2 + 2 s + 5) are -1 +- 2j.
  const flexid::model::TransferFunction g{Eigen::VectorXd::Ones(1), Eigen::Vector3d(1, 2, 5), 0.0};
  const Eigen::VectorXcd poles = g.poles();
  check(poles.size() == 2 && std::abs(poles(0).real() + 1) < 1e-12 &&
            std::abs(std::abs(poles(0).imag()) - 2) < 1e-12,
        "model: poles of 1/(s^2+2s+5) are -1 +- 2j");

  // datasets: the shipped identification log has 5116 samples at 1 kHz (wc -l: 5117 lines with the
  // header).
  const flexid::datasets::Dataset log =
      flexid::datasets::read_log(std::string(CONSUMER_DATA_DIR) + "/datasets/ist-prbs.csv");
  check(log.samples() == 5116 && std::abs(log.sample_period_s() - 1e-3) < 1e-12,
        "datasets: shipped ist-prbs.csv read from the installed data folder (" +
            std::to_string(log.samples()) + " samples)");

  // ident: ARX recovers y(k) = 1.5 y(k-1) - 0.7 y(k-2) + u(k-1) + 0.5 u(k-2) from noise-free data.
  const int n = 2000;
  Eigen::VectorXd u(n), y = Eigen::VectorXd::Zero(n);
  std::uint32_t state = 12345;
  for (int k = 0; k < n; ++k) {
    state = state * 1664525u + 1013904223u;
    u(k) = (state >> 31) ? 1.0 : -1.0;
  }
  for (int k = 2; k < n; ++k) y(k) = 1.5 * y(k - 1) - 0.7 * y(k - 2) + u(k - 1) + 0.5 * u(k - 2);
  flexid::ident::ArxOptions o;
  o.na = 2;
  o.nb = 2;
  o.nk = 1;
  o.residual_tests = false;
  const auto fit = flexid::ident::fit_arx(u, y, 1e-3, o);
  const Eigen::VectorXd p = fit.model.parameters();
  const Eigen::Vector4d expected(-1.5, 0.7, 1.0, 0.5);
  check(p.size() == 4 && (p - expected).cwiseAbs().maxCoeff() < 1e-9,
        "ident: ARX(2,2,1) recovers a known system");

  // control: a rest-to-rest plan for 1/(s^2+2s+5) ends at yf and holds it with u = 5 yf.
  flexid::control::InversionTask task;
  task.tf_s = 1.0;
  task.yf = 0.2;
  const auto plan = flexid::control::plan_stable_inversion(g, task);
  check(std::abs(plan.output(1.0) - 0.2) < 1e-9 && std::abs(plan.u_final - 1.0) < 1e-9,
        "control: inversion plan reaches yf = 0.2 and holds it with u = den(0) yf / num(0) = 1");

  // rig: the key id of docs/rig-protocol.md's test vector (key 00..1f), computed with Python's
  // hmac module.
  std::vector<std::uint8_t> key(32);
  for (int i = 0; i < 32; ++i) key[i] = static_cast<std::uint8_t>(i);
  check(flexid::rig::protocol::key_id(flexid::rig::protocol::MacKey(key)) == "ab053f3558211b58",
        "rig: key id of the protocol's test vector");

  // report: the five characters HTML reserves, escaped as the HTML standard names them.
  check(flexid::report::html_escape("<a href=\"x\">'&'</a>") ==
            "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;",
        "report: html_escape of the reserved characters");

  // studies: the shipped seed-validation scenario file has the seed's tf = 2.7 s and yf = -0.35 m
  // (seed sec. 3.3), read from the installed data folder.
  const flexid::studies::ScenarioFile sf = flexid::studies::load_scenario_file(
      std::string(CONSUMER_DATA_DIR) + "/scenarios/seed-validation.yaml");
  check(sf.task.tf_s == 2.7 && sf.task.yf_m == -0.35,
        "studies: shipped seed-validation.yaml read from the installed data folder");
  return failures == 0 ? 0 : 1;
}
