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

// The ist-rig parameters without the joint's Coulomb and static friction (at the small torques
// an open-loop log allows, they make the hub stick and slip) and with the given viscous
// friction, simulated for 20 s under a 0.02 N m PRBS on 4 elements into dir/p.csv.
void simulate_frictionless_prbs(const TempDir& dir, double viscous_n_m_s_per_rad = 0.0) {
  {
    std::ofstream p(dir.file("rig.yaml"));
    p << "beam_length_m: 0.5\nbeam_width_m: 0.001\nbeam_height_m: 0.02\n"
         "beam_density_kg_m3: 7850\nyoungs_modulus_pa: 2.09e11\nhub_radius_m: 0.075\n"
         "hub_inertia_kg_m2: 0.00132\ntip_mass_kg: 0\ntip_inertia_kg_m2: 0\n"
         "damping_model: modal\nmodal_damping_ratios: [0.01, 0.02]\n"
         "rayleigh_mass_coefficient_per_s: 0\nrayleigh_stiffness_coefficient_s: 0\n"
         "joint_viscous_friction_n_m_s_per_rad: "
      << viscous_n_m_s_per_rad
      << "\njoint_coulomb_friction_n_m: 0\n"
         "joint_static_friction_n_m: 0\ntorque_limit_n_m: 2\n"
         "gauge_positions_m: [0.045, 0.18, 0.32]\n";
  }
  const auto r = run_flexid("simulate --params " + dir.file("rig.yaml") +
                            " --input prbs:amplitude=0.02,hold=0.005,bits=12 --duration 20 "
                            "--elements 4 --out " +
                            dir.file("p.csv"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
}

// A 20 s open-loop PRBS log of the simulated rig (4 elements; without the joint's Coulomb and
// static friction, which at this torque would make the hub stick and slip, and without its
// viscous friction, so the damping is the parameter file's modal ratios): --modes 2 gives the
// model's first two flexible modes to 0.5 % in frequency and 10 % in damping, the stabilization
// diagram and modes as CSV, and the same modes in the JSON summary.
TEST(FrfCli, ModesOfASimulatedPrbsLogAreTheModelsFlexibleModes) {
  TempDir dir;
  simulate_frictionless_prbs(dir);
  const auto e = result_of("frf " + dir.file("p.csv") +
                           " --output gauge1_per_m,gauge2_per_m,gauge3_per_m,joint_angle_rad"
                           " --modes 2 --band 1:60 --modes-out " +
                           dir.file("modes.csv") + " --stabilization-out " + dir.file("stab.csv"));
  const auto model = result_of("model --params " + dir.file("rig.yaml") + " --elements 4");
  const auto& modal = e["modal"];
  EXPECT_EQ(modal["data"], "record");
  ASSERT_EQ(modal["modes"].size(), 2u) << modal;
  const double zeta[2] = {0.01, 0.02};
  for (int m = 0; m < 2; ++m) {
    const double f_model =
        model["natural_frequencies_rad_s"][m].get<double>() / (2 * 3.14159265358979323846);
    const auto& mode = modal["modes"][m];
    EXPECT_NEAR(mode["frequency_hz"].get<double>() / f_model, 1.0, 0.005) << mode;
    EXPECT_NEAR(mode["damping_ratio"].get<double>() / zeta[m], 1.0, 0.10) << mode;
    // The largest residue of the first mode is at the root gauge; the shape is +1 there.
    EXPECT_EQ(mode["shape"].size(), 4u);
  }
  EXPECT_DOUBLE_EQ(modal["modes"][0]["shape"]["gauge1_per_m"].get<double>(), 1.0);
  // The files: a row per mode; a row per in-band pole of every order, with its marks.
  std::istringstream modes(slurp(dir.file("modes.csv")));
  std::string line;
  std::getline(modes, line);
  EXPECT_EQ(line.rfind("mode,frequency_hz,damping_ratio,frequency_spread_hz,damping_spread,"
                       "stable_orders,order_used,complexity,gauge1_per_m_residue_re,",
                       0),
            0u)
      << line;
  int rows = 0;
  while (std::getline(modes, line)) ++rows;
  EXPECT_EQ(rows, 2);
  std::istringstream stab(slurp(dir.file("stab.csv")));
  std::getline(stab, line);
  EXPECT_EQ(line, "order,frequency_hz,damping_ratio,stable_frequency,stable");
  int stable = 0, poles = 0;
  while (std::getline(stab, line)) {
    ++poles;
    stable += line.back() == '1';
  }
  EXPECT_GT(poles, 20);
  EXPECT_GT(stable, 10);
  // Modal options without --modes are refused.
  auto r = run_flexid("frf " + dir.file("p.csv") + " --band 1:60");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("add --modes"), std::string::npos) << r.output;
  r = run_flexid("frf " + dir.file("p.csv") + " --modes two");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--modes two: expected auto or a count"), std::string::npos);
}

// identify tfest on the same log: torque -> gauge1 with two pole pairs fitted to the local
// rational FRF (the default) gives the model's first two flexible modes to 0.5 % (the
// continuous model leaves out the ZOH's half-sample delay: 0.15 % at 24 Hz), and on Welch's
// FRF (one 16 s Hann segment, which smooths the 0.27 Hz-wide first resonance) to 2 %;
// and its model file feeds validate; torque -> tip with the rigid mode as two integrators
// feeds design inversion.
TEST(IdentifyTfestCli, AFittedTransferFunctionHasTheModelsModesAndFeedsValidateAndDesign) {
  TempDir dir;
  simulate_frictionless_prbs(dir, 0.002);  // the preset's viscous friction
  const auto fit =
      result_of("identify tfest " + dir.file("p.csv") +
                " --output gauge1_per_m --poles 4 --band 1:40 --out " + dir.file("g.yaml"));
  const auto welch = result_of("identify tfest " + dir.file("p.csv") +
                               " --output gauge1_per_m --poles 4 --band 1:40 --frf welch "
                               "--segment 16384");
  const auto model = result_of("model --params " + dir.file("rig.yaml") + " --elements 4");
  ASSERT_EQ(fit["modes"].size(), 2u) << fit;
  ASSERT_EQ(welch["modes"].size(), 2u) << welch;
  for (int m = 0; m < 2; ++m) {
    const double f_model =
        model["natural_frequencies_rad_s"][m].get<double>() / (2 * 3.14159265358979323846);
    EXPECT_NEAR(fit["modes"][m]["frequency_hz"].get<double>() / f_model, 1.0, 0.005) << fit;
    EXPECT_NEAR(welch["modes"][m]["frequency_hz"].get<double>() / f_model, 1.0, 0.02) << welch;
  }
  EXPECT_EQ(fit["termination"], "converged");
  EXPECT_EQ(fit["frf_method"], "local rational (degree 2, 11 bins)");
  EXPECT_EQ(welch["frf_method"], "H1 (S_uy/S_uu)");
  EXPECT_GT(fit["fit_percent"].get<double>(), 90.0);
  // and its model file feeds validate: the simulated model follows the log.
  const auto v = result_of("validate " + dir.file("g.yaml") + " " + dir.file("p.csv"));
  EXPECT_EQ(v["model_kind"], "state_space");
  EXPECT_GT(v["simulation_fit"]["percent"].get<double>(), 85.0) << v;
  auto r = run_flexid("identify tfest " + dir.file("p.csv") +
                      " --output tip_m --poles 4 --integrators 2 --band 1:40 --out " +
                      dir.file("tip.yaml"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run_flexid("design inversion --model " + dir.file("tip.yaml") + " --yf 0.1 --tf 1 --out " +
                 dir.file("ctl.yaml"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // Options of other methods, and tfest's own on them, are refused by name.
  r = run_flexid("identify tfest " + dir.file("p.csv") + " --orders 2,2,1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--orders do not apply"), std::string::npos) << r.output;
  r = run_flexid("identify arx " + dir.file("p.csv") + " --poles 4");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--poles apply to tfest only"), std::string::npos) << r.output;
  r = run_flexid("identify tfest " + dir.file("p.csv") + " --poles 2 --zeros 5");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("a proper model"), std::string::npos) << r.output;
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
