#include "flexid/datasets/excitation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <set>

#include "flexid_test/error_of.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

using flexid::test::error_of;

TEST(Excitation, StepSwitchesExactlyAtTheSampleInstantOfItsStart) {
  const Excitation e = Excitation::parse("step:amplitude=-0.05,start=0.1");
  EXPECT_EQ(e.target(), ExcitationTarget::kTorque);
  const auto v = sample_excitation(e, 5e-4, 400);
  EXPECT_EQ(v[199], 0.0);    // t = 0.0995
  EXPECT_EQ(v[200], -0.05);  // t = 0.1 (k * Ts rounding must not delay the edge)
  EXPECT_EQ(e.spec(), "step:amplitude=-0.05,start=0.1,offset=0");
  EXPECT_EQ(e.peak(), 0.05);
}

TEST(Excitation, PulseTrainHasWidthPeriodAndCount) {
  const Excitation e = Excitation::parse("pulse:amplitude=1,width=0.002,period=0.01,count=2");
  const auto v = sample_excitation(e, 1e-3, 40);
  double sum = 0;
  for (double x : v) sum += x;
  EXPECT_EQ(sum, 4.0);  // two pulses of two samples each
  EXPECT_EQ(v[0], 1.0);
  EXPECT_EQ(v[1], 1.0);
  EXPECT_EQ(v[2], 0.0);
  EXPECT_EQ(v[10], 1.0);
  EXPECT_EQ(v[20], 0.0);
}

TEST(Excitation, JointSquareWaveOfSeedChapter5WithDefaultPdGains) {
  const Excitation e = Excitation::parse("joint-square:amplitude=0.02,period=64");
  EXPECT_EQ(e.target(), ExcitationTarget::kJointReference);
  EXPECT_EQ(e.joint_pd().kp_n_m_per_rad, 600.0);
  EXPECT_EQ(e.joint_pd().kv_n_m_s_per_rad, 8.0);
  EXPECT_EQ(e.value(0.0), 0.02);
  EXPECT_EQ(e.value(31.999), 0.02);
  EXPECT_EQ(e.value(32.0), 0.0);
  EXPECT_EQ(e.value(64.0), 0.02);
  const Excitation g = Excitation::parse("joint-step:amplitude=0.1,kp=4,kv=0.03");
  EXPECT_EQ(g.joint_pd().kp_n_m_per_rad, 4.0);
}

TEST(Excitation, LinearChirpHasTheInstantaneousFrequencyOfItsSweep) {
  // Zero crossings of sin(2 pi phi(t)) are where phi = n/2: count them over the sweep:
  // phi(T) = (f0 + f1) T / 2 cycles in total.
  const Excitation e = Excitation::parse("chirp:amplitude=0.1,f0=1,f1=21,length=2");
  const auto v = sample_excitation(e, 1e-5, 200000);
  int crossings = 0;
  for (std::size_t k = 1; k < v.size(); ++k) crossings += (v[k - 1] < 0) != (v[k] < 0);
  EXPECT_NEAR(crossings, 2 * (1 + 21) * 2 / 2, 1);
  EXPECT_EQ(e.value(2.5), 0.0);
}

TEST(Excitation, LogChirpCoversTheSameCyclesAsItsClosedForm) {
  const Excitation e = Excitation::parse("chirp:amplitude=1,f0=1,f1=16,length=3,sweep=log");
  // phi(T) = f0 T (k - 1) / ln k with k = 16: 3 * 15 / ln 16 = 16.23 cycles.
  const auto v = sample_excitation(e, 1e-5, 300000);
  int crossings = 0;
  for (std::size_t k = 1; k < v.size(); ++k) crossings += (v[k - 1] < 0) != (v[k] < 0);
  EXPECT_NEAR(crossings, 2 * 3.0 * 15.0 / std::log(16.0), 1.5);
}

TEST(MaximumLengthSequence, VisitsEveryNonZeroStateAndIsBalanced) {
  for (int bits = 2; bits <= 16; ++bits) {
    const auto s = mls_sequence(bits);
    ASSERT_EQ(s.size(), (1u << bits) - 1) << bits;
    long ones = 0;
    for (auto b : s) ones += b;
    EXPECT_EQ(ones, 1L << (bits - 1)) << "bits " << bits;
    // Every window of `bits` consecutive bits (cyclically) is a distinct non-zero word.
    std::set<unsigned> words;
    for (std::size_t k = 0; k < s.size(); ++k) {
      unsigned w = 0;
      for (int j = 0; j < bits; ++j) w = (w << 1) | s[(k + j) % s.size()];
      words.insert(w);
    }
    EXPECT_EQ(words.size(), s.size()) << "bits " << bits;
    EXPECT_EQ(words.count(0u), 0u);
  }
}

