// flexid simulate: run an experiment on the simulated IST rig and write a flexid log.
#include <unistd.h>

#include <cstdio>
#include <iostream>

#include "command.hpp"
#include "flexid/datasets/excitation.hpp"
#include "flexid/datasets/experiment.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/model/simulator.hpp"
#include "flexid/rig/safety.hpp"
#include "option_checks.hpp"
#include "output.hpp"

namespace flexid::cli {
namespace {

constexpr const char* kInputHelp =
    "Excitation, KIND:key=value,... (amplitudes in N m; joint-* in rad).\n"
    "  step:amplitude=A[,start=0]\n"
    "  pulse:amplitude=A,width=W,period=P[,count=0]\n"
    "  square:amplitude=A,period=P[,duty=0.5]\n"
    "  sine:amplitude=A,frequency=F[,phase=0]\n"
    "  chirp:amplitude=A,f0=F0,f1=F1,length=T[,sweep=linear|log]\n"
    "  prbs:amplitude=A,hold=H[,bits=10,seed=1]\n"
    "  multisine:amplitude=A,f0=F0,f1=F1,count=K[,spacing=log|linear]\n"
    "  zero | csv:FILE[,column=torque_cmd_Nm]\n"
    "  joint-KIND:...[,kp=600,kv=8]  joint-angle reference under the PD joint loop\n"
    "  every signal also takes start=S (0 before it) and offset=O";

struct SimulateArgs {
  std::string preset{model::kDefaultPreset};
  std::string params_file;
  std::string input;
  double duration_s = 0.0;
  std::string out;
  double ts = 1e-3;
  int elements = 1;
  std::uint64_t seed = 1;
  double velocity_filter_hz = 200.0;
  bool force = false;
  std::string integrator;
};

void run(const SimulateArgs& a) {
  datasets::ExperimentOptions o;
  if (a.params_file.empty()) {
    o.preset = a.preset;
    o.params = model::preset(a.preset);
  } else {
    o.preset.clear();
    o.params = datasets::load_params(a.params_file);
  }
  o.input = a.input;
  o.duration_s = a.duration_s;
  o.sample_period_s = a.ts;
  o.elements = a.elements;
  o.seed = a.seed;
  o.velocity_filter_hz = a.velocity_filter_hz;
  if (!a.integrator.empty()) o.integrator = model::parse_integrator(a.integrator);
  // Progress only for runs that take a while, and only where someone is watching.
  const bool show = !quiet() && isatty(STDERR_FILENO) && a.duration_s / a.ts > 20000;
  if (show) {
    o.progress = [](double f) {
      std::fprintf(stderr, "\rsimulating: %3d %%", static_cast<int>(100 * f + 0.5));
      std::fflush(stderr);
    };
  }
  datasets::LogWriterOptions w;
  w.overwrite = a.force;
  datasets::ExperimentSummary s;
  try {
    s = datasets::run_experiment(o, a.out, w);
  } catch (const model::ValidityError& e) {
    if (show) std::fprintf(stderr, "\n");
    throw UsageError(std::string(e.what()) +
                     "; reduce the amplitude or the duration to stay within the model's validity");
  }
  if (show) std::fprintf(stderr, "\n");
  record_written(a.out);
  record_written(datasets::sidecar_path(a.out));
  summary() = {{"log", a.out},
               {"samples", s.samples},
               {"max_abs_tip_deflection_m", s.max_abs_tip_deflection_m},
               {"max_abs_torque_Nm", s.max_abs_torque_n_m},
               {"saturated_samples", s.saturated_samples},
               {"wall_time_s", s.wall_time_s}};
  char line[512];
  std::snprintf(line, sizeof line,
                "wrote %s (%lld samples, %s sidecar); max |tip deflection| %.4g m "
                "(%.2g %% of L), max |torque| %.4g N m, %lld saturated samples, %.2f s\n",
                a.out.c_str(), static_cast<long long>(s.samples),
                datasets::sidecar_path(a.out).c_str(), s.max_abs_tip_deflection_m,
                100.0 * s.max_abs_tip_deflection_m / o.params.beam_length_m, s.max_abs_torque_n_m,
                static_cast<long long>(s.saturated_samples), s.wall_time_s);
  results() << line;
  const std::string lines = datasets::describe_multisine(s.excitation);
  if (!lines.empty()) {
    results() << "multisine: " << lines << "\n";
    summary()["crest_factor"] = s.excitation.crest_factor();
  }
  // The same input on the rig, under the supervisor's default limits (flexid rig excite checks
  // it before the arm moves): said here, where it costs nothing.
  const rig::SafetyLimits limits;
  if (s.max_abs_torque_n_m > limits.torque_limit_n_m) {
    warn("simulate", "the torque reaches " + std::to_string(s.max_abs_torque_n_m) +
                         " N m; on the rig it would be clamped at the default --torque-limit " +
                         std::to_string(limits.torque_limit_n_m) + " N m");
  }
  if (s.max_abs_tip_deflection_m > limits.tip_deflection_limit_m) {
    warn("simulate", "the tip deflection reaches " + std::to_string(s.max_abs_tip_deflection_m) +
                         " m; on the rig the supervisor would trip at the default --tip-limit " +
                         std::to_string(limits.tip_deflection_limit_m) + " m");
  }
}

const bool registered = register_command("simulate", [](CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "simulate",
      "Run an experiment on the simulated IST rig and write a flexid log (CSV + YAML sidecar)");
  cmd->add_option("--preset", args->preset, "Rig preset: ist or ist-rig")->capture_default_str();
  cmd->add_option("--params", args->params_file, "Parameter file (YAML) instead of a preset");
  cmd->add_option("--input", args->input, kInputHelp)->required();
  cmd->add_option("--duration", args->duration_s, "Duration [s]")
      ->required()
      ->check(finite_in(0.0, 1e5, "s", true));
  cmd->add_option("--out", args->out, "Log file to write (.csv; the sidecar is <log>.yaml)")
      ->required();
  cmd->add_option("--ts", args->ts, "Sample (control) period [s]")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--elements", args->elements, "Hermite finite elements")
      ->capture_default_str()
      ->check(CLI::Range(1, model::kMaxElements));
  cmd->add_option("--seed", args->seed, "Sensor noise seed")->capture_default_str();
  cmd->add_option("--velocity-filter", args->velocity_filter_hz,
                  "joint-* inputs: cutoff [Hz] of the PD's velocity filter (0: raw difference)")
      ->capture_default_str();
  cmd->add_flag("--force", args->force, "Replace an existing log and sidecar");
  add_integrator_option(cmd, args->integrator);
  cmd->callback([args] { run(*args); });
});

}  // namespace
}  // namespace flexid::cli
