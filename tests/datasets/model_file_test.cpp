#include "flexid/datasets/model_file.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

#include "flexid/datasets/params_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid_test/error_of.hpp"
#include "flexid_test/matrix_compare.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

using flexid::test::matrices_near;
using flexid::test::TempDir;

using flexid::test::error_of;

ModelFile polynomial_file() {
  ModelFile f;
  f.kind = ModelKind::kPolynomial;
  f.method = "armax";
  f.polynomial.a = Eigen::Vector3d(1.0, -1.5, 0.7);
  f.polynomial.b = Eigen::Vector3d(0.0, 0.5, 0.25);
  f.polynomial.c = Eigen::Vector2d(1.0, 0.3);
  f.polynomial.nk = 1;
  f.polynomial.sample_period_s = 1e-3;
  f.sample_period_s = 1e-3;
  f.inputs = {"joint_ref_rad"};
  f.outputs = {"tip_m"};
  f.joint_loop = model::JointPdGains{45.0, 1.0, 200.0};
  f.logs = {"run.csv"};
  f.estimation_range_s = {{0.0, 3.5}};
  f.validation_range_s = {{3.5, 5.1}};
  f.fit_percent = 98.5;
  f.fit_kind = "simulation, x0 estimated";
  f.estimate.names = f.polynomial.parameter_names();
  f.estimate.values = f.polynomial.parameters();
  f.estimate.standard_deviations = Eigen::VectorXd::Constant(5, 1e-3);
  f.estimate.standard_deviations(2) = std::numeric_limits<double>::infinity();
  f.estimate.noise_variance = 1e-10;
  f.warnings = {"poor excitation"};
  f.details = {{"aic", -12.5},
               {"termination", std::string("converged")},
               {"poles", Eigen::MatrixXd::Identity(2, 2)}};
  return f;
}

TEST(ModelFile, PolynomialModelRoundTripsExactlyWithInfiniteSigmaAndTheJointLoop) {
  TempDir dir;
  const ModelFile f = polynomial_file();
  save_model_file(dir.file("m.yaml"), f);
  const ModelFile g = load_model_file(dir.file("m.yaml"));
  EXPECT_EQ(g.kind, ModelKind::kPolynomial);
  EXPECT_TRUE(matrices_near(g.polynomial.a, f.polynomial.a, 0.0));
  EXPECT_TRUE(matrices_near(g.polynomial.b, f.polynomial.b, 0.0));
  EXPECT_TRUE(matrices_near(g.polynomial.c, f.polynomial.c, 0.0));
  EXPECT_EQ(g.polynomial.nk, 1);
  EXPECT_EQ(g.sample_period_s, 1e-3);
  EXPECT_EQ(g.inputs, f.inputs);
  EXPECT_EQ(g.outputs, f.outputs);
  EXPECT_TRUE(g.has_joint_reference_input());
  ASSERT_TRUE(g.joint_loop);
  EXPECT_EQ(g.joint_loop->kp_n_m_per_rad, 45.0);
  EXPECT_EQ(g.joint_loop->velocity_filter_hz, 200.0);
  ASSERT_TRUE(g.validation_range_s);
  EXPECT_EQ(g.validation_range_s->second, 5.1);
  EXPECT_EQ(g.estimate.names, f.estimate.names);
  EXPECT_TRUE(std::isinf(g.estimate.standard_deviations(2)));
  EXPECT_EQ(g.estimate.standard_deviations(0), 1e-3);
  EXPECT_EQ(g.warnings, f.warnings);
  ASSERT_EQ(g.details.size(), 3u);
  EXPECT_EQ(std::get<double>(g.details[0].second), -12.5);
  EXPECT_EQ(std::get<std::string>(g.details[1].second), "converged");
  EXPECT_EQ(g.structure, "ARMAX(2,2,1,1)");
}