TEST(MaximumLengthSequence, TwoValuedAutocorrelationOfThePrbsSignal) {
  // For an MLS of period N mapped to +-1 the periodic autocorrelation is N at lag 0 and -1
  // elsewhere: the white-noise-like property that makes PRBS a good identification input.
  const auto s = mls_sequence(7);
  const int n = static_cast<int>(s.size());
  for (int lag = 0; lag < n; ++lag) {
    int r = 0;
    for (int k = 0; k < n; ++k) r += (s[k] ? 1 : -1) * (s[(k + lag) % n] ? 1 : -1);
    EXPECT_EQ(r, lag == 0 ? n : -1) << "lag " << lag;
  }
}

TEST(Excitation, PrbsHoldsEachBitForHoldSeconds) {
  const Excitation e = Excitation::parse("prbs:amplitude=0.02,bits=5,hold=0.005");
  const auto bits = mls_sequence(5);
  const auto v = sample_excitation(e, 1e-3, 31 * 5 * 2);
  for (std::size_t k = 0; k < v.size(); ++k) {
    EXPECT_EQ(v[k], bits[(k / 5) % 31] ? 0.02 : -0.02) << k;
  }
}

TEST(Excitation, MultisinePeakIsTheAmplitudeAndSpectrumIsFlatOnHarmonicsOfF0) {
  const Excitation e = Excitation::parse("multisine:amplitude=0.02,f0=0.5,f1=80,count=40");
  const double ts = 1e-3;
  const int n = 2000;  // one period, 1/f0
  const auto v = sample_excitation(e, ts, n);
  double peak = 0.0;
  for (double x : v) peak = std::max(peak, std::abs(x));
  EXPECT_NEAR(peak, 0.02, 0.02 * 0.005);
  EXPECT_LE(peak, 0.02 * (1 + 1e-12));
  // DFT over one period: energy only at the chosen harmonics, all of equal magnitude.
  std::vector<double> mag;
  int lines = 0;
  for (int h = 1; h <= 160; ++h) {
    std::complex<double> c = 0;
    for (int k = 0; k < n; ++k) c += v[k] * std::polar(1.0, -2 * std::numbers::pi * h * k / n);
    const double a = 2.0 * std::abs(c) / n;
    if (a > 1e-9) {
      mag.push_back(a);
      ++lines;
    }
  }
  EXPECT_EQ(lines, 40);
  for (double a : mag) EXPECT_NEAR(a, mag.front(), 1e-9);
}

// Amplitudes at harmonics 1..h_max of one sampled period (2 |DFT| / n).
std::vector<double> line_amplitudes(const std::vector<double>& v, int h_max) {
  const int n = static_cast<int>(v.size());
  std::vector<double> a(static_cast<std::size_t>(h_max) + 1, 0.0);
  for (int h = 1; h <= h_max; ++h) {
    std::complex<double> c = 0;
    for (int k = 0; k < n; ++k) c += v[k] * std::polar(1.0, -2 * std::numbers::pi * h * k / n);
    a[static_cast<std::size_t>(h)] = 2.0 * std::abs(c) / n;
  }
  return a;
}

TEST(Excitation, CrestDesignLowersTheCrestFactorAndKeepsTheSpectrumFlat) {
  // 80 consecutive harmonics: Schroeder's phases give 1.69, clipping brings them to ~1.44
  // (a sine alone has sqrt 2 = 1.414).
  const Excitation schroeder =
      Excitation::parse("multisine:amplitude=0.02,f0=0.5,f1=40,count=80,spacing=linear");
  const Excitation crest = Excitation::parse(
      "multisine:amplitude=0.02,f0=0.5,f1=40,count=80,spacing=linear,phases=crest");
  EXPECT_GT(schroeder.crest_factor(), 1.6);
  EXPECT_LT(crest.crest_factor(), 1.5);
  EXPECT_LT(crest.crest_factor(), schroeder.crest_factor() - 0.2);
  const auto v = sample_excitation(crest, 1e-3, 2000);  // one period
  double peak = 0.0, square = 0.0;
  for (double x : v) {
    peak = std::max(peak, std::abs(x));
    square += x * x;
  }
  EXPECT_NEAR(peak, 0.02, 0.02 * 0.005);
  // The crest factor the excitation reports is the sampled signal's.
  EXPECT_NEAR(peak / std::sqrt(square / v.size()), crest.crest_factor(), 0.01);
  const std::vector<double> a = line_amplitudes(v, 120);
  for (int h = 1; h <= 80; ++h) EXPECT_NEAR(a[h], a[1], 1e-9) << h;
  for (int h = 81; h <= 120; ++h) EXPECT_LT(a[h], 1e-9) << h;
}

TEST(Excitation, OneComponentMultisineHasTheCrestFactorOfASine) {
  EXPECT_NEAR(Excitation::parse("multisine:amplitude=1,f0=2,f1=2,count=1").crest_factor(),
              std::sqrt(2.0), 1e-4);
  EXPECT_TRUE(std::isnan(Excitation::parse("step:amplitude=1").crest_factor()));
}

