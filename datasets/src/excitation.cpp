#include "flexid/datasets/excitation.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <complex>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <numbers>
#include <optional>
#include <random>
#include <stdexcept>

#include "file_util.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/fft.hpp"

namespace flexid::datasets {

struct Excitation::Signal {
  virtual ~Signal() = default;
  /// Value at tau = t - start >= 0 (without offset).
  virtual double at(double tau) const = 0;
  double start = 0.0, offset = 0.0;
};

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;
// Sample instants k * Ts carry rounding error; switching instants (start, pulse edges, PRBS bit
// boundaries) that coincide with a sample instant must switch at that sample, not one later.
constexpr double kEdgeTolerance = 1e-9;

struct Step : Excitation::Signal {
  double amplitude;
  double at(double) const override { return amplitude; }
};

struct Pulse : Excitation::Signal {
  double amplitude, width, period;
  long count;  // 0: unlimited
  double at(double tau) const override {
    const double k = std::floor(tau / period + kEdgeTolerance);
    if (count > 0 && k >= count) return 0.0;
    return tau - k * period < width - kEdgeTolerance * period ? amplitude : 0.0;
  }
};

struct Sine : Excitation::Signal {
  double amplitude, frequency, phase;
  double at(double tau) const override {
    return amplitude * std::sin(kTwoPi * frequency * tau + phase);
  }
};

struct Chirp : Excitation::Signal {
  double amplitude, f0, f1, length;
  bool log_sweep;
  double at(double tau) const override {
    if (tau >= length) return 0.0;
    double cycles;
    if (log_sweep) {
      const double k = f1 / f0;
      cycles = f0 * length / std::log(k) * (std::pow(k, tau / length) - 1.0);
    } else {
      cycles = f0 * tau + 0.5 * (f1 - f0) * tau * tau / length;
    }
    return amplitude * std::sin(kTwoPi * cycles);
  }
};

struct Prbs : Excitation::Signal {
  double amplitude, hold;
  std::vector<unsigned char> bits;
  double at(double tau) const override {
    const auto k = static_cast<std::size_t>(std::floor(tau / hold + kEdgeTolerance)) % bits.size();
    return bits[k] ? amplitude : -amplitude;
  }
};

struct Multisine : Excitation::Signal {
  double f0, scale;
  std::vector<double> harmonics, phases;
  double unit(double tau) const {
    double s = 0.0;
    for (std::size_t i = 0; i < harmonics.size(); ++i) {
      s += std::cos(kTwoPi * harmonics[i] * f0 * tau + phases[i]);
    }
    return s;
  }
  double at(double tau) const override { return scale * unit(tau); }
};

struct Table : Excitation::Signal {
  std::vector<double> t, v;
  double at(double tau) const override {
    // Zero-order hold: the value of the last sample at or before t; 0 before the first.
    const double time = tau + start;
    const auto it = std::upper_bound(t.begin(), t.end(), time + kEdgeTolerance);
    if (it == t.begin()) return 0.0;
    return v[static_cast<std::size_t>(it - t.begin()) - 1];
  }
};

struct Zero : Excitation::Signal {
  double at(double) const override { return 0.0; }
};

// key=value list of one spec with typed, checked access.
class Params {
 public:
  Params(std::string spec, std::string kind, std::string_view list)
      : spec_(std::move(spec)), kind_(std::move(kind)) {
    std::size_t pos = 0;
    while (pos <= list.size() && !list.empty()) {
      const std::size_t c = list.find(',', pos);
      const std::string_view item =
          list.substr(pos, c == std::string_view::npos ? std::string_view::npos : c - pos);
      const std::size_t eq = item.find('=');
      if (eq == std::string_view::npos || eq == 0) {
        fail("'" + std::string(item) + "' is not key=value");
      }
      const std::string key(item.substr(0, eq));
      if (!values_.emplace(key, std::string(item.substr(eq + 1))).second) {
        fail("parameter '" + key + "' given twice");
      }
      order_.push_back(key);
      if (c == std::string_view::npos) break;
      pos = c + 1;
    }
  }
  [[noreturn]] void fail(const std::string& what) const {
    throw std::invalid_argument("input spec '" + spec_ + "': " + what);
  }
  double number(const std::string& key, std::optional<double> fallback = std::nullopt) {
    known_.push_back(key);
    const auto it = values_.find(key);
    if (it == values_.end()) {
      if (!fallback) {
        // A misspelt parameter shows up as a missing one: name the typo instead.
        for (const auto& given : order_) {
          if (closest_key(given, {key}) == key) {
            fail("unknown parameter '" + given + "' for " + kind_ + " (did you mean '" + key +
                 "'?)");
          }
        }
        fail("missing parameter '" + key + "' for " + kind_);
      }
      canonical_.emplace_back(key, detail::format_double(*fallback));
      return *fallback;
    }
    double v = 0.0;
    const std::string& s = it->second;
    const char* b = s.data() + (!s.empty() && s[0] == '+');
    const auto r = std::from_chars(b, s.data() + s.size(), v);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v)) {
      fail("parameter '" + key + "': expected a finite number, got '" + s + "'");
    }
    canonical_.emplace_back(key, detail::format_double(v));
    return v;
  }
  std::string text(const std::string& key, const std::vector<std::string>& choices) {
    known_.push_back(key);
    const auto it = values_.find(key);
    const std::string v = it == values_.end() ? choices.front() : it->second;
    if (std::find(choices.begin(), choices.end(), v) == choices.end()) {
      std::string list;
      for (const auto& c : choices) list += (list.empty() ? "" : " or ") + c;
      fail("parameter '" + key + "': expected " + list + ", got '" + v + "'");
    }
    canonical_.emplace_back(key, v);
    return v;
  }
  void require(bool ok, const std::string& key, const std::string& expected) const {
    if (!ok) {
      fail("parameter '" + key + "': expected " + expected + ", got '" +
           (values_.count(key) ? values_.at(key) : std::string("(default)")) + "'");
    }
  }
  /// Throws for keys no accessor asked for.
  void finish() const {
    for (const auto& k : order_) {
      if (std::find(known_.begin(), known_.end(), k) == known_.end()) {
        const std::string near = closest_key(k, known_);
        std::string list;
        for (const auto& c : known_) list += (list.empty() ? "" : ", ") + c;
        fail("unknown parameter '" + k + "' for " + kind_ +
             (near.empty() ? std::string() : " (did you mean '" + near + "'?)") +
             "; parameters: " + list);
      }
    }
  }
  std::string canonical() const {
    std::string s;
    for (const auto& [k, v] : canonical_) s += (s.empty() ? "" : ",") + k + "=" + v;
    return s;
  }
  bool has(const std::string& key) const { return values_.count(key) > 0; }

 private:
  std::string spec_, kind_;
  std::map<std::string, std::string> values_;
  std::vector<std::string> order_, known_;
  std::vector<std::pair<std::string, std::string>> canonical_;
};

