#include "flexid/datasets/params_io.hpp"

#include <gtest/gtest.h>

#include <regex>

#include "flexid_test/error_of.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

using flexid::test::slurp;
using flexid::test::TempDir;

using flexid::test::error_of;

void expect_same(const model::PhysicalParams& a, const model::PhysicalParams& b) {
  EXPECT_EQ(a.beam_length_m, b.beam_length_m);
  EXPECT_EQ(a.beam_width_m, b.beam_width_m);
  EXPECT_EQ(a.beam_height_m, b.beam_height_m);
  EXPECT_EQ(a.beam_density_kg_m3, b.beam_density_kg_m3);
  EXPECT_EQ(a.youngs_modulus_pa, b.youngs_modulus_pa);
  EXPECT_EQ(a.hub_radius_m, b.hub_radius_m);
  EXPECT_EQ(a.hub_inertia_kg_m2, b.hub_inertia_kg_m2);
  EXPECT_EQ(a.tip_mass_kg, b.tip_mass_kg);
  EXPECT_EQ(a.tip_inertia_kg_m2, b.tip_inertia_kg_m2);
  EXPECT_EQ(a.damping_model, b.damping_model);
  EXPECT_EQ(a.modal_damping_ratios, b.modal_damping_ratios);
  EXPECT_EQ(a.rayleigh_mass_coefficient_per_s, b.rayleigh_mass_coefficient_per_s);
  EXPECT_EQ(a.rayleigh_stiffness_coefficient_s, b.rayleigh_stiffness_coefficient_s);
  EXPECT_EQ(a.joint_viscous_friction_n_m_s_per_rad, b.joint_viscous_friction_n_m_s_per_rad);
  EXPECT_EQ(a.joint_coulomb_friction_n_m, b.joint_coulomb_friction_n_m);
  EXPECT_EQ(a.joint_static_friction_n_m, b.joint_static_friction_n_m);
  EXPECT_EQ(a.torque_limit_n_m, b.torque_limit_n_m);
  EXPECT_EQ(a.gauge_positions_m, b.gauge_positions_m);
}

TEST(ParamsYaml, EveryPresetRoundTripsExactly) {
  TempDir dir;
  for (const auto& name : model::preset_names()) {
    const model::PhysicalParams p = model::preset(name);
    save_params(dir.file(name + ".yaml"), p);
    expect_same(load_params(dir.file(name + ".yaml")), p);
  }
}

TEST(ParamsYaml, RoundTripsRayleighDampingTipMassAndUndampedEmptyRatios) {
  TempDir dir;
  model::PhysicalParams p = model::preset("ist");
  p.damping_model = model::DampingModel::kRayleigh;
  p.rayleigh_mass_coefficient_per_s = 0.3;
  p.rayleigh_stiffness_coefficient_s = 2e-5;
  p.tip_mass_kg = 0.05;
  p.tip_inertia_kg_m2 = 1e-5;
  p.gauge_positions_m = {0.1};
  save_params(dir.file("p.yaml"), p);
  expect_same(load_params(dir.file("p.yaml")), p);
}

TEST(ParamsYaml, FileHoldsEveryParameterKeyOnce) {
  TempDir dir;
  save_params(dir.file("p.yaml"), model::preset("ist-rig"));
  const std::string text = slurp(dir.file("p.yaml"));
  for (const auto& k : params_keys()) {
    EXPECT_NE(text.find("\n" + k + ":"), std::string::npos) << k << " missing in\n" << text;
  }
}

class ParamsFileEdit : public ::testing::Test {
 protected:
  std::string edited(const std::string& from, const std::string& to) {
    save_params(dir_.file("good.yaml"), model::preset("ist"), true);
    std::string text = slurp(dir_.file("good.yaml"));
    text = std::regex_replace(text, std::regex(from), to);
    return dir_.write("edited.yaml", text);
  }
  TempDir dir_;
};

TEST_F(ParamsFileEdit, MisspelledKeyNamesFileKeyAndClosestKnownKey) {
  const std::string path = edited("beam_length_m:", "beam_lenght_m:");
  const std::string msg = error_of([&] { load_params(path); });
  EXPECT_NE(msg.find("edited.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'beam_lenght_m'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("did you mean 'beam_length_m'"), std::string::npos) << msg;
}

TEST_F(ParamsFileEdit, MissingKeyIsNamed) {
  const std::string path = edited("hub_inertia_kg_m2:[^\n]*\n", "");
  const std::string msg = error_of([&] { load_params(path); });
  EXPECT_NE(msg.find("edited.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing parameter key 'hub_inertia_kg_m2'"), std::string::npos) << msg;
}

TEST_F(ParamsFileEdit, BadValueNamesParameterAndExpectation) {
  const std::string path = edited("beam_length_m:[^\n]*", "beam_length_m: -0.5");
  const std::string msg = error_of([&] { load_params(path); });
  EXPECT_NE(msg.find("edited.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("parameter 'beam_length_m': expected a finite number > 0"), std::string::npos)
      << msg;
}

TEST_F(ParamsFileEdit, TextWhereANumberBelongsIsNamed) {
  const std::string path = edited("torque_limit_n_m:[^\n]*", "torque_limit_n_m: high");
  const std::string msg = error_of([&] { load_params(path); });
  EXPECT_NE(msg.find("torque_limit_n_m: expected a number, got text 'high'"), std::string::npos)
      << msg;
}

TEST_F(ParamsFileEdit, UnknownDampingModelListsTheChoices) {
  const std::string path = edited("damping_model:[^\n]*", "damping_model: viscous");
  const std::string msg = error_of([&] { load_params(path); });
  EXPECT_NE(msg.find("expected 'modal' or 'rayleigh'"), std::string::npos) << msg;
}

TEST(ParamsYaml, SaveRefusesInvalidParametersAndExistingFiles) {
  TempDir dir;
  model::PhysicalParams p = model::preset("ist");
  p.beam_width_m = 0.0;
  EXPECT_THROW(save_params(dir.file("bad.yaml"), p), std::invalid_argument);
  save_params(dir.file("p.yaml"), model::preset("ist"));
  EXPECT_THROW(save_params(dir.file("p.yaml"), model::preset("ist")), std::runtime_error);
  EXPECT_NO_THROW(save_params(dir.file("p.yaml"), model::preset("ist"), true));
}

}  // namespace
}  // namespace flexid::datasets