TEST(Excitation, OddMultisineExcitesOnlyOddHarmonics) {
  const Excitation e = Excitation::parse(
      "multisine:amplitude=0.02,f0=0.5,f1=40,count=40,spacing=linear,lines=odd,phases=crest");
  ASSERT_EQ(e.harmonics().size(), 40u);
  for (double h : e.harmonics()) EXPECT_EQ(std::fmod(h, 2.0), 1.0) << h;
  const std::vector<double> a = line_amplitudes(sample_excitation(e, 1e-3, 2000), 80);
  for (int h = 2; h <= 80; h += 2) EXPECT_LT(a[h], 1e-9) << h;
  EXPECT_NE(error_of([] {
              Excitation::parse("multisine:amplitude=1,f0=0.5,f1=40,count=41,lines=odd");
            }).find("at most 40 components (the odd harmonics"),
            std::string::npos);
}

TEST(Excitation, RandomOddMultisineLeavesOneLineOfEachGroupOutReproducibly) {
  const std::string spec =
      "multisine:amplitude=0.02,f0=0.5,f1=40,count=40,spacing=linear,lines=random-odd";
  const Excitation a = Excitation::parse(spec);
  const Excitation b = Excitation::parse(spec);
  const Excitation c = Excitation::parse(spec + ",seed=7");
  ASSERT_EQ(a.harmonics().size(), 30u);  // 10 groups of 4 odd lines, one out of each
  EXPECT_EQ(a.harmonics(), b.harmonics());
  EXPECT_NE(a.harmonics(), c.harmonics());
  for (int g = 0; g < 10; ++g) {
    int in_group = 0;
    for (double h : a.harmonics()) in_group += (h >= 8 * g + 1 && h <= 8 * g + 7) ? 1 : 0;
    EXPECT_EQ(in_group, 3) << "group " << g;
  }
  EXPECT_NE(a.spec().find("lines=random-odd"), std::string::npos) << a.spec();
  EXPECT_NE(a.spec().find("seed=1"), std::string::npos) << a.spec();
  EXPECT_NE(error_of([&] { Excitation::parse(spec + ",group=1"); }).find("parameter 'group'"),
            std::string::npos);
  // A seed means nothing to Schroeder phases on every line: named as unknown, not ignored.
  EXPECT_NE(error_of([] {
              Excitation::parse("multisine:amplitude=1,f0=0.5,f1=40,count=4,seed=3");
            }).find("unknown parameter 'seed'"),
            std::string::npos);
}

TEST(Excitation, RandomPhasesAreReproducibleFromTheSeed) {
  const std::string spec = "multisine:amplitude=0.02,f0=0.5,f1=40,count=20,phases=random";
  const auto a = sample_excitation(Excitation::parse(spec), 1e-3, 500);
  const auto b = sample_excitation(Excitation::parse(spec), 1e-3, 500);
  const auto c = sample_excitation(Excitation::parse(spec + ",seed=2"), 1e-3, 500);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

TEST(Excitation, CsvTableIsHeldBetweenItsTimeStamps) {
  flexid::test::TempDir dir;
  const std::string headed = dir.write("u.csv", "time_s,torque_cmd_Nm\n0,1\n0.5,2\n1,3\n");
  const Excitation e = Excitation::parse("csv:" + headed);
  EXPECT_EQ(e.value(0.0), 1.0);
  EXPECT_EQ(e.value(0.49), 1.0);
  EXPECT_EQ(e.value(0.5), 2.0);
  EXPECT_EQ(e.value(7.0), 3.0);
  EXPECT_EQ(e.peak(), 3.0);
  const std::string plain = dir.write("u.txt", "0 0.1\n0.002 0.2\n");
  EXPECT_EQ(Excitation::parse("csv:" + plain + ",column=torque_Nm").value(0.0025), 0.2);
}

TEST(Excitation, BadSpecsNameTheParameterAndWhatWasExpected) {
  EXPECT_NE(error_of([] { Excitation::parse("stepp:amplitude=1"); }).find("did you mean 'step'"),
            std::string::npos);
  EXPECT_NE(error_of([] { Excitation::parse("step"); }).find("missing parameter 'amplitude'"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              Excitation::parse("step:amplitude=x");
            }).find("parameter 'amplitude': expected a finite number, got 'x'"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              Excitation::parse("step:amplitude=1,strat=2");
            }).find("unknown parameter 'strat' for step (did you mean 'start'?)"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              Excitation::parse("pulse:amplitude=1,width=2,period=1");
            }).find("0 < width < period"),
            std::string::npos);
  EXPECT_NE(
      error_of([] { Excitation::parse("step:amplitude=1,kp=3"); }).find("unknown parameter 'kp'"),
      std::string::npos);
  EXPECT_NE(
      error_of([] { Excitation::parse("prbs:amplitude=1,hold=0.001,bits=40"); }).find("2..20"),
      std::string::npos);
  EXPECT_NE(
      error_of([] { Excitation::parse("csv:/nonexistent/u.csv"); }).find("/nonexistent/u.csv"),
      std::string::npos);
}

}  // namespace
}  // namespace flexid::datasets
