#pragma once
// The rig's real-time loop: device-paced (Backend::read blocks until the device's sample),
// calibrate -> arm -> per tick { read, safety checks, controller, safety filter, write, push
// the sample into a lock-free ring } -> ramp to zero -> disarm. A writer thread drains the ring
// into the log (datasets::LogWriter, flushed every 50 ms: a kill -9 loses at most ~100 ms),
// runs the live RLS and prints progress about once a second. Nothing in the tick allocates,
// locks or does IO. Timing statistics and faults go to the log's sidecar.
#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "flexid/datasets/log_io.hpp"
#include "flexid/ident/live_rls.hpp"
#include "flexid/rig/backend.hpp"
#include "flexid/rig/controller.hpp"
#include "flexid/rig/realtime.hpp"
#include "flexid/rig/safety.hpp"

namespace flexid::rig {

struct RunReport;

/// What the writer thread sees of a run, for live views and recorders (live/topics.hpp).
/// Called on the writer thread only, never on the loop's: a slow observer delays the log
/// writer (the ring holds ring_capacity samples of that), never a tick.
class LoopObserver {
 public:
  virtual ~LoopObserver() = default;
  /// Before the first sample: the log's columns (time_s first) and the sample period [s].
  virtual void start(const std::vector<std::string>& columns, double sample_period_s) = 0;
  /// Every logged row, in the log's column order, with the safety state of its tick.
  virtual void sample(const double* row, Trip trip) = 0;
  /// About once a second, after the live RLS refreshed its modes (null without live RLS), with
  /// the samples lost to a full ring so far.
  virtual void progress(const ident::LiveRls* rls, std::uint64_t ring_overflows) = 0;
  /// After the last sample, with the run's report (timing, trip, stop reason).
  virtual void finish(const RunReport& report) = 0;
};

struct LoopOptions {
  double duration_s = 10.0;
  SafetyLimits limits;
  bool realtime = true;  ///< Try SCHED_FIFO + mlockall for the loop thread.
  RealtimeRequest realtime_request;
  int calibration_samples = 200;
  std::string log_path;  ///< Required.
  bool overwrite = false;
  /// Metadata to record (params, preset, controller file and hash, ...); the loop adds
  /// backend, limits, timing, faults, calibration.
  datasets::LogMetadata metadata;
  bool live_rls = false;
  ident::LiveRlsOptions live_rls_options;
  std::string rls_model_path;  ///< Where the last estimate is saved ("" : <log>.rls-model.yaml).
  /// Progress lines (from the writer thread, about once a second); null: silent.
  std::function<void(const std::string&)> print;
  /// Set (e.g. by a signal handler) to ramp to zero and stop. May be null.
  const std::atomic<bool>* stop_request = nullptr;
  /// Ring capacity in samples (power of two; 8192 = 8 s at 1 kHz of writer stall). On a paced
  /// backend a sample that finds the ring full is dropped and counted (ring_overflows): the
  /// tick comes first. On an unpaced one (sim:fast) the loop waits for the writer instead, so
  /// every sample is logged.
  std::size_t ring_capacity = 8192;
  /// Capacity of the transport-event ring (power of two); events beyond it are counted.
  std::size_t event_capacity = 8192;
  /// Called from the writer thread (see LoopObserver); not owned, may be empty.
  std::vector<LoopObserver*> observers;
  /// Paced backends: measure the wake-up latency this long before opening the device
  /// (measure_wakeup_latency) and record the verdict; 0 skips it.
  double platform_check_s = 1.0;
};

struct TimingStats {
  std::uint64_t ticks = 0;
  std::uint64_t deadline_misses = 0;                       ///< Latency above one period.
  double p50_us = 0, p99_us = 0, p999_us = 0, max_us = 0;  ///< Sample arrival -> command sent.
};

struct RunReport {
  TimingStats timing;
  Trip trip = Trip::kNone;
  std::string stop_reason;  ///< Human-readable: "duration reached", the trip message, ...
  bool clean = false;       ///< Ended by duration or stop request (not a fault).
  BackendCounters counters;
  RealtimeStatus realtime;
  Calibration calibration;
  std::int64_t rows_logged = 0;
  std::uint64_t ring_overflows = 0;
  std::uint64_t first_sequence = 0, last_sequence = 0;
  double stop_latency_periods = 0;  ///< Timeout trips: periods from the last sample to torque off.
  std::optional<WakeupLatency> platform;  ///< When the platform was checked.
  PlatformVerdict platform_verdict;
  std::uint64_t events_recorded = 0;    ///< Lines in LOG.events.csv.
  std::uint64_t events_overflowed = 0;  ///< Events that did not fit the ring.
  std::optional<model::LinearModel> rls_model;
  std::optional<ident::ModalEstimate> rls_modes;
  Eigen::Matrix<double, 7, 3> rls_parameters = Eigen::Matrix<double, 7, 3>::Zero();
  std::string summary() const;
};

/// Runs one experiment with any controller (its workspace is made here, once, before the loop;
/// each tick's sensor sample becomes one control::Measurement, time since the first tick). The
/// command is always a torque. Throws std::runtime_error for set-up failures (open, calibrate,
/// log creation); faults during the run are in the report (and the log).
RunReport run_loop(Backend& backend, const control::Controller& controller,
                   const LoopOptions& options);

}  // namespace flexid::rig
