// flexid frf end to end: on the shipped closed-loop log (PD joint loop) the reference is the
// instrument and the resonances are the physical model's flexible modes; a multisine log's
// periods are averaged on its lines; the CSV is what docs/identification.md says; bad options
// name the flag.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_runner.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::slurp;
using flexid::test::TempDir;

nlohmann::json result_of(const std::string& args) {
  const auto r =
      flexid::test::run_shell(std::string(FLEXID_BINARY) + " " + args + " --format json", false);
  EXPECT_EQ(r.exit_code, 0) << args << "\n" << r.output;
  return nlohmann::json::parse(r.output)["result"];
}

// The shipped joint-loop log was simulated with ist-rig's one-element model under the PD loop:
// `frf` takes joint_ref_rad as the instrument by itself, and the two resonances it reads are
// the model's flexible modes (hub free), as `flexid model` computes them.
TEST(FrfCli, TheClosedLoopLogsResonancesAreTheModelsFlexibleModes) {
  const std::string log = std::string(FLEXID_SOURCE_DIR) + "/datasets/ist-joint-prbs-kp45.csv";
  const auto frf = result_of("frf " + log + " --output gauge1_per_m,joint_angle_rad");
  EXPECT_EQ(frf["method"], "reference as instrument (S_ry/S_ru)");
  EXPECT_EQ(frf["reference"], "joint_ref_rad");
  const auto model = result_of("model --preset ist-rig --elements 1");
  const auto modes = model["natural_frequencies_rad_s"];
  ASSERT_GE(modes.size(), 2u);
  for (const auto& out : frf["outputs"]) {
    const auto& peaks = out["peaks"];
    ASSERT_GE(peaks.size(), 2u) << out;
    for (int m = 0; m < 2; ++m) {
      const double f_model = modes[m].get<double>() / (2 * 3.14159265358979323846);
      // Bins are 0.88 Hz wide: within a bin of the model.
      EXPECT_NEAR(peaks[m]["frequency_hz"].get<double>(), f_model, 0.9) << out["output"];
      EXPECT_GT(peaks[m]["coherence"].get<double>(), 0.99);
    }
  }
  // Without the instrument: the torque's own spectra (biased by the loop), said so.
  const auto open = result_of("frf " + log + " --reference none --output gauge1_per_m");
  EXPECT_EQ(open["method"], "H1 (S_uy/S_uu)");
  EXPECT_TRUE(open["reference"].is_null());
}

// A multisine of 1 Hz period on the simulated rig: averaged over whole periods, the estimate is
// on the excited lines only; its first resonance is the model's first flexible mode to a line.
TEST(FrfCli, AMultisineLogIsAveragedOverItsPeriodsOnTheExcitedLines) {
  TempDir dir;
  auto r = run_flexid(
      "simulate --input multisine:amplitude=0.05,f0=1,f1=60,count=60,"
      "spacing=linear --duration 8 --out " +
      dir.file("m.csv"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto e = result_of("frf " + dir.file("m.csv") + " --output gauge1_per_m --period 1000 " +
                           "--skip-periods 2 --out " + dir.file("m-frf.csv"));
  EXPECT_EQ(e["method"], "periodic (Y/U averaged over 6 periods)");
  EXPECT_EQ(e["bins"], 60);
  const auto& out = e["outputs"][0];
  EXPECT_NEAR(out["peaks"][0]["frequency_hz"].get<double>(), 7.8, 0.6);
  // The CSV: a header and a row per line, 1 to 60 Hz; magnitude in dB of re/im.
  std::istringstream csv(slurp(dir.file("m-frf.csv")));
  std::string header, row;
  std::getline(csv, header);
  EXPECT_EQ(header,
            "frequency_hz,gauge1_per_m_re,gauge1_per_m_im,gauge1_per_m_mag_db,"
            "gauge1_per_m_phase_deg,gauge1_per_m_coherence,gauge1_per_m_std");
  int rows = 0;
  while (std::getline(csv, row)) {
    ++rows;
    double f, re, im, mag_db;
    char c;
    std::istringstream fields(row);
    fields >> f >> c >> re >> c >> im >> c >> mag_db;
    EXPECT_DOUBLE_EQ(f, rows);
    EXPECT_NEAR(mag_db, 20 * std::log10(std::hypot(re, im)), 1e-6);
  }
  EXPECT_EQ(rows, 60);
  // Never overwritten without --force.
  r = run_flexid("frf " + dir.file("m.csv") + " --period 1000 --out " + dir.file("m-frf.csv"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

TEST(FrfCli, BadOptionsAndColumnsAreNamed) {
  const std::string log = std::string(FLEXID_SOURCE_DIR) + "/datasets/ist-prbs.csv";
  auto r = run_flexid("frf " + log + " --segment 100000");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--segment 100000: expected 8 .. 5116"), std::string::npos) << r.output;
  r = run_flexid("frf " + log + " --output nosuch_m");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("no column 'nosuch_m'"), std::string::npos) << r.output;
  r = run_flexid("frf " + log + " --window kaiser");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  r = run_flexid("frf " + log + " --period 3000");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--period 3000"), std::string::npos) << r.output;
}

}  // namespace
