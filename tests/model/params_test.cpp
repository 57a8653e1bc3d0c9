#include "flexid/model/params.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace flexid::model {
namespace {

std::string error_of(const PhysicalParams& p) {
  try {
    validate(p);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(PhysicalParams, IstPresetIsTable21WithDerivedBeamProperties) {
  const PhysicalParams p = preset("ist");
  EXPECT_DOUBLE_EQ(p.beam_length_m, 0.5);
  EXPECT_DOUBLE_EQ(p.hub_radius_m, 0.075);
  EXPECT_NEAR(p.mass_per_length_kg_m(), 7850 * 0.001 * 0.02, 1e-15);
  EXPECT_NEAR(p.flexural_rigidity_n_m2(), 209e9 * 0.02 * 1e-9 / 12, 1e-12);
  // Clamped-free first frequency 1.8751^2 sqrt(EI / (rho A L^4)) = Table 2.1's 20.95 rad/s.
  const double w1 =
      1.87510407 * 1.87510407 *
      std::sqrt(p.flexural_rigidity_n_m2() / (p.mass_per_length_kg_m() * std::pow(0.5, 4)));
  EXPECT_NEAR(w1, 20.95, 0.01);
}

TEST(PhysicalParams, BadValuesNameTheParameterAndTheExpectation) {
  PhysicalParams p = preset("ist");
  p.beam_length_m = -0.5;
  EXPECT_NE(error_of(p).find("beam_length_m"), std::string::npos);
  EXPECT_NE(error_of(p).find("> 0"), std::string::npos);
  p = preset("ist");
  p.youngs_modulus_pa = NAN;
  EXPECT_NE(error_of(p).find("youngs_modulus_pa"), std::string::npos);
  p = preset("ist");
  p.beam_width_m = 0.0;
  EXPECT_NE(error_of(p).find("beam_width_m"), std::string::npos);
  p = preset("ist");
  p.gauge_positions_m = {0.045, 0.7};
  EXPECT_NE(error_of(p).find("gauge_positions_m[1]"), std::string::npos);
  p = preset("ist");
  p.modal_damping_ratios = {0.01, 1.5};
  EXPECT_NE(error_of(p).find("modal_damping_ratios[1]"), std::string::npos);
  EXPECT_EQ(error_of(preset("ist-rig")), "");
}

TEST(PhysicalParams, UnknownPresetListsTheKnownOnes) {
  try {
    preset("ist2");
    FAIL() << "expected an exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'ist2'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("ist-rig"), std::string::npos);
  }
}

}  // namespace
}  // namespace flexid::model
