#pragma once
// `flexid report run`: closed-loop runs (logs of the rig or the simulated rig) side by side, as
// one HTML report (docs/reports.md).
#include <string>
#include <vector>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_import.hpp"
#include "flexid/report/html.hpp"

namespace flexid::report {

struct RunReportOptions {
  std::vector<std::string> log_files;
  /// For the tip deformation when a log has no sim_tip_deflection_m column and no parameters
  /// in its sidecar: nu(L) = tip - (r + L) theta with r + L from this preset.
  std::string preset = "ist-rig";
  /// Optional scenario summary CSV (flexid scenarios run) shown as a table.
  std::string summary_csv;
  /// Tracking-error band for the settling time in the per-run table [m].
  double settle_band_m = 0.005;
  /// How to read the logs (flexid logs, or other tools' files: --map, --ts, ...).
  datasets::LogImportOptions log_import;
  /// Interactive plots (the default) or gnuplot SVG without script (`--static`).
  PlotRendering rendering = PlotRendering::kInteractive;
  Provenance provenance;
};

/// A safety event of a run: the rising edge of a safety/fault/trip column, or a safety/fault
/// entry of the log's metadata (time_s and value NaN, text the recorded value).
struct SafetyEvent {
  std::string source;  ///< Column or metadata key.
  double time_s = 0.0;
  double value = 0.0;
  std::string text;
};

/// Per-run figures shown in the report's table.
struct RunMetrics {
  std::string name;
  double duration_s = 0.0;
  double rms_tracking_error_m = 0.0, peak_tracking_error_m = 0.0;
  double peak_torque_n_m = 0.0;
  /// Largest loop period, compute time or sensor-to-command latency (ctrl_latency_s) logged;
  /// NaN when the log has no timing column.
  double max_loop_time_s = 0.0;
  long long deadline_misses = -1;  ///< From the rig's metadata; -1 when not a rig log.
  int safety_events = 0;           ///< events.size()
  std::vector<SafetyEvent> events;
};

/// The run table's figures of one log: duration; RMS and peak of tip_ref_m - tip_m (NaN and a
/// warning without both columns); peak |applied torque| (else |commanded|); the largest loop
/// period/compute/latency column; the rig's deadline misses; safety events. Appends to
/// warnings what it could not compute.
RunMetrics measure_run(const datasets::Dataset& log, const std::string& name,
                       std::vector<std::string>& warnings);

/// Builds the report. Throws std::invalid_argument for unreadable logs (naming the file),
/// std::runtime_error when gnuplot fails.
std::string build_run_report(const RunReportOptions& options);

/// Reads a CSV (header line + rows) into header and rows of text cells.
void read_csv_table(const std::string& path, std::vector<std::string>& header,
                    std::vector<std::vector<std::string>>& rows);

}  // namespace flexid::report
