#pragma once
// The rig's live topics (docs/live.md), made on the rig loop's writer thread
// (rig::LoopObserver) and handed to a sink: the live view's WebSocket server (live/server.hpp)
// or an MCAP recording (McapSink). JSON messages, each described by a JSON Schema:
//   /rig/signals  every logged column of a sample ({"time_s":..,"tip_m":..,...}), at most
//                 max_signal_rate_hz (0: every sample, as an MCAP recording keeps them)
//   /rig/status   5 times a second: safety state (trip, torque limited), loop timing (deadline
//                 misses so far, the largest latency since the last status), ring overflows
//   /rig/rls      on each live-RLS refresh (about 1 Hz): updates, trace P, modes and damping
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "flexid/datasets/mcap.hpp"
#include "flexid/live/protocol.hpp"
#include "flexid/rig/loop.hpp"

namespace flexid::live {

/// Where topics go. add_channel is called from start() (the writer thread, before any message).
class MessageSink {
 public:
  virtual ~MessageSink() = default;
  /// Returns the channel's id for message().
  virtual std::uint32_t add_channel(const Channel& channel) = 0;
  /// `time_ns`: nanoseconds since the Unix epoch at which the sample was taken.
  virtual void message(std::uint32_t channel, std::uint64_t time_ns, std::string_view json) = 0;
  /// After the run (the recording closes its file). Default: nothing.
  virtual void finish() {}
};

struct RigTopicsOptions {
  /// /rig/signals rate limit [Hz]; 0 publishes every sample.
  double max_signal_rate_hz = 200.0;
  double status_rate_hz = 5.0;
};

/// Turns the loop's rows into the three topics. Timestamps: the wall clock at start() plus the
/// sample's time since the first sample.
class RigTopics : public rig::LoopObserver {
 public:
  RigTopics(MessageSink& sink, const RigTopicsOptions& options = {});
  void start(const std::vector<std::string>& columns, double sample_period_s) override;
  void sample(const double* row, rig::Trip trip) override;
  void progress(const ident::LiveRls* rls, std::uint64_t ring_overflows) override;
  void finish(const rig::RunReport& report) override;

  std::uint64_t signals_published() const { return signals_; }
  std::uint64_t deadline_misses() const { return misses_; }

  /// The JSON Schemas of the topics (for tests and docs/live.md).
  static std::string signals_schema(const std::vector<std::string>& columns);
  static std::string status_schema();
  static std::string rls_schema();

 private:
  void publish_status(double t, bool final, std::string_view stop_reason);
  /// A sample time as the messages' timestamp: the wall clock at start() plus t - t0.
  std::uint64_t stamp(double t) const;

  MessageSink& sink_;
  RigTopicsOptions options_;
  std::vector<std::string> columns_;
  double ts_ = 1e-3;
  std::uint32_t signals_channel_ = 0, status_channel_ = 0, rls_channel_ = 0;
  std::uint64_t start_unix_ns_ = 0;
  double t0_ = 0.0;
  bool first_ = true;
  long long rows_ = 0;
  int signal_every_ = 1;
  int status_every_ = 200;
  int latency_col_ = -1, torque_col_ = -1, torque_cmd_col_ = -1;
  std::uint64_t signals_ = 0, misses_ = 0, ring_overflows_ = 0;
  double max_latency_s_ = 0.0, last_t_ = 0.0;
  rig::Trip trip_ = rig::Trip::kNone;
  bool torque_limited_ = false;
  std::string json_;  ///< Reused message buffer.
};

/// Records the topics to an MCAP file (datasets::McapWriter), every message, with the run's
/// metadata as an MCAP metadata record "flexid.run".
class McapSink : public MessageSink {
 public:
  McapSink(const std::string& path, bool overwrite,
           std::map<std::string, std::string> run_metadata = {},
           datasets::McapOptions options = {});
  std::uint32_t add_channel(const Channel& channel) override;
  void message(std::uint32_t channel, std::uint64_t time_ns, std::string_view json) override;
  void finish() override;
  std::uint64_t messages() const { return writer_.messages(); }

 private:
  datasets::McapWriter writer_;
};

}  // namespace flexid::live
