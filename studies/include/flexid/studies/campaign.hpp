#pragma once
// Robustness campaigns: run_scenarios() runs every controller x scenario x repetition of a
// scenario file on the simulated rig (the nonlinear simulator with the rig's parameters, in
// process) or through the rig loop on any backend, and judges each run by the one closed-loop
// metrics definition (control/closed_loop.hpp) against the file's limits. CSV columns:
// docs/scenarios.md.
#include <Eigen/Dense>
#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "flexid/model/simulator.hpp"
#include "flexid/rig/safety.hpp"
#include "flexid/rig/udp_backend.hpp"
#include "flexid/studies/scenario_file.hpp"

namespace flexid::studies {

struct ScenarioResult {
  /// Position in the whole campaign (controller-major, then scenario, then repetition): the
  /// key that shards, merges and resumes use.
  std::size_t run_index = 0;
  std::string controller, scenario;
  int repetition = 0;
  std::uint64_t seed = 0;
  double rms_error_m = 0, peak_error_m = 0, residual_vibration_m = 0, peak_torque_n_m = 0;
  double settling_time_s = 0;  ///< Infinity when the tip never settles within the run.
  bool pass = false;
  std::string failed;         ///< Limits violated ("rms_error_m;settling_time_s") or the fault.
  std::string status = "ok";  ///< "ok" or "fault: <simulator message>".
  /// Per tick, control::ClosedLoopColumn layout: t, tip, reference, applied torque, tip
  /// deflection, joint angle, gamma.
  Eigen::MatrixXd log;
};

struct ScenarioRunOptions {
  int jobs = 1;            ///< Worker threads; results do not depend on it.
  bool keep_logs = false;  ///< Fill ScenarioResult::log.
  /// "" (default): the in-process nonlinear simulator, runs in parallel. Otherwise a backend
  /// spec ("sim", "sim:fast", "udp://HOST:PORT"): every run goes through run_loop as
  /// `flexid rig run` does (calibration, safety limits, logging). There the perturbations act
  /// where a real rig allows: disturbance and noise torques are added to the command (so they
  /// pass the torque and rate limits), measurement noise to the samples the controller sees.
  /// Parameter spreads need the simulated rig (sim, sim:fast); udp runs go one at a time.
  std::string backend;
  /// Overrides the file's plant.integrator (in-process runs and the sim backends).
  std::optional<model::IntegrationMethod> integrator;
  /// Backend runs: one log per run, "<controller>-<scenario>-<repetition>.csv", in this
  /// directory; empty: a temporary directory, removed afterwards.
  std::string log_dir;
  bool overwrite_logs = false;  ///< Replace existing logs in log_dir (else an error).
  rig::SafetyLimits limits;     ///< Backend runs: the loop's limits.
  /// Backend runs on a paced backend (sim, udp): SCHED_FIFO + mlockall for the loop thread when
  /// permitted, as `rig run` does. Never for sim:fast, whose loop runs flat out and would
  /// starve the machine at real-time priority.
  bool realtime = false;
  /// udp runs: wait this long before each run after the first, so that the arm (which keeps
  /// its state between runs) is at rest when calibration zeroes the encoder and the gauges.
  double settle_s = 1.0;
  /// udp runs: the link (key or insecure, bind address); host, port and period come from
  /// `backend` and the controller.
  rig::UdpBackendOptions link;
  /// When set and true (SIGINT): no further run starts, a backend run in progress stops as
  /// `rig run` does (torque ramped to zero, its log kept) and is left out of the results, an
  /// in-process run in progress finishes. run_scenarios returns the finished runs, in order.
  const std::atomic<bool>* stop_request = nullptr;
  /// Run only these runs of the campaign (ScenarioResult::run_index; any order, duplicates
  /// ignored); empty: all. A shard (`--shard K/N`: the indices i with i mod N = K - 1) or the
  /// runs a resumed campaign still lacks. Each run's seed depends on its index only, so the
  /// rows are the same as in the whole campaign.
  std::vector<std::size_t> only_runs;
  /// Called after each finished run (from the worker threads, one call at a time) with the
  /// number of runs finished so far and the total: progress for long campaigns.
  std::function<void(const ScenarioResult&, std::size_t finished, std::size_t total)> on_result;
  /// Set: a run that throws (its design, its log file, its device) is reported here, from the
  /// worker thread, one call at a time with on_result, and the campaign goes on; run_scenarios
  /// returns the other runs. Unset: run_scenarios throws the first such error once the other
  /// runs are done.
  std::function<void(std::size_t run_index, const std::string& error)> on_error;
  /// Return the results. Off, run_scenarios returns nothing and holds no run's result after
  /// on_result: a campaign of a million runs in constant memory (on_result streams the rows).
  bool keep_results = true;
};

/// Runs every controller x scenario x repetition (fewer when stopped: see stop_request).
/// Deterministic for the file's seed: each run's
/// seed is derived from (seed, controller, scenario, repetition) only. Throws
/// std::invalid_argument when a controller cannot be designed for the task.
std::vector<ScenarioResult> run_scenarios(const ScenarioFile& file,
                                          const ScenarioRunOptions& options = {});

/// The number of runs of the whole campaign: controllers x sum of the scenarios' repetitions.
std::size_t scenario_run_count(const ScenarioFile& file);

/// The summary table as CSV (campaign_summary_header() + one line per result, in the order
/// given; columns in docs/scenarios.md).
std::string scenario_summary_csv(const std::vector<ScenarioResult>& results);
/// One result's summary line, with its newline.
std::string scenario_summary_row(const ScenarioResult& result);

}  // namespace flexid::studies
