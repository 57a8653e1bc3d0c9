// flexid refine: grey-box refinement of the physical parameters against one or several logs
// (ident/refine.hpp); writes a parameter file that `flexid model --params` and
// `flexid simulate --params` read back.
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "command.hpp"
#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/ident/refine.hpp"
#include "interrupt.hpp"
#include "log_options.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {
namespace {

struct RefineArgs {
  std::vector<std::string> logs;
  LogOptions log_options;
  std::string preset{model::kDefaultPreset};
  std::string params_file;
  std::string free = "EI,rhoA,hub_inertia";
  std::string out;
  std::string loss = "none";
  double loss_scale = 3.0;
  std::vector<std::string> bounds;
  std::vector<std::string> channels;
  int max_iterations = 50;
  int threads = 0;
  bool force = false;
  bool full = false;
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep)) {
    if (!item.empty()) v.push_back(item);
  }
  return v;
}

// NAME=LO:HI, either side may be empty.
ident::ParameterBound parse_bound(const std::string& text) {
  const auto eq = text.find('=');
  const auto colon = text.find(':', eq == std::string::npos ? 0 : eq);
  if (eq == std::string::npos || colon == std::string::npos) {
    throw UsageError("--bound '" + text + "': expected NAME=LOWER:UPPER (either may be empty)");
  }
  ident::ParameterBound b;
  b.name = text.substr(0, eq);
  const std::string lo = text.substr(eq + 1, colon - eq - 1), hi = text.substr(colon + 1);
  try {
    if (!lo.empty()) b.lower = std::stod(lo);
    if (!hi.empty()) b.upper = std::stod(hi);
  } catch (const std::exception&) {
    throw UsageError("--bound '" + text + "': the bounds must be numbers");
  }
  return b;
}

