#pragma once
// Internal: latency histogram in 1 us bins up to max_us; later values go to the last bin (the
// maximum is kept exactly). Allocated once; add() never allocates. Used by the loop (sample ->
// command latency) and the platform check (wake-up latency).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace flexid::rig::detail {

class LatencyHistogram {
 public:
  explicit LatencyHistogram(int max_us) : bins_(static_cast<std::size_t>(std::max(max_us, 1)), 0) {}
  void add(double us) {
    const int last = static_cast<int>(bins_.size()) - 1;
    ++bins_[static_cast<std::size_t>(std::clamp(static_cast<int>(us), 0, last))];
    ++count_;
    max_ = std::max(max_, us);
  }
  /// Upper edge of the bin holding the p-quantile (never above the exact maximum).
  double percentile(double p) const {
    if (count_ == 0) return 0.0;
    const auto target = static_cast<std::uint64_t>(std::ceil(p * static_cast<double>(count_)));
    std::uint64_t seen = 0;
    for (std::size_t b = 0; b < bins_.size(); ++b) {
      seen += bins_[b];
      if (seen >= target) return std::min(static_cast<double>(b) + 1.0, max_);
    }
    return max_;
  }
  double max() const { return max_; }
  std::uint64_t count() const { return count_; }

 private:
  std::vector<std::uint64_t> bins_;
  std::uint64_t count_ = 0;
  double max_ = 0.0;
};

}  // namespace flexid::rig::detail
