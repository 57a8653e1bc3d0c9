// flexid validate MODEL.yaml LOG: fit (simulation and one-step prediction) and residual tests of
// a saved model on any log.
#include <algorithm>
#include <iostream>
#include <memory>

#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/ident/validation.hpp"
#include "log_options.hpp"
#include "output.hpp"

namespace flexid::cli {

namespace {

struct ValidateArgs {
  std::string model;
  std::string log;
  std::string input, output;
  LogOptions log_options;
  std::string range;
  int horizon = 1;
  std::string initial_condition = "estimate";
};

void run(const ValidateArgs& a) {
  const datasets::ModelFile file = datasets::load_model_file(a.model);
  datasets::Dataset data = load_log(a.log, a.log_options);
  if (!a.range.empty()) {
    const auto [t0, t1] = parse_range(a.range, "--range");
    data = data.slice_time(t0, t1);
  }
  // --output names the log column; it also picks the model output when the model has it (a
  // physical model has them all).
  const ident::SimulationModel m = ident::simulation_model(
      file, data.sample_period_s(), ident::model_output_for_column(file, a.output), a.model);
  const std::string input = a.input.empty() ? m.input : a.input;
  const std::string output = a.output.empty() ? m.output : a.output;
  for (const auto& col : {input, output}) {
    if (!data.has(col)) {
      std::string known;
      for (const auto& n : data.names()) known += (known.empty() ? "" : ", ") + n;
      throw UsageError(a.log + ": no column '" + col + "' (the model " + a.model + " maps " +
                       m.input + " -> " + m.output + "; log columns: " + known +
                       "; choose others with --input / --output)");
    }
  }
  const Eigen::VectorXd u = data.column(input), y = data.column(output);
  ident::ValidationOptions vo;
  vo.initial_condition = parse_initial_condition(a.initial_condition);
  vo.horizon = a.horizon;
  const ident::Validation v =
      m.polynomial ? ident::validate(m.poly, u, y, vo) : ident::validate(m.ss, u, y, vo);
  results() << "model        " << a.model << ": " << datasets::to_string(file.kind) << ", "
            << m.description << "\n";
  results() << "data         " << a.log << " (" << data.samples() << " samples, " << input << " -> "
            << output << ")\n";
  const Eigen::VectorXcd poles =
      m.polynomial ? ident::input_transfer_function(m.poly).poles() : m.ss.poles();
  double worst = 0.0;
  for (Eigen::Index i = 0; i < poles.size(); ++i) worst = std::max(worst, std::abs(poles(i)));
  const bool unstable = worst > 1.0 + 1e-9;
  if (unstable) {
    const std::string text = "the model is unstable (a pole at |z| = " + std::to_string(worst) +
                             " > 1): its simulation diverges and the simulation fit says "
                             "nothing; judge it by the prediction fit";
    results() << "warning      " << text << "\n";
    record_warning(text);
  }
  results() << v.report();
  for (const auto& w : v.warnings) record_warning(w);
  summary() = validation_json(v);
  summary()["model"] = a.model;
  summary()["model_kind"] = datasets::to_string(file.kind);
  summary()["model_description"] = m.description;
  summary()["log"] = a.log;
  summary()["samples"] = data.samples();
  summary()["input"] = input;
  summary()["output"] = output;
  summary()["max_pole_magnitude"] = worst;
  summary()["horizon"] = a.horizon;
}

const bool registered = register_command("validate", [](CLI::App& app) {
  auto args = std::make_shared<ValidateArgs>();
  CLI::App* cmd =
      app.add_subcommand("validate", "Fit and residual tests of a saved model on a log");
  cmd->add_option("model", args->model, "Model file of any kind (docs/model-format.md)")
      ->required();
  cmd->add_option("log", args->log, "flexid log or plain numeric file")->required();
  cmd->add_option("--input", args->input, "Input column (default: the model's)");
  cmd->add_option("--output", args->output, "Output column (default: the model's)");
  add_log_options(cmd, args->log_options);
  cmd->add_option("--range", args->range, "Only the samples in T0:T1 [s]");
  cmd->add_option("--horizon", args->horizon, "Prediction horizon k for the prediction fit")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  add_initial_condition_option(cmd, args->initial_condition);
  cmd->callback([args] { run_with_usage_errors([&] { run(*args); }); });
});

}  // namespace
}  // namespace flexid::cli