void run(const RefineArgs& a) {
  if (!a.out.empty() && !a.force && std::filesystem::exists(a.out)) {
    throw UsageError("'" + a.out + "' exists (use --force to replace it)");
  }
  const model::PhysicalParams start =
      a.params_file.empty() ? model::preset(a.preset) : datasets::load_params(a.params_file);
  std::vector<ident::RefineLog> logs;
  for (const auto& path : a.logs) {
    std::vector<std::string> warnings;
    ident::RefineLog l = ident::make_refine_log(
        datasets::read_any_log(path, import_options(a.log_options), &warnings),
        std::filesystem::path(path).filename().string());
    for (const auto& w : warnings) warn("refine", w);
    l.channels = a.channels;
    logs.push_back(std::move(l));
  }
  ident::RefineOptions o;
  o.free = split(a.free, ',');
  for (const auto& b : a.bounds) o.bounds.push_back(parse_bound(b));
  if (a.loss == "huber") {
    o.loss = ident::RobustLoss::kHuber;
  } else if (a.loss == "cauchy") {
    o.loss = ident::RobustLoss::kCauchy;
  } else if (a.loss != "none") {
    throw UsageError("--loss '" + a.loss + "': expected none, huber or cauchy");
  }
  o.loss_scale = a.loss_scale;
  o.max_iterations = a.max_iterations;
  o.threads = a.threads;
  if (!quiet()) {
    o.progress = [](const ident::RefineProgress& p) {
      std::fprintf(stderr, "refine: pass %d iteration %3d  cost %.6e  |gradient| %.3e  %.2f s\n",
                   p.pass, p.iteration, p.cost, p.gradient_max_norm, p.seconds);
      std::fflush(stderr);
    };
  }
  // Ctrl-C stops at the best estimate so far; it is printed and written like a finished fit,
  // marked interrupted (not converged), and the command exits 3.
  o.stop_requested = [] { return stop_requested(); };
  ident::RefineResult r;
  {
    const StopOnSignal stop;
    try {
      r = ident::refine(start, logs, o);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  const bool interrupted = r.report.termination == ident::Termination::kInterrupted;
  results() << r.table();
  print_result("torque_gain %.6g, gauge gains", r.torque_gain);
  for (double g : r.gauge_gain) print_result(" %.6g", g);
  print_result(", gauge offsets [1/m]");
  for (double g : r.gauge_offset_per_m) print_result(" %.6g", g);
  print_result("\n");
  if (a.full) results() << r.ceres_full << "\n";
  progress() << r.ceres_brief << "\n";
  nlohmann::json& j = summary();
  j["termination"] = ident::to_string(r.report.termination);
  j["converged"] = r.report.converged();
  j["iterations"] = r.report.iterations;
  j["initial_cost"] = to_json(r.report.initial_cost);
  j["final_cost"] = to_json(r.report.final_cost);
  j["seconds"] = r.seconds;
  j["simulations"] = r.simulations;
  j["condition_number"] = to_json(r.condition_number);
  j["identifiable"] = r.identifiable;
  nlohmann::json params = nlohmann::json::array();
  for (const auto& p : r.parameters) {
    const auto ci = p.confidence_interval(0.99);
    params.push_back({{"name", p.name},
                      {"unit", p.unit},
                      {"start", p.start},
                      {"value", p.value},
                      {"standard_deviation", to_json(p.standard_deviation)},
                      {"interval_99", {to_json(ci.first), to_json(ci.second)}},
                      {"at_bound", p.at_bound}});
  }
  j["parameters"] = params;
  nlohmann::json fits = nlohmann::json::array();
  for (const auto& f : r.fits) {
    fits.push_back({{"log", f.log},
                    {"channel", f.channel},
                    {"fit_percent", to_json(f.fit_percent)},
                    {"residual_rms", to_json(f.residual_rms)}});
  }
  j["fits"] = fits;
  j["torque_gain"] = r.torque_gain;
  j["gauge_gain"] = r.gauge_gain;
  j["gauge_offset_per_m"] = r.gauge_offset_per_m;
  for (const auto& w : r.warnings) record_warning(w);  // the table shows them
  if (!a.out.empty()) {
    // A physical model file (docs/model-format.md): the refined parameters with their standard
    // deviations and correlations; every command that takes --params or --model reads it.
    datasets::ModelFile f;
    f.kind = datasets::ModelKind::kPhysical;
    f.method = "refine";
    f.structure = "1 Hermite element (output-error refinement of the free parameters)";
    f.command = own_command_line();
    f.logs = a.logs;
    f.params = r.params;
    f.inputs = {std::string(datasets::columns::kTorque)};
    f.outputs = {std::string(datasets::columns::kTip)};
    f.warnings = r.warnings;
    double fit_sum = 0.0;
    for (const auto& c : r.fits) fit_sum += c.fit_percent;
    if (!r.fits.empty()) {
      f.fit_percent = fit_sum / static_cast<double>(r.fits.size());
      f.fit_kind = "output error, mean over " + std::to_string(r.fits.size()) + " channels";
      f.fit_data = "estimation";
    }
    const Eigen::Index n = static_cast<Eigen::Index>(r.parameters.size());
    f.estimate.values.resize(n);
    f.estimate.standard_deviations.resize(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const auto& p = r.parameters[static_cast<std::size_t>(i)];
      f.estimate.names.push_back(p.name);
      f.estimate.values(i) = p.value;
      f.estimate.standard_deviations(i) =
          std::isfinite(p.standard_deviation) ? p.standard_deviation : INFINITY;
    }
    if (r.correlation.rows() == n && r.correlation.cols() == n && r.correlation.allFinite()) {
      f.estimate.correlations = r.correlation;
    }
    if (std::isfinite(r.residual_variance)) f.estimate.noise_variance = r.residual_variance;
    f.details = {{"torque_gain", r.torque_gain},
                 {"condition_number", r.condition_number},
                 {"termination", ident::to_string(r.report.termination)}};
    datasets::save_model_file(a.out, f, a.force);
    record_written(a.out);
    results() << "wrote " << a.out
              << (interrupted ? " (interrupted: the best estimate so far)" : "") << "\n";
  }
  if (interrupted) {
    throw CommandExit(kExitInterrupted,
                      "refine: interrupted after " + std::to_string(r.report.iterations) +
                          " iterations" +
                          (a.out.empty() ? "" : "; the best estimate is in " + a.out));
  }
}

const bool registered = register_command("refine", [](CLI::App& app) {
  auto args = std::make_shared<RefineArgs>();
  CLI::App* cmd = app.add_subcommand(
      "refine",
      "Refine physical parameters (EI, rho A, hub inertia, damping, friction, calibration) by "
      "output error against one or several logs, fitted jointly");
  cmd->add_option("logs", args->logs, "Logs (.csv with YAML sidecar)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--preset", args->preset, "Start parameters: ist or ist-rig")
      ->capture_default_str();
  cmd->add_option("--params", args->params_file, "Start parameter file (YAML) instead of a preset");
  add_log_options(cmd, args->log_options);
  cmd->add_option("--free", args->free,
                  "Comma-separated free parameters: EI, rhoA, hub_inertia, zeta1, zeta2, "
                  "viscous_friction, coulomb_friction, static_friction, tip_mass, torque_gain, "
                  "gaugeN_gain, gaugeN_offset")
      ->capture_default_str();
  cmd->add_option("--bound", args->bounds,
                  "Bounds NAME=LOWER:UPPER in physical units (repeatable)");
  cmd->add_option("--channels", args->channels,
                  "Channels to fit (default joint_angle_rad and every gaugeN_per_m)")
      ->delimiter(',');
  cmd->add_option("--loss", args->loss, "Robust loss: none, huber or cauchy")
      ->capture_default_str();
  cmd->add_option("--loss-scale", args->loss_scale,
                  "Robust loss scale in noise standard deviations")
      ->capture_default_str();
  cmd->add_option("--max-iterations", args->max_iterations, "Ceres iterations per pass")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "Parallel simulations (0: all cores)")
      ->capture_default_str();
  cmd->add_option("--out", args->out,
                  "Write the refined physical model (model file, kind physical, with standard "
                  "deviations and correlations)");
  cmd->add_flag("--force", args->force, "Replace an existing --out file");
  cmd->add_flag("--full-report", args->full, "Print Ceres' full report");
  cmd->callback([args] { run(*args); });
});

}  // namespace
}  // namespace flexid::cli
