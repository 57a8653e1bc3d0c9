// flexid report model|run: self-contained HTML reports (docs/reports.md).
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/report/html.hpp"
#include "flexid/report/model_report.hpp"
#include "flexid/report/run_report.hpp"
#include "flexid/version.hpp"
#include "log_options.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {
namespace {

report::Provenance provenance(const std::vector<std::string>& inputs) {
  report::Provenance p;
  p.command = report::shell_command_line(own_argv());
  p.flexid_version = FLEXID_VERSION;
  p.created_utc = report::utc_now_iso8601();
  for (const auto& f : inputs) p.inputs.push_back(report::describe_input(f));
  return p;
}

struct Args {
  report::ModelReportOptions model;
  std::string range, initial_condition = "estimate";
  LogOptions model_log, run_log;
  report::RunReportOptions run;
  std::string out;
  bool force = false;
  bool static_plots = false;
};

// Both reports: interactive plots by default, gnuplot SVG on request.
void add_rendering_flag(CLI::App* cmd, Args& a) {
  cmd->add_flag("--static", a.static_plots,
                "Static gnuplot SVG plots and no script (default: interactive uPlot plots with "
                "zoom, pan, hover read-out and legend toggling, inlined for offline use)");
}

report::PlotRendering rendering(const Args& a) {
  return a.static_plots ? report::PlotRendering::kStatic : report::PlotRendering::kInteractive;
}

void write(const Args& a, const std::string& html) {
  write_output_file(a.out, html, a.force);
  record_written(a.out);
  summary()["report"] = a.out;
  summary()["bytes"] = html.size();
  results() << "report: wrote " << a.out << " (" << html.size() / 1024 << " KiB)\n";
}

const bool registered = register_command("report", [](CLI::App& app) {
  auto args = std::make_shared<Args>();
  CLI::App* report = app.add_subcommand("report", "Write a self-contained HTML report");
  report->require_subcommand(1);

  CLI::App* model = report->add_subcommand(
      "model", "Identified models against a log: fits, residuals, poles/zeros, Bode, parameters");
  model->add_option("models", args->model.model_files, "Model files (YAML)")
      ->required()
      ->check(CLI::ExistingFile);
  model->add_option("--log", args->model.log_file, "Validation log (CSV + YAML sidecar)")
      ->required()
      ->check(CLI::ExistingFile);
  model->add_option("--input", args->model.input_column,
                    "Log input column (default: each model's own input)");
  model->add_option("--output", args->model.output_column,
                    "Log output column (default: each model's own output)");
  model->add_option("--range", args->range,
                    "Score only T0:T1 [s] (default: the first model's validation range when the "
                    "log is its own, else the whole log)");
  add_initial_condition_option(model, args->initial_condition);
  add_log_options(model, args->model_log);
  model->add_option(
      "--preset", args->model.preset,
      "Physical model preset for comparison (default: the log's preset, else ist-rig)");
  model->add_option("--params", args->model.params_file, "Physical parameter file instead")
      ->check(CLI::ExistingFile);
  model
      ->add_option("--pz-plane", args->model.pz_plane,
                   "Pole-zero map in the s-plane (discrete roots mapped by ln(z)/T) or z-plane")
      ->check(CLI::IsMember({"s", "z"}))
      ->capture_default_str();
  model->add_option("--horizon", args->model.horizon, "k of the k-step prediction fit")
      ->capture_default_str();
  model->add_option("--max-lag", args->model.max_lag, "Lags of the residual correlations")
      ->capture_default_str();
  model->add_option("--out", args->out, "Report file")->required();
  model->add_flag("--force", args->force, "Overwrite the report file");
  add_rendering_flag(model, *args);
  model->callback([args] {
    args->model.rendering = rendering(*args);
    std::vector<std::string> inputs = args->model.model_files;
    inputs.push_back(args->model.log_file);
    const std::string sidecar = datasets::sidecar_path(args->model.log_file);
    if (std::ifstream(sidecar)) inputs.push_back(sidecar);
    if (!args->model.params_file.empty()) inputs.push_back(args->model.params_file);
    args->model.provenance = provenance(inputs);
    if (!args->range.empty()) args->model.range = parse_range(args->range, "--range");
    args->model.initial_condition = parse_initial_condition(args->initial_condition);
    args->model.log_import = import_options(args->model_log);
    write(*args, report::build_model_report(args->model));
  });

  CLI::App* run = report->add_subcommand(
      "run", "Closed-loop runs side by side: tip, error, deformation, torque, gamma, timing");
  run->add_option("logs", args->run.log_files, "Run logs (CSV + YAML sidecar)")
      ->required()
      ->check(CLI::ExistingFile);
  run->add_option("--summary", args->run.summary_csv, "Scenario summary CSV to include")
      ->check(CLI::ExistingFile);
  run->add_option("--preset", args->run.preset,
                  "Arm geometry for the deformation when a log has no parameters")
      ->capture_default_str();
  run->add_option("--out", args->out, "Report file")->required();
  run->add_flag("--force", args->force, "Overwrite the report file");
  add_log_options(run, args->run_log);
  add_rendering_flag(run, *args);
  run->callback([args] {
    args->run.rendering = rendering(*args);
    std::vector<std::string> inputs;
    for (const auto& f : args->run.log_files) {
      inputs.push_back(f);
      const std::string sidecar = datasets::sidecar_path(f);
      if (std::ifstream(sidecar)) inputs.push_back(sidecar);
    }
    if (!args->run.summary_csv.empty()) inputs.push_back(args->run.summary_csv);
    args->run.provenance = provenance(inputs);
    args->run.log_import = import_options(args->run_log);
    write(*args, report::build_run_report(args->run));
  });
});

}  // namespace
}  // namespace flexid::cli