const std::vector<std::string>& kinds() {
  static const std::vector<std::string> k = {"step", "pulse",     "square", "sine", "chirp",
                                             "prbs", "multisine", "zero",   "csv"};
  return k;
}

// Taps (1-based bit positions) of maximal-length Fibonacci LFSRs, 2..24 bits.
const std::vector<int>& taps(int bits) {
  static const std::vector<std::vector<int>> table = {{},
                                                      {},
                                                      {2, 1},
                                                      {3, 2},
                                                      {4, 3},
                                                      {5, 3},
                                                      {6, 5},
                                                      {7, 6},
                                                      {8, 6, 5, 4},
                                                      {9, 5},
                                                      {10, 7},
                                                      {11, 9},
                                                      {12, 11, 10, 4},
                                                      {13, 12, 11, 8},
                                                      {14, 13, 12, 2},
                                                      {15, 14},
                                                      {16, 15, 13, 4},
                                                      {17, 14},
                                                      {18, 11},
                                                      {19, 18, 17, 14},
                                                      {20, 17},
                                                      {21, 19},
                                                      {22, 21},
                                                      {23, 18},
                                                      {24, 23, 22, 17}};
  return table.at(static_cast<std::size_t>(bits));
}

// One period of sum_i cos(2 pi h_i t / N + phi_i) on synth's N points (the c2r transform of
// e^{j phi} / 2 at the harmonics) into synth.output(); returns its peak |value|. Its rms is
// sqrt(K / 2) for K distinct harmonics whatever the phases: the crest factor is peak / that.
double synthesize_period(model::RealInverseFft& synth, const std::vector<double>& harmonics,
                         const std::vector<double>& phases) {
  std::fill(synth.input(), synth.input() + synth.bins(), std::complex<double>(0.0));
  for (std::size_t i = 0; i < harmonics.size(); ++i) {
    synth.input()[static_cast<int>(harmonics[i])] = std::polar(0.5, phases[i]);
  }
  synth.execute();
  double peak = 0.0;
  for (int t = 0; t < synth.size(); ++t) peak = std::max(peak, std::abs(synth.output()[t]));
  return peak;
}

