#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "cli_runner.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid_test/matrix_compare.hpp"

namespace flexid {
namespace {

using test::run_flexid;

TEST(FlexidModel, TextOutputShowsSeedPolesAndNonMinimumPhaseZeros) {
  const auto r = run_flexid("model --preset ist");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("49.0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("non-minimum phase"), std::string::npos) << r.output;
}

TEST(FlexidModel, YamlOutputHoldsTheDocumentedKeysAndSeedNumbers) {
  test::TempDir dir;
  const std::string out = dir.file("ist.yaml");
  const auto r = run_flexid("model --preset ist --format yaml --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // The physical model file (docs/model-format.md), with the matrices under details.
  const datasets::ModelFile file = datasets::load_model_file(out);
  EXPECT_EQ(file.kind, datasets::ModelKind::kPhysical);
  EXPECT_EQ(file.preset, "ist");
  EXPECT_EQ(file.outputs, (std::vector<std::string>{"tip_m"}));
  const auto doc = datasets::YamlReader::open(out).child("details");
  for (const char* key : {"mass_matrix_M", "stiffness_matrix_K", "damping_matrix_C", "A", "B", "C",
                          "D", "num", "den", "poles", "zeros"}) {
    EXPECT_TRUE(doc.has(key)) << key;
  }
  // Zeros of seed eq. (3.16): +-49.77, +-225.29 (real, imaginary part 0).
  const Eigen::MatrixXd z = doc.matrix("zeros");
  ASSERT_EQ(z.rows(), 4);
  ASSERT_EQ(z.cols(), 2);
  Eigen::VectorXcd zeros(4), expected(4);
  for (int i = 0; i < 4; ++i) zeros(i) = {z(i, 0), z(i, 1)};
  expected << 49.7712, -49.7712, 225.2893, -225.2893;
  EXPECT_TRUE(test::roots_near(zeros, expected, 0.005));
  EXPECT_EQ(doc.matrix("A").rows(), 6);
  // Refuses to overwrite without --force.
  const auto again = run_flexid("model --preset ist --format yaml --out " + out);
  EXPECT_NE(again.exit_code, 0);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  EXPECT_EQ(run_flexid("model --preset ist --format yaml --force --out " + out).exit_code, 0);
}

TEST(FlexidModel, MoreElementsAddStatesAndGaugeOutputsWork) {
  test::TempDir dir;
  const auto r = run_flexid("model --preset ist --elements 4 --output gauge1 --format yaml --out " +
                            dir.file("m.yaml"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto doc = datasets::YamlReader::open(dir.file("m.yaml")).child("details");
  EXPECT_EQ(doc.matrix("A").rows(), 2 * (1 + 2 * 4));
  EXPECT_EQ(doc.matrix("C").cols(), 2 * (1 + 2 * 4));
  EXPECT_EQ(datasets::load_model_file(dir.file("m.yaml")).elements, 4);
}

TEST(FlexidModel, OutputsNeverFollowAPlantedSymlinkAndAre0644WhateverTheUmask) {
  // The text and report writer used `OUT.tmp`, a predictable name opened through whatever was
  // there: a symlink planted under it made `flexid model --out m.txt` write into its target.
  test::TempDir dir;
  namespace fs = std::filesystem;
  const std::string victim = dir.file("victim"), out = dir.file("m.txt");
  std::ofstream(victim) << "precious\n";
  fs::create_symlink(victim, out + ".tmp");
  const test::CommandResult r = test::run_flexid("model --preset ist --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(test::slurp(victim), "precious\n");
  EXPECT_NE(test::slurp(out).find("poles"), std::string::npos);
  // A dangling symlink at the output is an existing file: refused without --force, its target
  // never created; with --force the link itself is replaced.
  const std::string link = dir.file("link.txt"), target = dir.file("target.txt");
  fs::create_symlink(target, link);
  EXPECT_EQ(test::run_flexid("model --preset ist --out " + link).exit_code, 2);
  EXPECT_FALSE(fs::exists(target));
  ASSERT_EQ(test::run_flexid("model --preset ist --force --out " + link).exit_code, 0);
  EXPECT_FALSE(fs::exists(target));
  EXPECT_FALSE(fs::is_symlink(link));
  // Mode 0644 under a restrictive umask, for text and YAML outputs alike.
  for (const std::string& f : {dir.file("p.txt"), dir.file("p.yaml")}) {
    const std::string format = f.back() == 'l' ? " --format yaml" : "";
    ASSERT_EQ(std::system(("umask 077 && " + std::string(FLEXID_BINARY) + " model --preset ist" +
                           format + " --out " + f + " 2>/dev/null")
                              .c_str()),
              0);
    EXPECT_EQ(fs::status(f).permissions() & fs::perms::all,
              fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read |
                  fs::perms::others_read)
        << f;
  }
}

TEST(FlexidModel, BadInputEndsWithAClearErrorAndNonZeroExit) {
  const auto bad_preset = run_flexid("model --preset nope");
  EXPECT_NE(bad_preset.exit_code, 0);
  EXPECT_NE(bad_preset.output.find("unknown preset 'nope'"), std::string::npos)
      << bad_preset.output;
  const auto bad_n = run_flexid("model --elements 0");
  EXPECT_NE(bad_n.exit_code, 0);
  EXPECT_NE(bad_n.output.find("elements"), std::string::npos) << bad_n.output;
  const auto bad_output = run_flexid("model --output elbow");
  EXPECT_NE(bad_output.exit_code, 0);
  EXPECT_NE(bad_output.output.find("elbow"), std::string::npos) << bad_output.output;

  test::TempDir dir;
  const std::string params = dir.file("p.yaml");
  {
    std::ofstream f(params);
    f << "beam_lenght_m: 0.5\n";
  }
  const auto misspelled = run_flexid("model --params " + params);
  EXPECT_NE(misspelled.exit_code, 0);
  EXPECT_NE(misspelled.output.find("beam_lenght_m"), std::string::npos) << misspelled.output;
}

}  // namespace
}  // namespace flexid
