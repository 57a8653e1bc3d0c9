// flexid validate MODEL.yaml LOG: fit (simulation and one-step prediction) and residual tests of
// a saved model on any log.
#include <iostream>
#include <memory>

#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/ident/validation.hpp"

namespace flexid::cli {

namespace {

struct ValidateArgs {
  std::string model;
  std::string log;
  std::string input, output;
  double ts = 0.0;
  std::string columns;
  std::string range;
  int horizon = 1;
  std::string initial_condition = "estimate";
};

Eigen::VectorXd column_vector(const datasets::YamlReader& r, const char* key) {
  const Eigen::MatrixXd m = r.matrix(key);
  return Eigen::Map<const Eigen::VectorXd>(m.data(), m.size());
}

void run(const ValidateArgs& a) {
  const datasets::YamlReader doc = datasets::YamlReader::open(a.model);
  std::string input = a.input, output = a.output;
  if (input.empty()) input = doc.has("input") ? doc.text("input") : "torque_Nm";
  if (output.empty()) output = doc.has("output") ? doc.text("output") : "tip_m";
  datasets::Dataset data = load_dataset(a.log, a.columns, a.ts);
  if (!a.range.empty()) {
    const auto [t0, t1] = parse_range(a.range, "--range");
    data = data.slice_time(t0, t1);
  }
  for (const auto& col : {input, output}) {
    if (!data.has(col)) throw UsageError(a.log + ": no column '" + col + "'");
  }
  const Eigen::VectorXd u = data.column(input), y = data.column(output);
  ident::ValidationOptions vo;
  vo.initial_condition = parse_initial_condition(a.initial_condition);
  vo.horizon = a.horizon;
  ident::Validation v;
  std::string what;
  if (doc.has("a") && doc.has("b")) {
    ident::PolynomialModel m;
    m.a = column_vector(doc, "a");
    m.b = column_vector(doc, "b");
    if (doc.has("c")) m.c = column_vector(doc, "c");
    if (doc.has("f")) m.f = column_vector(doc, "f");
    m.nk = doc.integer("nk");
    m.sample_period_s = doc.number("sample_period_s");
    m.validate();
    what = m.structure();
    if (std::abs(m.sample_period_s - data.sample_period_s()) > 1e-9 * m.sample_period_s) {
      throw UsageError(a.model + ": model sample period " + std::to_string(m.sample_period_s) +
                       " s differs from the log's " + std::to_string(data.sample_period_s()) +
                       " s");
    }
    v = ident::validate(m, u, y, vo);
  } else if (doc.has("A")) {
    const model::LinearModel m = datasets::read_linear_model(doc);
    what = "state space (" + std::to_string(m.states()) + " states)";
    v = ident::validate(m, u, y, vo);
  } else {
    throw UsageError(a.model +
                     ": neither polynomial keys (a, b, nk) nor a state-space model (A B C D)");
  }
  std::cout << "model        " << a.model << ": " << what << "\n";
  std::cout << "data         " << a.log << " (" << data.samples() << " samples, " << input << " -> "
            << output << ")\n";
  std::cout << v.report();
}

const bool registered = register_command("validate", [](CLI::App& app) {
  auto args = std::make_shared<ValidateArgs>();
  CLI::App* cmd =
      app.add_subcommand("validate", "Fit and residual tests of a saved model on a log");
  cmd->add_option("model", args->model,
                  "Model YAML written by flexid identify (or a state-space model)")
      ->required();
  cmd->add_option("log", args->log, "flexid log or plain numeric file")->required();
  cmd->add_option("--input", args->input, "Input column (default: the model's)");
  cmd->add_option("--output", args->output, "Output column (default: the model's)");
  cmd->add_option("--ts", args->ts, "Sample period [s] (plain files)");
  cmd->add_option("--columns", args->columns, "Plain numeric file: column roles");
  cmd->add_option("--range", args->range, "Only the samples in T0:T1 [s]");
  cmd->add_option("--horizon", args->horizon, "Prediction horizon k for the prediction fit")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  add_initial_condition_option(cmd, args->initial_condition);
  cmd->callback([args] { run_with_usage_errors([&] { run(*args); }); });
});

}  // namespace
}  // namespace flexid::cli