// Phases of a multisine with equal amplitudes at the given harmonics that lower its crest factor,
// from `start`: iterative clipping (Van der Ouderaa, van Brussel and Renneboog, 1988). On an
// oversampled grid of one period the signal is clipped at a fraction of its peak, the clipped
// signal's phases at the excited lines kept and its amplitudes reset; the clipping level comes
// closer to the peak whenever 30 passes bring no improvement. The best phases seen are returned.
std::vector<double> low_crest_phases(const std::vector<double>& harmonics,
                                     std::vector<double> start) {
  const int top = static_cast<int>(harmonics.back());
  int n = 64;
  while (n < 16 * top) n *= 2;
  model::RealInverseFft synth(n);
  model::RealFft analyse(n);
  // The rms does not depend on the phases: the lowest peak is the lowest crest factor.
  std::vector<double> best = start, ph = std::move(start);
  double best_peak = std::numeric_limits<double>::infinity();
  double level = 0.85;  // clip at this fraction of the peak
  int stale = 0;
  // 600 passes reach the plateau on up to a few thousand lines; on the largest grids fewer (each
  // pass is two FFTs of n), at least 60.
  const int passes = static_cast<int>(
      std::clamp(3e8 / (static_cast<double>(n) * std::log2(static_cast<double>(n))), 60.0, 600.0));
  for (int it = 0; it < passes && level < 0.999; ++it) {
    const double peak = synthesize_period(synth, harmonics, ph);
    if (peak < best_peak * (1.0 - 1e-6)) {
      best_peak = peak;
      best = ph;
      stale = 0;
    } else if (++stale >= 30) {
      level = 0.5 * (1.0 + level);
      stale = 0;
    }
    const double clip = level * peak;
    for (int t = 0; t < n; ++t) {
      analyse.input()[t] = std::clamp(synth.output()[t], -clip, clip);
    }
    analyse.execute();
    for (std::size_t i = 0; i < harmonics.size(); ++i) {
      ph[i] = std::arg(analyse.output()[static_cast<int>(harmonics[i])]);
    }
  }
  return best;
}

std::shared_ptr<Table> read_table(const Params& p, const std::string& path,
                                  const std::string& column) {
  std::string first;
  {
    const std::string text = detail::read_whole_file(path).substr(0, 4096);
    first = text.substr(0, text.find('\n'));
  }
  Dataset d;
  const bool header =
      !first.empty() && (std::isalpha(static_cast<unsigned char>(first[0])) || first[0] == '\xEF');
  LogReadOptions lax;
  lax.jitter_tolerance = 1e12;  // an input table need not be uniformly sampled, only increasing
  if (header) {
    d = read_log(path, lax);
  } else {
    PlainFormat f;
    f.columns = {"time_s", column};
    f.sample_period_s = 1.0;
    f.jitter_tolerance = 1e12;
    d = read_plain_log(path, f);
  }
  if (!d.has(column)) {
    p.fail("file '" + path + "' has no column '" + column + "'");
  }
  auto t = std::make_shared<Table>();
  const Eigen::VectorXd time = d.time(), v = d.column(column);
  t->t.assign(time.data(), time.data() + time.size());
  t->v.assign(v.data(), v.data() + v.size());
  return t;
}

}  // namespace

std::vector<unsigned char> mls_sequence(int bits, unsigned state) {
  if (bits < 2 || bits > 24) {
    throw std::invalid_argument("PRBS register length must be 2..24 bits, got " +
                                std::to_string(bits));
  }
  const unsigned mask = (1u << bits) - 1u;
  state &= mask;
  if (state == 0)
    throw std::invalid_argument("PRBS initial state must be non-zero (masked to bits)");
  const auto& t = taps(bits);
  std::vector<unsigned char> out(mask);
  for (unsigned k = 0; k < mask; ++k) {
    out[k] = static_cast<unsigned char>(state & 1u);
    unsigned fb = 0;
    for (int tap : t) fb ^= (state >> (bits - tap)) & 1u;
    state = (state >> 1) | (fb << (bits - 1));
  }
  return out;
}