TEST(ModelFile, StateSpaceAndPhysicalModelsRoundTripInYamlAndJson) {
  TempDir dir;
  const model::PhysicalParams p = model::preset("ist-rig");
  const model::FlexibleLinkModel link(p, 2);
  ModelFile ss;
  ss.kind = ModelKind::kStateSpace;
  ss.state_space = link.state_space({model::OutputChannel::kTip, model::OutputChannel::kHub});
  ss.inputs = {"torque_Nm"};
  ss.outputs = {"tip_m", "joint_angle_rad"};
  ModelFile ph;
  ph.kind = ModelKind::kPhysical;
  ph.params = p;
  ph.elements = 2;
  ph.preset = "ist-rig";
  ph.inputs = {"torque_Nm"};
  ph.outputs = {"gauge2_per_m"};
  for (const char* name : {"m.yaml", "m.json"}) {
    save_model_file(dir.file(std::string("ss-") + name), ss);
    const ModelFile s = load_model_file(dir.file(std::string("ss-") + name));
    EXPECT_TRUE(matrices_near(s.state_space.a(), ss.state_space.a(), 0.0)) << name;
    EXPECT_TRUE(matrices_near(s.state_space.c(), ss.state_space.c(), 0.0)) << name;
    // Model-level names are the channels; the file names log columns.
    EXPECT_EQ(s.state_space.output_names, (std::vector<std::string>{"tip", "hub"})) << name;
    EXPECT_EQ(s.outputs, ss.outputs) << name;
    save_model_file(dir.file(std::string("ph-") + name), ph);
    const ModelFile q = load_model_file(dir.file(std::string("ph-") + name));
    EXPECT_EQ(q.kind, ModelKind::kPhysical);
    EXPECT_EQ(q.elements, 2);
    EXPECT_EQ(q.params.hub_inertia_kg_m2, p.hub_inertia_kg_m2);
    EXPECT_EQ(q.params.gauge_positions_m, p.gauge_positions_m);
    EXPECT_EQ(q.outputs, ph.outputs);
  }
  // Every command that takes --params reads a physical model file too.
  EXPECT_EQ(load_params(dir.file("ph-m.yaml")).youngs_modulus_pa, p.youngs_modulus_pa);
  EXPECT_NE(
      error_of([&] { load_params(dir.file("ss-m.yaml")); }).find("holds no physical parameters"),
      std::string::npos);
}

TEST(ModelFile, OlderLayoutsLoadAsTheirKind) {
  TempDir dir;
  // A bare LinearModel (greybox and rig --live-rls before the one schema).
  const model::LinearModel m(Eigen::MatrixXd::Identity(2, 2) * 0.5, Eigen::MatrixXd::Ones(2, 1),
                             Eigen::MatrixXd::Ones(1, 2), Eigen::MatrixXd::Zero(1, 1), 1e-3);
  model::LinearModel named = m;
  named.input_names = {"torque_Nm"};
  named.output_names = {"tip"};
  YamlWriter w;
  write_linear_model(w, named);
  w.save(dir.file("ss.yaml"));
  const ModelFile a = load_model_file(dir.file("ss.yaml"));
  EXPECT_EQ(a.kind, ModelKind::kStateSpace);
  EXPECT_EQ(a.outputs, (std::vector<std::string>{"tip_m"}));
  EXPECT_EQ(a.sample_period_s, 1e-3);
  // identify's flat polynomial keys.
  const std::string poly =
      dir.write("p.yaml",
                "kind: polynomial_model\ninput: torque_Nm\noutput: tip_m\nsample_period_s: 0.001\n"
                "nk: 1\na: [1, -0.9]\nb: [0, 0.1]\nc: [1]\nf: [1]\n"
                "parameter_standard_deviations: [0.01, 0.02]\n");
  const ModelFile b = load_model_file(poly);
  EXPECT_EQ(b.kind, ModelKind::kPolynomial);
  EXPECT_EQ(b.structure, "ARX(1,1,1)");
  EXPECT_EQ(b.estimate.standard_deviations.size(), 2);
  // A bare parameter file.
  save_params(dir.file("params.yaml"), model::preset("ist"));
  EXPECT_EQ(load_model_file(dir.file("params.yaml")).kind, ModelKind::kPhysical);
}

