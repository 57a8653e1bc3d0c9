#include "flexid/rig/replay_backend.hpp"

#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>

#include "flexid/datasets/log_import.hpp"
#include "flexid/datasets/log_io.hpp"
#include "time_util.hpp"

namespace flexid::rig {

ReplayBackend::ReplayBackend(const ReplayBackendOptions& o) : options_(o) {
  // The period is needed before open() (loop set-up): from the sidecar cheaply, or for a file
  // from another tool (no sidecar) from the imported data.
  if (!std::filesystem::exists(datasets::sidecar_path(o.path))) {
    period_s_ = datasets::read_any_log(o.path, o.log_import).sample_period_s();
    return;
  }
  const auto meta = datasets::read_log_metadata(datasets::sidecar_path(o.path));
  period_s_ = meta.sample_period_s;
  if (meta.sensors.encoder_counts_per_rev > 0) {
    scaling().encoder_counts_per_rev = meta.sensors.encoder_counts_per_rev;
  }
}

void ReplayBackend::open() {
  namespace col = datasets::columns;
  datasets::LogImportOptions ro = options_.log_import;
  ro.required_columns = {std::string(col::kJointAngle), std::string(col::kGauge1),
                         std::string(col::kGauge2), std::string(col::kGauge3)};
  const datasets::Dataset d = datasets::read_any_log(options_.path, ro);
  period_s_ = d.sample_period_s();
  data_.resize(d.samples(), 7);
  data_.col(0) = d.time();
  data_.col(1) = d.column(col::kJointAngle);
  data_.col(2) = d.column(col::kGauge1);
  data_.col(3) = d.column(col::kGauge2);
  data_.col(4) = d.column(col::kGauge3);
  data_.col(5) = d.has(col::kTorque) ? d.column(col::kTorque) : Eigen::VectorXd::Zero(d.samples());
  data_.col(6) = d.has(col::kTip) ? d.column(col::kTip)
                                  : Eigen::VectorXd::Constant(
                                        d.samples(), std::numeric_limits<double>::quiet_NaN());
  next_ = 0;
  commands_.clear();
  commands_.reserve(static_cast<std::size_t>(d.samples()) + 16);
  counters_ = {};
  set_calibration(Calibration{});
  next_deadline_ = detail::monotonic_ns();
}

ReadStatus ReplayBackend::read_raw(RawSample& out, double) {
  if (next_ >= data_.rows()) return ReadStatus::kEnd;
  if (options_.realtime) {
    detail::sleep_until_monotonic(next_deadline_);
    next_deadline_ += static_cast<std::int64_t>(period_s_ * 1e9 + 0.5);
  }
  const auto k = next_++;
  out.sequence = static_cast<std::uint64_t>(k);
  out.device_time_s = data_(k, 0);
  // The log's angle is counts * 2 pi / cpr: rounding recovers the counts exactly, and the
  // conversion back reproduces the logged double.
  const double cpr = scaling().encoder_counts_per_rev;
  out.encoder_counts =
      static_cast<std::int32_t>(std::lround(data_(k, 1) * cpr / (2.0 * std::numbers::pi)));
  for (int g = 0; g < kGaugeCount; ++g) out.gauges[g] = data_(k, 2 + g);
  out.applied_torque_n_m = data_(k, 5);
  out.tip_truth_m = data_(k, 6);
  out.status = std::isfinite(out.tip_truth_m) ? protocol::kStatusSimulated : 0u;
  out.host_receive_ns = detail::realtime_ns();
  ++counters_.sensor.received;
  ++counters_.sensor.accepted;
  return ReadStatus::kOk;
}

void ReplayBackend::write_raw(const Command& c) {
  ++counters_.commands_sent;
  if (armed() && commands_.size() < commands_.capacity()) commands_.push_back(c);
}

}  // namespace flexid::rig
