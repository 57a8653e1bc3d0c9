#include "flexid/rig/loop.hpp"

#include <arpa/inet.h>
#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <thread>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/event_log.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/rig/ring_buffer.hpp"
#include "latency_histogram.hpp"
#include "time_util.hpp"

namespace flexid::rig {
namespace {

namespace col = datasets::columns;

// Base columns of every rig log, in order; optional ones are switched off per run.
enum Column : int {
  kTime,
  kTorqueCmd,
  kTorque,
  kJointRef,
  kJointAngle,
  kGauge1,
  kGauge2,
  kGauge3,
  kTip,
  kSequence,
  kLatency,
  kTipEstimate,
  kTipRef,
  kGamma,
  kGammaRef,
  kBaseColumns
};

struct Row {
  std::array<double, kBaseColumns> v;
  Trip trip;  ///< The safety state of the tick (observers only; not a log column).
};

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

}  // namespace

std::string RunReport::summary() const {
  // Latencies in fixed notation with 0.1 us resolution: "p99 20000.0 us", never "2e+04 us".
  const auto us = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f", v);
    return std::string(b);
  };
  std::ostringstream s;
  s << timing.ticks << " ticks, " << timing.deadline_misses << " deadline misses, latency p50 "
    << us(timing.p50_us) << " us, p99 " << us(timing.p99_us) << " us, p99.9 " << us(timing.p999_us)
    << " us, max " << us(timing.max_us) << " us; " << rows_logged
    << " rows logged; sensor packets: " << counters.sensor.accepted << " accepted, "
    << counters.sensor.lost << " lost, " << counters.sensor.dropped() << " dropped; "
    << realtime.summary() << "; stopped: " << stop_reason;
  return s.str();
}

namespace {

// The one conversion of a tick's sensor sample into what a controller reads.
void to_measurement(const SensorSample& s, double t0_s, control::Measurement& m) {
  m.time_s = s.time_s - t0_s;
  m.joint_angle_rad = s.joint_angle_rad;
  m.gauge_curvature_per_m = s.curvature_per_m;
}

}  // namespace