Excitation Excitation::parse(std::string_view spec_in) {
  const std::string spec(spec_in);
  std::string_view s = spec_in;
  Excitation e;
  if (s.starts_with("joint-")) {
    e.target_ = ExcitationTarget::kJointReference;
    s.remove_prefix(6);
  }
  const std::size_t colon = s.find(':');
  e.kind_ = std::string(s.substr(0, colon));
  const std::string_view rest =
      colon == std::string_view::npos ? std::string_view() : s.substr(colon + 1);
  if (std::find(kinds().begin(), kinds().end(), e.kind_) == kinds().end()) {
    std::string list;
    for (const auto& k : kinds()) list += (list.empty() ? "" : ", ") + k;
    const std::string near = closest_key(e.kind_, kinds());
    throw std::invalid_argument("input spec '" + spec + "': unknown signal '" + e.kind_ + "'" +
                                (near.empty() ? std::string() : " (did you mean '" + near + "'?)") +
                                "; expected one of " + list +
                                ", optionally prefixed joint- for a joint-angle reference");
  }
  const bool joint = e.target_ == ExcitationTarget::kJointReference;
  const std::string unit = joint ? "rad" : "N m";

  std::string csv_path;
  std::string_view list = rest;
  if (e.kind_ == "csv") {
    // csv:PATH[,column=NAME]: the path runs up to an optional ",column=".
    const std::size_t c = rest.rfind(",column=");
    csv_path = std::string(rest.substr(0, c));
    list = c == std::string_view::npos ? std::string_view() : rest.substr(c + 1);
    if (csv_path.empty()) {
      throw std::invalid_argument("input spec '" + spec + "': expected csv:FILE[,column=NAME]");
    }
  }
  Params p(spec, (joint ? "joint-" : "") + e.kind_, list);
  std::shared_ptr<Signal> sig;
  double peak = 0.0;
  const auto positive = [&](const std::string& key, double v) {
    p.require(v > 0.0, key, "a value > 0");
  };

  if (e.kind_ == "step") {
    auto x = std::make_shared<Step>();
    x->amplitude = p.number("amplitude");
    peak = std::abs(x->amplitude);
    sig = x;
  } else if (e.kind_ == "pulse" || e.kind_ == "square") {
    auto x = std::make_shared<Pulse>();
    x->amplitude = p.number("amplitude");
    x->period = p.number("period");
    positive("period", x->period);
    if (e.kind_ == "pulse") {
      x->width = p.number("width");
      p.require(x->width > 0.0 && x->width < x->period, "width", "0 < width < period");
      const double count = p.number("count", 0.0);
      p.require(count >= 0.0 && count == std::floor(count), "count",
                "a whole number >= 0 (0: unlimited)");
      x->count = static_cast<long>(count);
    } else {
      const double duty = p.number("duty", 0.5);
      p.require(duty > 0.0 && duty < 1.0, "duty", "a fraction in (0, 1)");
      x->width = duty * x->period;
      x->count = 0;
    }
    peak = std::abs(x->amplitude);
    sig = x;
  } else if (e.kind_ == "sine") {
    auto x = std::make_shared<Sine>();
    x->amplitude = p.number("amplitude");
    x->frequency = p.number("frequency");
    positive("frequency", x->frequency);
    x->phase = p.number("phase", 0.0);
    peak = std::abs(x->amplitude);
    sig = x;
  } else if (e.kind_ == "chirp") {
    auto x = std::make_shared<Chirp>();
    x->amplitude = p.number("amplitude");
    x->f0 = p.number("f0");
    x->f1 = p.number("f1");
    x->length = p.number("length");
    positive("f0", x->f0);
    positive("f1", x->f1);
    positive("length", x->length);
    x->log_sweep = p.text("sweep", {"linear", "log"}) == "log";
    if (x->log_sweep) p.require(x->f1 != x->f0, "f1", "f1 != f0 for a logarithmic sweep");
    peak = std::abs(x->amplitude);
    sig = x;
  } else if (e.kind_ == "prbs") {
    auto x = std::make_shared<Prbs>();
    x->amplitude = p.number("amplitude");
    const double bits = p.number("bits", 10.0);
    p.require(bits >= 2 && bits <= 20 && bits == std::floor(bits), "bits",
              "a whole number in 2..20");
    x->hold = p.number("hold");
    positive("hold", x->hold);
    const double state = p.number("seed", 1.0);
    p.require(
        state >= 1 && state == std::floor(state) && state < std::ldexp(1.0, static_cast<int>(bits)),
        "seed", "a whole number in 1..2^bits-1 (the register's initial state)");
    x->bits = mls_sequence(static_cast<int>(bits), static_cast<unsigned>(state));
    peak = std::abs(x->amplitude);
    sig = x;
  } else if (e.kind_ == "multisine") {
    auto x = std::make_shared<Multisine>();
    const double amplitude = p.number("amplitude");
    x->f0 = p.number("f0");
    const double f1 = p.number("f1");
    const double count = p.number("count");
    positive("f0", x->f0);
    p.require(f1 >= x->f0, "f1", "f1 >= f0");
    p.require(count >= 1 && count == std::floor(count), "count", "a whole number >= 1");
    const bool log_spacing = p.text("spacing", {"log", "linear"}) == "log";
    const std::string lines = p.text("lines", {"all", "odd", "random-odd"});
    const std::string phases = p.text("phases", {"schroeder", "random", "crest"});
    const bool random_odd = lines == "random-odd";
    const double group = random_odd ? p.number("group", 4.0) : 0.0;
    const bool seeded = phases == "random" || random_odd;
    const double seed = seeded ? p.number("seed", 1.0) : 0.0;
    if (random_odd) {
      p.require(group >= 2 && group <= 64 && group == std::floor(group), "group",
                "a whole number of odd lines from 2 to 64 (one of each group is left out)");
    }
    if (seeded) {
      p.require(seed >= 0 && seed < 9.007199254740992e15 && seed == std::floor(seed), "seed",
                "a whole number >= 0");
    }
    // Components are harmonics of f0, so the signal is periodic with period 1/f0 and its peak
    // over one period is its peak for all time.
    // At most 2^17 harmonics: the peak grid is 64 points per period of the top one (8 M
    // samples there), and f1 / f0 must fit an int before it is rounded to one.
    constexpr double kMaxHarmonics = 131072.0;
    p.require(std::round(f1 / x->f0) <= kMaxHarmonics, "f1",
              "at most " + std::to_string(static_cast<int>(kMaxHarmonics)) +
                  " harmonics of f0 (f1 / f0 <= 131072)");
    const int top = static_cast<int>(std::round(f1 / x->f0));
    // The harmonics lines= allows: every one up to f1, or the odd ones (even nonlinear
    // distortion then shows at the even lines, which carry no input).
    std::vector<double> candidates;
    for (int h = 1; h <= top; h += lines == "all" ? 1 : 2) candidates.push_back(h);
    p.require(count <= static_cast<double>(candidates.size()), "count",
              "at most " + std::to_string(candidates.size()) + " components (the " +
                  (lines == "all" ? std::string("harmonics") : std::string("odd harmonics")) +
                  " of f0 up to f1)");
    const int k = static_cast<int>(count);
    const int nc = static_cast<int>(candidates.size());
    for (int i = 0; i < k; ++i) {
      const double frac = k == 1 ? 0.0 : static_cast<double>(i) / (k - 1);
      double h;
      if (log_spacing) {
        // The candidate nearest to top^frac from above.
        const double target = std::round(std::pow(static_cast<double>(top), frac));
        const auto it = std::lower_bound(candidates.begin(), candidates.end(), target);
        h = it == candidates.end() ? candidates.back() : *it;
      } else {
        h = candidates[static_cast<std::size_t>(std::lround(frac * (nc - 1)))];
      }
      if (x->harmonics.empty() || h > x->harmonics.back()) x->harmonics.push_back(h);
    }
    // Log spacing collapses at the low end; fill up with the next unused candidates.
    for (std::size_t c = 0; static_cast<int>(x->harmonics.size()) < k && c < candidates.size();
         ++c) {
      if (std::find(x->harmonics.begin(), x->harmonics.end(), candidates[c]) ==
          x->harmonics.end()) {
        x->harmonics.push_back(candidates[c]);
      }
    }
    std::sort(x->harmonics.begin(), x->harmonics.end());
    std::mt19937_64 rng(static_cast<std::uint64_t>(seed));
    const auto uniform = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
    if (random_odd) {
      // Random-odd multisine (Pintelon and Schoukens): one line of each group of consecutive odd
      // lines is left out at random; odd nonlinear distortion shows at those detection lines.
      std::vector<double> kept;
      const auto g = static_cast<std::size_t>(group);
      for (std::size_t b = 0; b < x->harmonics.size(); b += g) {
        const std::size_t len = std::min(g, x->harmonics.size() - b);
        const std::size_t drop =
            len < g ? len : static_cast<std::size_t>(uniform() * static_cast<double>(len));
        for (std::size_t i = 0; i < len; ++i) {
          if (i != drop) kept.push_back(x->harmonics[b + i]);
        }
      }
      x->harmonics = kept;
    }
    const int n = static_cast<int>(x->harmonics.size());
    if (phases == "random") {
      for (int i = 0; i < n; ++i) x->phases.push_back(kTwoPi * uniform());
    } else {
      // Schroeder phases keep the crest factor low (flat amplitude spectrum); the start of the
      // crest-factor design.
      for (int i = 0; i < n; ++i) x->phases.push_back(-std::numbers::pi * i * (i + 1) / n);
      if (phases == "crest") x->phases = low_crest_phases(x->harmonics, x->phases);
    }
    // The peak over one period on a grid of at least 64 points per period of the top harmonic
    // (within 0.2 % of the true peak), by one inverse FFT.
    int grid = 64;
    while (grid < 64 * top) grid *= 2;
    model::RealInverseFft synth(grid);
    const double unit_peak = synthesize_period(synth, x->harmonics, x->phases);
    x->scale = amplitude / unit_peak;
    // rms of sum cos = sqrt(n / 2) exactly; the grid's peak is within 0.2 % of the true one.
    e.crest_factor_ = unit_peak / std::sqrt(0.5 * n);
    e.harmonics_ = x->harmonics;
    e.fundamental_hz_ = x->f0;
    peak = std::abs(amplitude);
    sig = x;
  } else if (e.kind_ == "zero") {
    sig = std::make_shared<Zero>();
  } else {  // csv
    const std::string column = p.text(
        "column",
        {joint ? std::string(columns::kJointReference) : std::string(columns::kTorqueCommand),
         std::string(columns::kTorque), std::string(columns::kJointReference),
         std::string(columns::kTorqueCommand)});
    std::shared_ptr<Table> x;
    try {
      x = read_table(p, csv_path, column);
    } catch (const std::invalid_argument& err) {
      p.fail(err.what());
    } catch (const std::runtime_error& err) {
      p.fail(err.what());
    }
    for (double v : x->v) peak = std::max(peak, std::abs(v));
    sig = x;
  }
  sig->start = p.number("start", 0.0);
  p.require(sig->start >= 0.0, "start", "a time >= 0 s");
  sig->offset = p.number("offset", 0.0);
  if (joint) {
    e.pd_.kp_n_m_per_rad = p.number("kp", 600.0);
    e.pd_.kv_n_m_s_per_rad = p.number("kv", 8.0);
    p.require(e.pd_.kp_n_m_per_rad > 0.0, "kp", "a gain > 0 N m/rad");
    p.require(e.pd_.kv_n_m_s_per_rad >= 0.0, "kv", "a gain >= 0 N m s/rad");
  }
  p.finish();
  e.peak_ = peak + std::abs(sig->offset);
  e.signal_ = sig;
  e.spec_ = (joint ? "joint-" : "") + e.kind_ + ":" +
            (e.kind_ == "csv" ? csv_path + "," : std::string()) + p.canonical();
  (void)unit;
  return e;
}

double Excitation::value(double t_s) const {
  const Signal& s = *signal_;
  if (t_s < s.start - kEdgeTolerance) return s.offset;
  return s.offset + s.at(std::max(0.0, t_s - s.start));
}

std::string describe_multisine(const Excitation& e) {
  if (e.harmonics().empty()) return "";
  char text[160];
  std::snprintf(text, sizeof text, "%zu lines from %.4g to %.4g Hz, crest factor %.4f",
                e.harmonics().size(), e.harmonics().front() * e.fundamental_hz(),
                e.harmonics().back() * e.fundamental_hz(), e.crest_factor());
  return text;
}

std::vector<double> sample_excitation(const Excitation& e, double sample_period_s, long n) {
  std::vector<double> out(static_cast<std::size_t>(std::max(0L, n)));
  for (long k = 0; k < n; ++k) out[static_cast<std::size_t>(k)] = e.value(k * sample_period_s);
  return out;
}

}  // namespace flexid::datasets