TEST(ModelFile, FilesItCannotUseSayWhatTheyAreAndHowToConvert) {
  TempDir dir;
  const std::string printout = dir.write("old.yaml", "source: preset ist\nM: [[1]]\nCy: [[1]]\n");
  EXPECT_NE(error_of([&] { load_model_file(printout); }).find("flexid model --preset"),
            std::string::npos);
  const std::string controller = dir.write("c.yaml", "type: inversion\nsample_period_s: 0.001\n");
  EXPECT_NE(error_of([&] { load_model_file(controller); }).find("a controller file"),
            std::string::npos);
  const std::string other = dir.write("x.yaml", "hello: 1\n");
  EXPECT_NE(error_of([&] { load_model_file(other); }).find("not a model file"), std::string::npos);
}

TEST(ModelFile, BadFilesGiveLocatedErrors) {
  TempDir dir;
  const std::string base =
      "format: flexid-model\nformat_version: 1\nkind: state_space\ninputs: [torque_Nm]\n"
      "outputs: [tip_m]\nsample_period_s: 0\n";
  const auto error_for = [&](const std::string& name, const std::string& text) {
    return error_of([&] { load_model_file(dir.write(name, text)); });
  };
  std::string e =
      error_for("missing.yaml", base + "state_space:\n  A: [[0, 1], [0, 0]]\n  C: [[1, 0]]\n");
  EXPECT_NE(e.find("missing.yaml: state_space.B: missing key 'B'"), std::string::npos) << e;
  e = error_for(
      "size.yaml",
      base + "state_space:\n  A: [[0, 1], [0, 0]]\n  B: [[0], [1], [2]]\n  C: [[1, 0]]\n");
  EXPECT_NE(e.find("size.yaml: state_space.B: expected a 2x1 matrix"), std::string::npos) << e;
  e = error_for("nan.yaml",
                base + "state_space:\n  A: [[0, .nan], [0, 0]]\n  B: [[0], [1]]\n  C: [[1, 0]]\n");
  EXPECT_NE(e.find("nan.yaml: state_space"), std::string::npos) << e;
  EXPECT_NE(e.find("finite"), std::string::npos) << e;
  e = error_for("typo.yaml", base + "stat_space:\n  A: [[0]]\n");
  EXPECT_NE(e.find("unknown key 'stat_space' (did you mean 'state_space'?)"), std::string::npos)
      << e;
  // Found by fuzz/fuzz_model_file: what loads must save again (details keys and values follow
  // the writer's rules).
  e = error_for("details.yaml", base +
                                    "state_space:\n  A: [[0]]\n  B: [[1]]\n  C: [[1]]\n"
                                    "details:\n  bad-key: 1\n");
  EXPECT_NE(e.find("details.yaml: details.bad-key: a details key must be an identifier"),
            std::string::npos)
      << e;
  e = error_for("kind.yaml", "format: flexid-model\nformat_version: 1\nkind: neural\n");
  EXPECT_NE(e.find("kind.yaml: kind: expected physical, state_space or polynomial"),
            std::string::npos)
      << e;
  e = error_for("version.yaml", "format: flexid-model\nformat_version: 7\nkind: physical\n");
  EXPECT_NE(e.find("version 1 to 1, got 7"), std::string::npos) << e;
  e = error_for("poly.yaml",
                "format: flexid-model\nformat_version: 1\nkind: polynomial\ninputs: [u]\n"
                "outputs: [y]\nsample_period_s: 0.001\npolynomial:\n  a: [2, 1]\n  b: [0, 1]\n"
                "  nk: 1\n");
  EXPECT_NE(e.find("poly.yaml: polynomial"), std::string::npos) << e;
  EXPECT_NE(e.find("monic"), std::string::npos) << e;
}

TEST(ModelFile, ChannelsAndLogColumnsMapBothWays) {
  for (const char* ch : {"tip", "hub", "gauge1", "gauge2", "gauge3"}) {
    EXPECT_EQ(channel_of_column(column_of_channel(ch)), ch);
  }
  EXPECT_EQ(column_of_channel("hub"), "joint_angle_rad");
  EXPECT_EQ(channel_of_column("y1"), "y1");  // foreign names stay as they are
}

}  // namespace
}  // namespace flexid::datasets