RunReport run_loop(Backend& backend, const control::Controller& controller, const LoopOptions& o) {
  if (o.log_path.empty()) throw std::invalid_argument("run_loop: log_path is required");
  if (!(o.duration_s > 0.0)) throw std::invalid_argument("run_loop: duration_s must be > 0");
  RunReport report;
  const double ts = backend.period_s();
  SafetySupervisor safety(
      o.limits,
      tip_deflection_weights(o.metadata.has_params ? o.metadata.params
                                                   : model::preset(model::kDefaultPreset)),
      ts);

  // Know the platform before the device streams (a target would time out the host meanwhile):
  // the wake-up latency under the loop's own scheduling, then back to the caller's policy.
  if (backend.paced() && o.platform_check_s > 0.0) {
    int policy = SCHED_OTHER;
    sched_param param{};
    pthread_getschedparam(pthread_self(), &policy, &param);
    const RealtimeStatus rt =
        o.realtime ? setup_realtime_thread(o.realtime_request) : RealtimeStatus{};
    report.platform = measure_wakeup_latency(ts, o.platform_check_s);
    if (rt.fifo) pthread_setschedparam(pthread_self(), policy, &param);
    report.platform_verdict =
        assess_platform(*report.platform, rt, o.limits.sensor_timeout_periods);
    if (o.print) {
      o.print("platform: " + report.platform_verdict.summary);
      if (!report.platform_verdict.advice.empty())
        o.print("warning: " + report.platform_verdict.advice);
    }
  }

  // Dropped datagrams and rejected samples, from open() on; drained into LOG.events.csv.
  EventRing events(o.event_capacity);
  backend.set_event_ring(&events);
  struct ClearRing {
    Backend& b;
    ~ClearRing() { b.set_event_ring(nullptr); }
  } clear_ring{backend};

  backend.open();
  if (o.calibration_samples > 0)
    report.calibration = backend.calibrate(o.calibration_samples);
  else
    report.calibration = backend.calibration();

  // One sample before arming decides the optional columns (simulation truth, reference).
  SensorSample probe;
  if (backend.read(probe, 0.5) != ReadStatus::kOk) {
    backend.close();
    throw std::runtime_error(backend.describe() + ": no sensor sample before arming");
  }
  const bool has_tip = std::isfinite(probe.tip_truth_m);
  // The controller's per-run state, made once: the loop itself never allocates.
  const std::unique_ptr<control::Workspace> workspace = controller.make_workspace();
  control::Workspace& ws = *workspace;
  control::Measurement measurement;
  to_measurement(probe, probe.time_s, measurement);
  controller.reset(measurement, ws);
  const bool has_ref = std::isfinite(ws.joint_ref_rad);
  const bool has_tip_ref = std::isfinite(ws.tip_ref_m);
  const bool has_gamma = std::isfinite(ws.gamma_1);
  const bool has_gamma_ref = std::isfinite(ws.gamma_ref_1);

  std::vector<int> base_cols;
  std::vector<std::string> names;
  const std::vector<std::pair<Column, std::string_view>> all = {
      {kTime, col::kTime},
      {kTorqueCmd, col::kTorqueCommand},
      {kTorque, col::kTorque},
      {kJointRef, col::kJointReference},
      {kJointAngle, col::kJointAngle},
      {kGauge1, col::kGauge1},
      {kGauge2, col::kGauge2},
      {kGauge3, col::kGauge3},
      {kTip, col::kTip},
      {kSequence, "ctrl_sequence_counts"},
      {kLatency, col::kLatency},
      {kTipEstimate, "ctrl_tip_deflection_m"},
      {kTipRef, col::kTipReference},
      {kGamma, "ctrl_gamma_1"},
      {kGammaRef, "ctrl_gamma_ref_1"}};
  for (const auto& [c, n] : all) {
    if (c == kTip && !has_tip) continue;
    if (c == kJointRef && !has_ref) continue;
    if (c == kTipRef && !has_tip_ref) continue;
    if (c == kGamma && !has_gamma) continue;
    if (c == kGammaRef && !has_gamma_ref) continue;
    base_cols.push_back(c);
    names.emplace_back(n);
  }
  std::optional<ident::LiveRls> rls;
  if (o.live_rls) {
    rls.emplace(o.metadata.has_params ? o.metadata.params : model::preset(model::kDefaultPreset),
                ts, o.live_rls_options);
    for (auto& n : ident::LiveRls::column_names()) names.push_back(n);
  }

  datasets::LogMetadata meta = o.metadata;
  meta.sample_period_s = ts;
  meta.source = "rig";
  meta.columns = names;
  meta.controller.type = controller.type();
  meta.controller.description = controller.description();
  meta.controller.gains = controller.gains();
  meta.extra["rig_backend"] = backend.describe();
  meta.extra["rig_limits_torque_n_m"] = fmt(o.limits.torque_limit_n_m);
  meta.extra["rig_limits_torque_rate_n_m_per_s"] = fmt(o.limits.torque_rate_limit_n_m_per_s);
  meta.extra["rig_limits_joint_min_rad"] = fmt(o.limits.joint_min_rad);
  meta.extra["rig_limits_joint_max_rad"] = fmt(o.limits.joint_max_rad);
  meta.extra["rig_limits_tip_deflection_m"] = fmt(o.limits.tip_deflection_limit_m);
  meta.extra["rig_limits_sensor_timeout_periods"] = std::to_string(o.limits.sensor_timeout_periods);
  meta.extra["rig_calibration_encoder_zero_counts"] =
      std::to_string(report.calibration.encoder_zero_counts);
  for (int g = 0; g < kGaugeCount; ++g) {
    meta.extra["rig_calibration_gauge" + std::to_string(g + 1) + "_offset"] =
        fmt(report.calibration.gauge_offsets[g]);
  }
  meta.extra["rig_status"] = "running (a log that still says this was not closed cleanly)";
  backend.describe_link(meta.extra);
  const std::string events_file = datasets::events_path(o.log_path);
  meta.extra["rig_events_file"] = events_file;
  if (report.platform) {
    const WakeupLatency& w = *report.platform;
    meta.extra["rig_platform_wakeup_p50_us"] = fmt(w.p50_us);
    meta.extra["rig_platform_wakeup_p99_us"] = fmt(w.p99_us);
    meta.extra["rig_platform_wakeup_p999_us"] = fmt(w.p999_us);
    meta.extra["rig_platform_wakeup_max_us"] = fmt(w.max_us);
    meta.extra["rig_platform_verdict"] = report.platform_verdict.summary;
    if (!report.platform_verdict.advice.empty()) {
      meta.extra["rig_platform_advice"] = report.platform_verdict.advice;
    }
  }
  meta.sensors.encoder_counts_per_rev = backend.scaling().encoder_counts_per_rev;
  datasets::LogWriterOptions wo;
  wo.overwrite = o.overwrite;
  wo.flush_interval_s = 0.05;
  // The events file first: it is created with O_EXCL too, and removed again if the log cannot
  // be (nothing a user recorded is replaced without --force).
  auto event_writer = std::make_unique<datasets::EventLogWriter>(events_file, o.overwrite);
  std::unique_ptr<datasets::LogWriter> writer;
  try {
    writer = std::make_unique<datasets::LogWriter>(o.log_path, meta, wo);
  } catch (...) {
    event_writer.reset();
    std::remove(events_file.c_str());
    backend.close();
    throw;
  }

  SpscRing<Row> ring(o.ring_capacity);
  const bool paced = backend.paced();
  std::atomic<bool> loop_done{false};
  std::atomic<std::uint64_t> overflows{0};
  std::string writer_error;
  std::optional<ident::LiveRls>* rls_ptr = &rls;
  auto drain_events = [&] {
    TransportEvent e;
    char peer[32];
    while (events.pop(e)) {
      datasets::EventRow row;
      row.host_time_unix_s = static_cast<double>(e.host_time_ns) * 1e-9;
      row.kind = to_string(e.kind);
      row.bytes = e.bytes;
      if (e.peer_ipv4 != 0 || e.peer_port != 0) {
        in_addr a{htonl(e.peer_ipv4)};
        char ip[INET_ADDRSTRLEN] = {};
        inet_ntop(AF_INET, &a, ip, sizeof ip);
        std::snprintf(peer, sizeof peer, "%s:%u", ip, static_cast<unsigned>(e.peer_port));
        row.peer = peer;
      }
      row.sequence = e.sequence;
      row.value = e.value;
      if (writer_error.empty()) {
        try {
          event_writer->append(row);
        } catch (const std::exception& ex) {
          writer_error = ex.what();
        }
      }
    }
  };
  // Observers run on the writer thread: one that throws is dropped (its error joins the stop
  // reason), the log goes on.
  std::vector<LoopObserver*> observers = o.observers;
  std::string observer_error;
  const auto notify = [&](const auto& call) {
    for (auto it = observers.begin(); it != observers.end();) {
      try {
        call(**it);
        ++it;
      } catch (const std::exception& ex) {
        if (observer_error.empty()) observer_error = ex.what();
        it = observers.erase(it);
      }
    }
  };
  std::thread writer_thread([&] {
    std::vector<double> row(names.size());
    Row r;
    std::int64_t last_print = detail::monotonic_ns();
    auto drain = [&] {
      drain_events();
      while (ring.pop(r)) {
        std::size_t k = 0;
        for (int c : base_cols) row[k++] = r.v[c];
        if (*rls_ptr) {
          auto& e = **rls_ptr;
          e.push(r.v[kJointAngle], {r.v[kGauge1], r.v[kGauge2], r.v[kGauge3]}, r.v[kTorque]);
          e.fill_columns(row.data() + k);
        }
        if (writer_error.empty()) {
          try {
            writer->append(row);
          } catch (const std::exception& ex) {
            writer_error = ex.what();
          }
        }
        if (!observers.empty()) notify([&](LoopObserver& obs) { obs.sample(row.data(), r.trip); });
      }
    };
    notify([&](LoopObserver& obs) { obs.start(names, ts); });
    while (!loop_done.load(std::memory_order_acquire)) {
      drain();
      const std::int64_t now = detail::monotonic_ns();
      if (now - last_print > 1000000000LL) {
        last_print = now;
        if (*rls_ptr) (**rls_ptr).refresh_modes();
        notify([&](LoopObserver& obs) {
          obs.progress(*rls_ptr ? &**rls_ptr : nullptr, overflows.load(std::memory_order_relaxed));
        });
        if (o.print && !row.empty()) {
          std::ostringstream s;
          s.precision(4);
          s << "t = " << row[0] << " s";
          if (*rls_ptr) {
            const auto& e = **rls_ptr;
            s << "  RLS: " << e.updates() << " updates, trace(P) " << e.covariance_trace()
              << ", modes " << ident::describe_modes(e.modes());
          }
          o.print(s.str());
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    drain();
  });

  // Everything the tick needs exists now.
  detail::LatencyHistogram hist(20000);  // 1 us bins up to 20 ms, allocated before the loop
  // The loop thread's scheduling is restored afterwards: the caller (a test, the bench) goes on
  // with its own policy.
  int old_policy = SCHED_OTHER;
  sched_param old_param{};
  pthread_getschedparam(pthread_self(), &old_policy, &old_param);
  if (o.realtime) {
    report.realtime = setup_realtime_thread(o.realtime_request);
    if (!report.realtime.warning.empty() && o.print) o.print("warning: " + report.realtime.warning);
  }

  const std::int64_t period_ns = static_cast<std::int64_t>(ts * 1e9 + 0.5);
  const std::int64_t timeout_ns = o.limits.sensor_timeout_periods * period_ns;
  backend.arm();
  std::int64_t last_fresh = detail::monotonic_ns();
  bool first = true;
  double t0 = 0.0;  // device time of the first tick: controllers see time since then
  bool clean_stop = false;
  const char* end_reason = nullptr;
  char reason[240] = {};
  SensorSample s;
  std::uint64_t ticks = 0, misses = 0;
  double previous_time = 0.0;
  for (;;) {
    const std::int64_t wait = last_fresh + timeout_ns - detail::monotonic_ns();
    const ReadStatus st = backend.read(s, std::max<std::int64_t>(wait, 0) * 1e-9);
    if (st == ReadStatus::kTimeout) {
      backend.write(Command{CommandMode::kTorque, 0.0, false});
      const std::int64_t off = detail::monotonic_ns();
      report.stop_latency_periods = static_cast<double>(off - last_fresh) / period_ns;
      std::snprintf(reason, sizeof reason,
                    "no fresh sensor data within %d periods (%.1f ms) after sample %llu; "
                    "torque off after %.2f periods",
                    o.limits.sensor_timeout_periods, timeout_ns * 1e-6,
                    static_cast<unsigned long long>(s.sequence), report.stop_latency_periods);
      safety.trip(Trip::kSensorTimeout, reason);
      break;
    }
    if (st == ReadStatus::kEnd) {
      backend.write(Command{CommandMode::kTorque, 0.0, false});
      end_reason = "end of the replayed log";
      clean_stop = true;
      break;
    }
    if (st == ReadStatus::kFault) {
      backend.write(Command{CommandMode::kTorque, 0.0, false});
      safety.trip(Trip::kBackendFault, backend.fault().message);
      break;
    }
    // A device clock that does not advance is a sensor fault, never a reason to stop logging:
    // the sample is recorded as an event, not given to the controller, and the arm is stopped.
    if (!first && !(s.time_s > previous_time)) {
      backend.write(Command{CommandMode::kTorque, 0.0, false});
      TransportEvent ev;
      ev.host_time_ns = s.raw.host_receive_ns;
      ev.kind = EventKind::kTimeAnomaly;
      ev.sequence = s.sequence;
      ev.value = s.time_s;
      backend.record_event(ev);
      std::snprintf(reason, sizeof reason,
                    "sample %llu has device time %.9g s, not after the previous sample's %.9g s; "
                    "torque off",
                    static_cast<unsigned long long>(s.sequence), s.time_s, previous_time);
      safety.trip(Trip::kSensorAnomaly, reason);
      clean_stop = false;
      break;
    }
    previous_time = s.time_s;
    last_fresh = detail::monotonic_ns();
    if (first) t0 = s.time_s;
    to_measurement(s, t0, measurement);  // once per tick: reset() and update() read the same
    if (first) {
      controller.reset(measurement, ws);
      report.first_sequence = s.sequence;
      first = false;
    }
    report.last_sequence = s.sequence;
    const double t = s.time_s;
    if (safety.tripped() == Trip::kNone &&
        ((o.stop_request && o.stop_request->load(std::memory_order_relaxed)) ||
         t >= o.duration_s - 1e-9)) {
      clean_stop = true;
      safety.trip(Trip::kStopRequested, t >= o.duration_s - 1e-9
                                            ? "requested duration reached, ramping to zero"
                                            : "stop signal received, ramping to zero");
    }
    const double requested = controller.update(measurement, ws);
    // Bumpless: the first command equals the state the amplifier is in (off: zero torque);
    // the rate limiter takes the torque to the controller's value from there.
    const double applied = safety.filter_torque(ticks == 0 ? 0.0 : requested, s);
    backend.write(Command{CommandMode::kTorque, applied, true});
    const double latency_us =
        static_cast<double>(detail::realtime_ns() - s.raw.host_receive_ns) * 1e-3;
    hist.add(latency_us);
    ++ticks;
    if (datasets::is_deadline_miss(latency_us * 1e-6, ts)) ++misses;
    Row r;
    r.v[kTime] = t;
    r.v[kTorqueCmd] = std::isfinite(requested) ? requested : 0.0;
    r.v[kTorque] = applied;
    r.v[kJointRef] = std::isfinite(ws.joint_ref_rad) ? ws.joint_ref_rad : 0.0;
    r.v[kJointAngle] = s.joint_angle_rad;
    r.v[kGauge1] = s.curvature_per_m[0];
    r.v[kGauge2] = s.curvature_per_m[1];
    r.v[kGauge3] = s.curvature_per_m[2];
    r.v[kTip] = std::isfinite(s.tip_truth_m) ? s.tip_truth_m : 0.0;
    r.v[kSequence] = static_cast<double>(s.sequence);
    r.v[kLatency] = latency_us * 1e-6;
    r.v[kTipEstimate] = safety.estimated_tip_deflection_m();
    r.v[kTipRef] = std::isfinite(ws.tip_ref_m) ? ws.tip_ref_m : 0.0;
    r.v[kGamma] = std::isfinite(ws.gamma_1) ? ws.gamma_1 : 0.0;
    r.v[kGammaRef] = std::isfinite(ws.gamma_ref_1) ? ws.gamma_ref_1 : 0.0;
    r.trip = safety.tripped();
    if (!ring.push(r)) {
      if (paced) {
        overflows.fetch_add(1, std::memory_order_relaxed);  // a tick is never late for the log
      } else {
        // Unpaced (sim:fast): no clock to keep, so the loop waits for the writer rather than
        // lose the row; the writer drains every 5 ms until loop_done, whatever its errors.
        while (!ring.push(r)) std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
    }
    if (backend.fault()) {
      safety.trip(Trip::kBackendFault, backend.fault().message);
      break;
    }
    if (safety.stopped()) break;
  }
  backend.disarm();
  if (report.realtime.fifo) pthread_setschedparam(pthread_self(), old_policy, &old_param);
  loop_done.store(true, std::memory_order_release);
  writer_thread.join();
  report.counters = backend.counters();
  backend.close();
  drain_events();
  report.events_overflowed = backend.events_overflowed();
  try {
    event_writer->close();
  } catch (const std::exception& ex) {
    if (writer_error.empty()) writer_error = ex.what();
  }
  report.events_recorded = event_writer->rows_written();

  report.timing.ticks = ticks;
  report.timing.deadline_misses = misses;
  report.timing.p50_us = hist.percentile(0.5);
  report.timing.p99_us = hist.percentile(0.99);
  report.timing.p999_us = hist.percentile(0.999);
  report.timing.max_us = hist.max();
  report.trip = safety.tripped();
  report.clean =
      clean_stop && (safety.tripped() == Trip::kNone || safety.tripped() == Trip::kStopRequested);
  report.stop_reason = end_reason ? end_reason : safety.message();
  if (report.trip == Trip::kSensorTimeout && report.platform &&
      !report.platform_verdict.holds_sensor_timeout) {
    // The measurement before the run predicted this: say so, with the fix.
    report.stop_reason += "; this host's wake-up latency (max " + fmt(report.platform->max_us) +
                          " us before the run) does not hold a " +
                          std::to_string(o.limits.sensor_timeout_periods) +
                          "-period timeout: try --sensor-timeout " +
                          std::to_string(report.platform_verdict.suggested_sensor_timeout_periods) +
                          " (flexid rig check)";
  }
  report.ring_overflows = overflows.load();
  if (rls) {
    rls->refresh_modes();
    report.rls_modes = rls->modes();
    report.rls_parameters = rls->parameters();
    if (rls->updates() > 0) {
      report.rls_model = rls->discrete_model();
      const std::string path =
          o.rls_model_path.empty() ? o.log_path + ".rls-model.yaml" : o.rls_model_path;
      // The model file (docs/model-format.md): design, validate and report read it as they read
      // any identified model (a discrete model becomes continuous by the ZOH inverse it is exact
      // for). Replaced with the log it belongs to.
      datasets::ModelFile f;
      f.kind = datasets::ModelKind::kStateSpace;
      f.method = "live-rls";
      f.structure = "grey-box M, C, K by live RLS (ZOH-exact), " + std::to_string(rls->updates()) +
                    " updates";
      f.logs = {o.log_path};
      f.state_space = *report.rls_model;
      f.sample_period_s = f.state_space.sample_period_s();
      f.inputs = {std::string(datasets::columns::kTorque)};
      for (int i = 0; i < f.state_space.outputs(); ++i) {
        const auto& names = f.state_space.output_names;
        f.outputs.push_back(
            i < static_cast<int>(names.size()) && !names[i].empty()
                ? datasets::column_of_channel(names[i])
                : std::string(i == 0 ? datasets::columns::kTip : "y" + std::to_string(i + 1)));
      }
      const Eigen::Matrix<double, 7, 3> theta = rls->parameters();
      f.details = {{"parameters_seed_eq_4_50", Eigen::MatrixXd(theta)}};
      datasets::save_model_file(path, f, true);
      meta.extra["rig_rls_model_file"] = path;
    }
  }
  if (!writer_error.empty()) report.stop_reason += "; log writer error: " + writer_error;
  if (!observer_error.empty())
    report.stop_reason += "; live view/recorder error: " + observer_error;
  report.rows_logged = writer->rows_written();
  writer->close();

  // Final metadata: timing, faults, transport counters.
  meta.start_time_utc = writer->metadata().start_time_utc;
  meta.extra["rig_status"] = report.clean ? "completed" : "stopped by a fault";
  meta.extra["rig_stop_reason"] = report.stop_reason;
  meta.extra["rig_trip"] = to_string(report.trip);
  meta.extra["rig_timing_ticks"] = std::to_string(ticks);
  meta.extra["rig_timing_deadline_misses"] = std::to_string(misses);
  meta.extra["rig_timing_latency_p50_us"] = fmt(report.timing.p50_us);
  meta.extra["rig_timing_latency_p99_us"] = fmt(report.timing.p99_us);
  meta.extra["rig_timing_latency_p999_us"] = fmt(report.timing.p999_us);
  meta.extra["rig_timing_latency_max_us"] = fmt(report.timing.max_us);
  meta.extra["rig_timing_realtime"] = report.realtime.summary();
  if (!report.realtime.warning.empty()) meta.extra["rig_timing_warning"] = report.realtime.warning;
  meta.extra["rig_ring_overflows"] = std::to_string(report.ring_overflows);
  const auto& sc = report.counters.sensor;
  meta.extra["rig_sensor_first_sequence"] = std::to_string(report.first_sequence);
  meta.extra["rig_sensor_last_sequence"] = std::to_string(report.last_sequence);
  meta.extra["rig_sensor_received"] = std::to_string(sc.received);
  meta.extra["rig_sensor_accepted"] = std::to_string(sc.accepted);
  meta.extra["rig_sensor_lost"] = std::to_string(sc.lost);
  meta.extra["rig_sensor_superseded"] = std::to_string(sc.superseded);
  meta.extra["rig_sensor_short"] = std::to_string(sc.short_packets);
  meta.extra["rig_sensor_corrupt"] = std::to_string(sc.corrupt);
  meta.extra["rig_sensor_wrong_version"] = std::to_string(sc.wrong_version);
  meta.extra["rig_sensor_foreign_peer"] = std::to_string(sc.foreign_peer);
  meta.extra["rig_sensor_unauthenticated"] = std::to_string(sc.unauthenticated);
  meta.extra["rig_sensor_handshake"] = std::to_string(sc.handshake);
  meta.extra["rig_events_recorded"] = std::to_string(report.events_recorded);
  meta.extra["rig_events_overflowed"] = std::to_string(report.events_overflowed);
  meta.extra["rig_sensor_duplicates"] = std::to_string(sc.duplicates);
  meta.extra["rig_sensor_out_of_order"] = std::to_string(sc.out_of_order);
  meta.extra["rig_commands_sent"] = std::to_string(report.counters.commands_sent);
  datasets::write_log_metadata(datasets::sidecar_path(o.log_path), meta, true);
  notify([&](LoopObserver& obs) { obs.finish(report); });
  return report;
}

}  // namespace flexid::rig
