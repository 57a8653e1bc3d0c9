#include "flexid/report/run_report.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/model/params.hpp"

namespace flexid::report {
namespace {

namespace col = datasets::columns;

std::vector<double> to_std(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

constexpr std::uint32_t kPalette[] = {0x0072b2, 0xd55e00, 0x009e73, 0xcc79a7,
                                      0xe69f00, 0x56b4e9, 0x000000};
std::uint32_t color(std::size_t i) { return kPalette[i % std::size(kPalette)]; }

bool contains(const std::string& s, std::string_view part) {
  return s.find(part) != std::string::npos;
}
bool ends_with(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Loop-timing columns written by the rig loop (e.g. ctrl_loop_period_s, ctrl_compute_time_s).
bool is_timing_column(const std::string& c) {
  return c != col::kTime && ends_with(c, "_s") &&
         (contains(c, "loop") || contains(c, "cycle") || contains(c, "latency") ||
          contains(c, "jitter") || contains(c, "compute") || contains(c, "overrun"));
}
bool is_safety_column(const std::string& c) {
  return contains(c, "safety") || contains(c, "fault") || contains(c, "trip");
}
bool is_gamma_column(const std::string& c) { return c.rfind("ctrl_gamma", 0) == 0; }
bool is_reference(const std::string& c) {
  return contains(c, "ref") || contains(c, "desired") || contains(c, "_d_");
}

struct Run {
  std::string name, file;
  datasets::Dataset data;
  double reach_m = 0.0;  ///< r + L of the arm, for the deformation.
};

}  // namespace

void read_csv_table(const std::string& path, std::vector<std::string>& header,
                    std::vector<std::vector<std::string>>& rows) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot read the summary table");
  auto split = [](const std::string& line) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream is(line);
    while (std::getline(is, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    return cells;
  };
  std::string line;
  header.clear();
  rows.clear();
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (header.empty()) {
      header = split(line);
    } else {
      rows.push_back(split(line));
    }
  }
  if (header.empty()) throw std::invalid_argument(path + ": empty summary table");
}

RunMetrics measure_run(const datasets::Dataset& d, const std::string& name,
                       std::vector<std::string>& warnings) {
  RunMetrics m;
  m.name = name;
  const Eigen::VectorXd t = d.time();
  m.duration_s = t.size() == 0 ? 0.0 : t(t.size() - 1) - t(0);
  m.max_loop_time_s = std::nan("");
  if (d.has(col::kTip) && d.has(col::kTipReference)) {
    const Eigen::VectorXd e = d.column(col::kTipReference) - d.column(col::kTip);
    m.rms_tracking_error_m = std::sqrt(e.squaredNorm() / std::max<Eigen::Index>(1, e.size()));
    m.peak_tracking_error_m = e.size() ? e.cwiseAbs().maxCoeff() : 0.0;
  } else {
    m.rms_tracking_error_m = m.peak_tracking_error_m = std::nan("");
    warnings.push_back(name + ": no " + std::string(col::kTip) + " and " +
                       std::string(col::kTipReference) + " columns: no tracking error");
  }
  // The applied torque when logged, else the commanded one.
  for (auto column : {col::kTorque, col::kTorqueCommand}) {
    if (!d.has(column) || d.samples() == 0) continue;
    if (column == col::kTorque || !d.has(col::kTorque)) {
      m.peak_torque_n_m = d.column(column).cwiseAbs().maxCoeff();
    }
  }
  for (const std::string& c : d.names()) {
    if (is_gamma_column(c) || d.samples() == 0) continue;
    if (is_timing_column(c)) {
      if (contains(c, "period") || contains(c, "loop") || contains(c, "compute") ||
          contains(c, "latency")) {
        const double v = d.column(c).maxCoeff();
        m.max_loop_time_s = std::isnan(m.max_loop_time_s) ? v : std::max(m.max_loop_time_s, v);
      }
    } else if (is_safety_column(c)) {
      // One event per rising edge of a safety/fault column.
      const Eigen::VectorXd v = d.column(c);
      for (Eigen::Index k = 0; k < v.size(); ++k) {
        if (v(k) != 0.0 && (k == 0 || v(k - 1) == 0.0)) m.events.push_back({c, t(k), v(k), {}});
      }
    }
  }
  if (const auto it = d.metadata.find("extra.rig_timing_deadline_misses"); it != d.metadata.end()) {
    try {
      m.deadline_misses = std::stoll(it->second);
    } catch (const std::exception&) {
      warnings.push_back(name + ": rig_timing_deadline_misses is not a count: '" + it->second +
                         "'");
    }
  }
  // A trip or fault the rig recorded in the log's metadata (no time: when the run stopped).
  for (const auto& [key, value] : d.metadata) {
    if (contains(key, "safety") || contains(key, "fault")) {
      m.events.push_back({key, std::nan(""), std::nan(""), value});
    }
  }
  m.safety_events = static_cast<int>(m.events.size());
  return m;
}

std::string build_run_report(const RunReportOptions& o) {
  if (o.log_files.empty()) throw std::invalid_argument("report run: no log file given");
  std::vector<Run> runs;
  std::vector<std::string> warnings;
  const model::PhysicalParams fallback = model::preset(o.preset);
  for (const auto& f : o.log_files) {
    Run r;
    r.file = f;
    r.name = std::filesystem::path(f).stem().string();
    for (const auto& other : runs) {
      if (other.name == r.name) r.name += " (" + std::to_string(runs.size() + 1) + ")";
    }
    // Rig logs skip the samples whose sensor packet was superseded or lost: plotted against
    // time_s they are fine, and the reader says how many are missing.
    datasets::LogImportOptions ro = o.log_import;
    ro.allow_missing_samples = true;
    datasets::LoadedLog log = datasets::load_any_log(f, ro);
    for (const auto& w : log.warnings) warnings.push_back(r.name + ": " + w);
    r.data = std::move(log.data);
    const model::PhysicalParams& p = log.metadata.has_params ? log.metadata.params : fallback;
    r.reach_m = p.hub_radius_m + p.beam_length_m;
    runs.push_back(std::move(r));
  }

  Plot tip{"tip-trajectory", "Tip trajectory: desired vs actual", "time [s]", "tip [m]"};
  Plot err{"tracking-error", "Tracking error (desired - actual tip)", "time [s]", "error [m]"};
  Plot def{"tip-deformation", "Tip deformation nu(L)", "time [s]", "deflection [m]"};
  Plot torque{"torque", "Torque", "time [s]", "torque [N m]"};
  Plot joint{"joint-angle", "Joint angle", "time [s]", "angle [rad]"};
  Plot gamma{"gamma", "Path variable: gamma vs desired gamma", "time [s]", "gamma"};
  Plot timing{"loop-timing", "Loop timing", "time [s]", "time [ms]"};
  Plot safety{"safety-events", "Safety events", "time [s]", "active"};
  Plot timing_hist{"loop-timing-histogram", "Loop timing histogram", "time [ms]",
                   "samples (log scale)"};
  timing_hist.log_y = true;
  double deadline_ms = 0.0;
  std::vector<std::vector<std::string>> rows;
  std::vector<std::vector<std::string>> events;
  bool have_gamma = false, have_timing = false, have_safety = false;

  for (std::size_t i = 0; i < runs.size(); ++i) {
    const Run& r = runs[i];
    const datasets::Dataset& d = r.data;
    const std::vector<double> t = to_std(d.time());
    const std::uint32_t c = color(i);
    const std::string& n = r.name;
    const RunMetrics m = measure_run(d, n, warnings);
    if (d.has(col::kTip)) {
      tip.series.push_back(
          {n + ": actual", t, to_std(d.column(col::kTip)), SeriesStyle::kLine, 2, c});
    }
    if (d.has(col::kTipReference)) {
      tip.series.push_back({n + ": desired", t, to_std(d.column(col::kTipReference)),
                            SeriesStyle::kLine, 2, c, true});
    }
    if (d.has(col::kTip) && d.has(col::kTipReference)) {
      const Eigen::VectorXd e = d.column(col::kTipReference) - d.column(col::kTip);
      err.series.push_back({n, t, to_std(e), SeriesStyle::kLine, 2, c});
    }
    if (d.has("sim_tip_deflection_m")) {
      def.series.push_back(
          {n, t, to_std(d.column("sim_tip_deflection_m")), SeriesStyle::kLine, 2, c});
    } else if (d.has(col::kTip) && d.has(col::kJointAngle)) {
      const Eigen::VectorXd nu = d.column(col::kTip) - r.reach_m * d.column(col::kJointAngle);
      def.series.push_back({n, t, to_std(nu), SeriesStyle::kLine, 2, c});
    }
    for (auto name : {col::kTorque, col::kTorqueCommand}) {
      if (!d.has(name)) continue;
      const bool cmd = name == col::kTorqueCommand;
      torque.series.push_back({n + (cmd ? ": commanded" : ": applied"), t, to_std(d.column(name)),
                               SeriesStyle::kSteps, 2, c, cmd});
    }
    if (d.has(col::kJointAngle)) {
      joint.series.push_back(
          {n + ": measured", t, to_std(d.column(col::kJointAngle)), SeriesStyle::kLine, 2, c});
    }
    if (d.has(col::kJointReference)) {
      joint.series.push_back({n + ": reference", t, to_std(d.column(col::kJointReference)),
                              SeriesStyle::kLine, 2, c, true});
    }
    for (const std::string& cname : d.names()) {
      if (is_gamma_column(cname)) {
        have_gamma = true;
        gamma.series.push_back({n + ": " + cname, t, to_std(d.column(cname)), SeriesStyle::kLine, 2,
                                c, is_reference(cname)});
      } else if (is_timing_column(cname)) {
        have_timing = true;
        const Eigen::VectorXd ms = d.column(cname) * 1e3;
        timing.series.push_back({n + ": " + cname, t, to_std(ms), SeriesStyle::kLine, 2, c});
        // The deadline is the sample period: a latency or compute time beyond it, or a measured
        // period beyond 1.5 of it (a late tick), is marked; the histogram shows how the rest
        // spread below it.
        const double period_ms = d.sample_period_s() * 1e3;
        deadline_ms = std::max(deadline_ms, period_ms);
        const bool measured_period = contains(cname, "period");
        Series miss{n + ": " + cname + " late", {}, {}, SeriesStyle::kPoints, 2, c};
        miss.marker = 7;
        for (Eigen::Index k = 0; k < ms.size(); ++k) {
          if (measured_period ? ms(k) > 1.5 * period_ms
                              : datasets::is_deadline_miss(ms(k) * 1e-3, d.sample_period_s())) {
            miss.x.push_back(t[static_cast<std::size_t>(k)]);
            miss.y.push_back(ms(k));
          }
        }
        if (!miss.x.empty()) timing.series.push_back(std::move(miss));
        constexpr int kBins = 60;
        const double top = std::max(ms.maxCoeff(), period_ms) * 1.02;
        std::vector<double> centres(kBins), counts(kBins, 0.0);
        for (int b = 0; b < kBins; ++b) centres[b] = (b + 0.5) * top / kBins;
        for (Eigen::Index k = 0; k < ms.size(); ++k) {
          if (!std::isfinite(ms(k)) || ms(k) < 0.0) continue;
          counts[std::min(kBins - 1, static_cast<int>(ms(k) / top * kBins))] += 1.0;
        }
        // Empty bins are gaps (log scale), not zeros.
        for (double& v : counts) {
          if (v == 0.0) v = std::numeric_limits<double>::quiet_NaN();
        }
        timing_hist.series.push_back(
            {n + ": " + cname, centres, counts, SeriesStyle::kImpulses, 4, c});
      } else if (is_safety_column(cname)) {
        have_safety = true;
        safety.series.push_back(
            {n + ": " + cname, t, to_std(d.column(cname)), SeriesStyle::kSteps, 2, c});
      }
    }
    for (const SafetyEvent& e : m.events) {
      events.push_back({n, e.source, std::isnan(e.time_s) ? "\u2014" : format_number(e.time_s, 6),
                        e.text.empty() ? format_number(e.value, 6) : e.text});
    }
    rows.push_back(
        {m.name, format_number(m.duration_s, 5), format_number(m.rms_tracking_error_m, 4),
         format_number(m.peak_tracking_error_m, 4), format_number(m.peak_torque_n_m, 4),
         std::isnan(m.max_loop_time_s) ? "\u2014" : format_number(m.max_loop_time_s * 1e3, 4),
         m.deadline_misses < 0 ? "\u2014" : std::to_string(m.deadline_misses),
         std::to_string(m.safety_events)});
  }

  HtmlReport html("flexid run report", o.rendering);
  html.paragraph(std::to_string(runs.size()) +
                 " run(s): solid lines are measured, dashed lines "
                 "desired/commanded; one colour per run.");
  html.table({"run", "duration [s]", "RMS tracking error [m]", "peak tracking error [m]",
              "peak torque [N m]", "max loop time [ms]", "deadline misses", "safety events"},
             rows, "run-table", {}, true);
  html.heading("Tip", 2, "tip");
  // Plots of data no run has are left out (said in a line instead of an empty frame).
  if (!tip.series.empty()) html.plot(tip);
  if (!err.series.empty()) {
    html.plot(err);
  } else {
    html.paragraph("No run logs both tip_m and tip_ref_m: no tracking error to plot.");
  }
  if (!def.series.empty()) {
    html.plot(def, "nu(L) = tip - (r + L) theta unless the log records the simulated deflection.");
  }
  html.heading("Actuation and joint", 2, "actuation");
  html.plot_row({torque, joint});
  html.heading("Path following", 2, "path-following");
  if (have_gamma) {
    html.plot(gamma);
  } else {
    html.paragraph(
        "No run logs the path variable (ctrl_gamma* columns): no path-following "
        "controller in these runs.");
  }
  html.heading("Loop timing and safety", 2, "loop");
  if (have_timing) {
    timing.horizontal_lines = {deadline_ms};
    timing.horizontal_lines_label = "sample period (deadline)";
    html.plot(timing,
              "Filled circles: late samples (a latency or compute time beyond the sample "
              "period, a measured period beyond 1.5 of it).");
    timing_hist.vertical_lines = {deadline_ms};
    html.plot(timing_hist, "Dotted line: the sample period (the deadline).");
  } else {
    html.paragraph("No loop-timing columns in these logs.");
  }
  if (have_safety) {
    html.plot(safety);
  } else {
    html.paragraph("No safety-event columns in these logs.");
  }
  if (!events.empty()) html.table({"run", "event", "time [s]", "value"}, events, "safety-table");
  if (!o.summary_csv.empty()) {
    std::vector<std::string> header;
    std::vector<std::vector<std::string>> srows;
    read_csv_table(o.summary_csv, header, srows);
    html.heading("Scenario summary", 2, "scenario-summary");
    html.table(header, srows, "summary-table", o.summary_csv, true);
  }
  html.heading("Warnings", 2, "warnings-heading");
  html.warnings(warnings, "warnings");
  html.provenance(o.provenance);
  return html.str();
}

}  // namespace flexid::report
