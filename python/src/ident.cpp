// Identification (ident/pem.hpp, grey_box*.hpp) and validation (ident/validation.hpp), as
// `flexid identify`, `flexid greybox` and `flexid validate` run them (cli/cmd_identify.cpp,
// cmd_greybox.cpp, cmd_validate.cpp), with the same options, defaults and units.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "bindings.hpp"
#include "flexid/datasets/log_import.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/ident/continuous.hpp"
#include "flexid/ident/grey_box.hpp"
#include "flexid/ident/grey_box_oe.hpp"
#include "flexid/ident/grey_box_run.hpp"
#include "flexid/ident/grey_box_zoh.hpp"
#include "flexid/ident/identify.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/ident/pem.hpp"
#include "flexid/ident/subspace.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/reconstruction.hpp"

namespace flexid::python {
namespace {

using Range = std::optional<std::pair<double, double>>;

/// A fit and the model file `flexid identify/greybox --out` writes for it.
struct FitResult {
  datasets::ModelFile model;
  ident::FitReport report;
};

ident::InitialCondition initial_condition_of(const std::string& text) {
  if (text == "estimate") return ident::InitialCondition::kEstimate;
  if (text == "zero") return ident::InitialCondition::kZero;
  throw std::invalid_argument("initial_condition must be estimate or zero, got '" + text + "'");
}

struct IdentifyArgs {
  std::string method;
  std::vector<int> orders;
  int max_iterations = ident::kDefaultMaxIterations;
  double forgetting = 1.0;
  std::string continuous = "tustin";
  double prewarp = 0.0;
  std::string initial_condition = "estimate";
};

// The fit and its model file: cli/cmd_identify.cpp's run() and polynomial_model_file(), on the
// estimation (and optionally validation) data.
FitResult identify(const IdentifyArgs& a, const Eigen::VectorXd& u, const Eigen::VectorXd& y,
                   double ts, const Eigen::VectorXd* u_val, const Eigen::VectorXd* y_val) {
  // The command's own fit and model file (ident/identify.hpp): the same numbers as the CLI.
  ident::IdentifyOptions o;
  o.method = a.method;
  o.orders = a.orders;
  o.max_iterations = a.max_iterations;
  o.forgetting_factor = a.forgetting;
  o.continuous = a.continuous;
  o.prewarp_rad_s = a.prewarp;
  o.validation_initial_condition = initial_condition_of(a.initial_condition);
  const ident::Identification id = ident::identify_polynomial(u, y, ts, o, u_val, y_val);
  return {ident::polynomial_model_file(id, o), id.fit.report};
}

FitResult identify_log(const IdentifyArgs& a, const std::string& log, const std::string& input,
                       const std::string& output, const Range& estimate,
                       const Range& validate_range, const std::string& validate_log,
                       const datasets::LogImportOptions& format) {
  const datasets::Dataset data = load_dataset(log, format);
  column_of(data, input, log);
  column_of(data, output, log);
  datasets::Dataset est = estimate ? data.slice_time(estimate->first, estimate->second) : data;
  std::optional<datasets::Dataset> val;
  if (validate_range) {
    val = data.slice_time(validate_range->first, validate_range->second);
  } else if (!validate_log.empty()) {
    val = load_dataset(validate_log, format);
    column_of(*val, input, validate_log);
    column_of(*val, output, validate_log);
  }
  const Eigen::VectorXd u = est.column(input), y = est.column(output);
  Eigen::VectorXd uv, yv;
  if (val) {
    uv = val->column(input);
    yv = val->column(output);
  }
  FitResult r = identify(a, u, y, est.sample_period_s(), val ? &uv : nullptr, val ? &yv : nullptr);
  datasets::ModelFile& f = r.model;
  f.logs = {log};
  f.estimation_range_s = estimate;
  f.validation_range_s = validate_range;
  f.validation_log = validate_log;
  f.inputs = {input};
  f.outputs = {output};
  ident::attach_joint_loop(f, input, data, log);
  return r;
}

/// An n4sid fit, its model file and its report (the shape of FitResult, with the fit itself).
struct N4sidResult {
  datasets::ModelFile model;
  ident::FitReport report;
  ident::N4sidFit fit;
};

struct N4sidArgs {
  int order = 0, max_order = 10, horizon = 0;
  bool estimate_d = false, enforce_stability = false;
};

N4sidResult identify_n4sid(const N4sidArgs& a, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y,
                           double ts, const Eigen::MatrixXd* u_val, const Eigen::MatrixXd* y_val,
                           const std::vector<std::string>& inputs,
                           const std::vector<std::string>& outputs) {
  ident::N4sidOptions o;
  o.order = a.order;
  o.max_order = a.max_order;
  o.horizon = a.horizon;
  o.estimate_d = a.estimate_d;
  o.enforce_stability = a.enforce_stability;
  // The command's own run (ident/subspace.hpp): the same model as the CLI.
  ident::N4sidIdentification id = ident::identify_n4sid(u, y, ts, o, inputs, outputs, u_val, y_val);
  N4sidResult r;
  r.report = ident::n4sid_report(id.fit);
  r.model = std::move(id.file);
  r.fit = std::move(id.fit);
  return r;
}

Eigen::MatrixXd columns_of(const datasets::Dataset& data, const std::vector<std::string>& names,
                           const std::string& where) {
  Eigen::MatrixXd m(data.samples(), static_cast<Eigen::Index>(names.size()));
  for (std::size_t i = 0; i < names.size(); ++i) {
    m.col(static_cast<Eigen::Index>(i)) = column_of(data, names[i], where);
  }
  return m;
}

// `flexid identify n4sid` without its printing: the same slicing, default outputs and file.
N4sidResult identify_n4sid_log(const N4sidArgs& a, const std::string& log, const std::string& input,
                               std::vector<std::string> outputs, const Range& estimate,
                               const Range& validate_range, const std::string& validate_log,
                               const datasets::LogImportOptions& format) {
  const datasets::Dataset data = load_dataset(log, format);
  if (outputs.empty()) {
    outputs = {datasets::default_output_column(data)};
  }
  datasets::Dataset est = estimate ? data.slice_time(estimate->first, estimate->second) : data;
  std::optional<datasets::Dataset> val;
  if (validate_range) {
    val = data.slice_time(validate_range->first, validate_range->second);
  } else if (!validate_log.empty()) {
    val = load_dataset(validate_log, format);
  }
  const Eigen::MatrixXd u = columns_of(est, {input}, log), y = columns_of(est, outputs, log);
  Eigen::MatrixXd uv, yv;
  if (val) {
    const std::string& where = validate_log.empty() ? log : validate_log;
    if (std::abs(val->sample_period_s() - est.sample_period_s()) > 1e-9 * est.sample_period_s()) {
      throw std::invalid_argument(
          where + ": sample period " + std::to_string(val->sample_period_s()) +
          " s differs from the estimation data's " + std::to_string(est.sample_period_s()) + " s");
    }
    uv = columns_of(*val, {input}, where);
    yv = columns_of(*val, outputs, where);
  }
  N4sidResult r = identify_n4sid(a, u, y, est.sample_period_s(), val ? &uv : nullptr,
                                 val ? &yv : nullptr, {input}, outputs);
  datasets::ModelFile& f = r.model;
  f.logs = {log};
  f.estimation_range_s = estimate;
  f.validation_range_s = validate_range;
  f.validation_log = validate_log;
  ident::attach_joint_loop(f, input, data, log);
  return r;
}

struct GreyBoxArgs {
  std::string method = "sg-oe";
  std::string oe_structure = "beam";
  int half_window = 15;
  int iv_iterations = 3;
  bool coulomb = false;
  std::string preset, params_file;
};

// `flexid greybox` without its printing.
FitResult greybox(const std::string& log_path, const GreyBoxArgs& a,
                  const datasets::LogImportOptions& format) {
  datasets::LogImportOptions import = format;
  import.required_columns = {std::string(datasets::columns::kJointAngle),
                             std::string(datasets::columns::kTorque)};
  const datasets::LoadedLog log = datasets::load_any_log(log_path, import);
  const model::PhysicalParams p =
      datasets::rig_params_for_log(log.metadata, a.params_file, a.preset, log_path);
  // The command's own grey-box run (ident/grey_box_run.hpp): the same model as the CLI.
  ident::GreyBoxRunOptions o;
  o.method = a.method;
  o.oe_structure = a.oe_structure;
  o.half_window = a.half_window;
  o.iv_iterations = a.iv_iterations;
  o.coulomb_friction = a.coulomb;
  ident::GreyBoxRun run = ident::run_grey_box(log.data, log.metadata.sensors, p, o, log_path);
  run.file.logs = {log_path};
  return {std::move(run.file), run.report};
}

// cli/cmd_validate.cpp's run() without its printing.
ident::Validation validate(const datasets::ModelFile& file, const std::string& log,
                           const std::string& input_in, const std::string& output_in,
                           const Range& range, int horizon, const std::string& initial_condition,
                           const std::string& where, const datasets::LogImportOptions& format) {
  datasets::Dataset data = load_dataset(log, format);
  if (range) data = data.slice_time(range->first, range->second);
  const ident::SimulationModel m = ident::simulation_model(
      file, data.sample_period_s(), ident::model_output_for_column(file, output_in), where);
  const std::string input = input_in.empty() ? m.input : input_in;
  const std::string output = output_in.empty() ? m.output : output_in;
  const Eigen::VectorXd u = column_of(data, input, log), y = column_of(data, output, log);
  ident::ValidationOptions vo;
  vo.initial_condition = initial_condition_of(initial_condition);
  vo.horizon = horizon;
  return m.polynomial ? ident::validate(m.poly, u, y, vo) : ident::validate(m.ss, u, y, vo);
}

// The same on arrays (u, y at sample period ts) instead of a log.
ident::Validation validate_arrays(const datasets::ModelFile& file, const Eigen::VectorXd& u,
                                  const Eigen::VectorXd& y, double ts, const std::string& output,
                                  int horizon, const std::string& initial_condition,
                                  const std::string& where) {
  if (!(ts > 0.0)) throw std::invalid_argument("ts must be > 0 s, got " + std::to_string(ts));
  const ident::SimulationModel m =
      ident::simulation_model(file, ts, ident::model_output_for_column(file, output), where);
  ident::ValidationOptions vo;
  vo.initial_condition = initial_condition_of(initial_condition);
  vo.horizon = horizon;
  return m.polynomial ? ident::validate(m.poly, u, y, vo) : ident::validate(m.ss, u, y, vo);
}

}  // namespace

void bind_ident(py::module_& m) {
  py::class_<ident::Fit>(m, "Fit")
      .def_readonly("percent", &ident::Fit::percent)
      .def_readonly("horizon", &ident::Fit::horizon)
      .def_property_readonly(
          "initial_condition",
          [](const ident::Fit& f) { return ident::to_string(f.initial_condition); })
      .def_property_readonly("label", &ident::Fit::label);
  py::class_<ident::ResidualTest>(m, "ResidualTest")
      .def_readonly("samples", &ident::ResidualTest::samples)
      .def_readonly("max_lag", &ident::ResidualTest::max_lag)
      .def_readonly("confidence", &ident::ResidualTest::confidence)
      .def_readonly("autocorrelation", &ident::ResidualTest::autocorrelation)
      .def_readonly("cross_correlation", &ident::ResidualTest::cross_correlation)
      .def_readonly("bound", &ident::ResidualTest::bound)
      .def_readonly("autocorrelation_violations", &ident::ResidualTest::autocorrelation_violations)
      .def_readonly("cross_correlation_violations",
                    &ident::ResidualTest::cross_correlation_violations)
      .def_readonly("ljung_box_statistic", &ident::ResidualTest::ljung_box_statistic)
      .def_readonly("ljung_box_threshold", &ident::ResidualTest::ljung_box_threshold)
      .def_readonly("cross_statistic", &ident::ResidualTest::cross_statistic)
      .def_readonly("cross_threshold", &ident::ResidualTest::cross_threshold)
      .def_readonly("white", &ident::ResidualTest::white)
      .def_readonly("independent", &ident::ResidualTest::independent)
      .def("brief", &ident::ResidualTest::brief);
  py::class_<ident::FitReport>(m, "FitReport")
      .def_readonly("method", &ident::FitReport::method)
      .def_readonly("structure", &ident::FitReport::structure)
      .def_property_readonly(
          "termination", [](const ident::FitReport& r) { return ident::to_string(r.termination); })
      .def_readonly("message", &ident::FitReport::message)
      .def_readonly("iterations", &ident::FitReport::iterations)
      .def_readonly("initial_cost", &ident::FitReport::initial_cost)
      .def_readonly("final_cost", &ident::FitReport::final_cost)
      .def_readonly("samples", &ident::FitReport::samples)
      .def_readonly("parameters", &ident::FitReport::parameters)
      .def_readonly("prediction_fit", &ident::FitReport::prediction_fit)
      .def_readonly("simulation_fit", &ident::FitReport::simulation_fit)
      .def_readonly("loss", &ident::FitReport::loss)
      .def_readonly("aic", &ident::FitReport::aic)
      .def_readonly("bic", &ident::FitReport::bic)
      .def_readonly("fpe", &ident::FitReport::fpe)
      .def_readonly("residuals", &ident::FitReport::residuals)
      .def_readonly("validation_simulation_fit", &ident::FitReport::validation_simulation_fit)
      .def_readonly("validation_prediction_fit", &ident::FitReport::validation_prediction_fit)
      .def_readonly("validation_residuals", &ident::FitReport::validation_residuals)
      .def_readonly("warnings", &ident::FitReport::warnings)
      .def_property_readonly("converged", &ident::FitReport::converged)
      .def("brief", &ident::FitReport::brief)
      .def("full_report", &ident::FitReport::full_report);
  py::class_<FitResult>(m, "_FitResult")
      .def_readonly("model", &FitResult::model)
      .def_readonly("report", &FitResult::report);
  py::class_<ident::Validation>(m, "_Validation")
      .def_readonly("simulation", &ident::Validation::simulation)
      .def_readonly("prediction", &ident::Validation::prediction)
      .def_readonly("residuals", &ident::Validation::residuals)
      .def_readonly("simulated", &ident::Validation::simulated)
      .def_readonly("predicted", &ident::Validation::predicted)
      .def_property_readonly(
          "initial_condition",
          [](const ident::Validation& v) { return ident::to_string(v.initial_condition); })
      .def_readonly("x0", &ident::Validation::x0)
      .def_readonly("warnings", &ident::Validation::warnings)
      .def("report", &ident::Validation::report);

  m.def(
      "_identify_log",
      [](const std::string& method, const std::string& log, std::vector<int> orders,
         const std::string& input, const std::string& output, const Range& estimate,
         const Range& validate_range, const std::string& validate_log, int max_iterations,
         double forgetting, const std::string& continuous, double prewarp,
         const std::string& initial_condition, const datasets::LogImportOptions& format) {
        IdentifyArgs a{method,     std::move(orders), max_iterations,   forgetting,
                       continuous, prewarp,           initial_condition};
        return identify_log(a, log, input, output, estimate, validate_range, validate_log, format);
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("method"), py::arg("log"),
      py::arg("orders"), py::arg("input"), py::arg("output"), py::arg("estimate"),
      py::arg("validate_range"), py::arg("validate_log"), py::arg("max_iterations"),
      py::arg("forgetting"), py::arg("continuous"), py::arg("prewarp"),
      py::arg("initial_condition"), py::arg("format"));
  m.def(
      "_identify_arrays",
      [](const std::string& method, const Eigen::VectorXd& u, const Eigen::VectorXd& y, double ts,
         std::vector<int> orders, const std::optional<Eigen::VectorXd>& u_val,
         const std::optional<Eigen::VectorXd>& y_val, int max_iterations, double forgetting,
         const std::string& continuous, double prewarp, const std::string& initial_condition,
         const std::string& input, const std::string& output) {
        if (u_val.has_value() != y_val.has_value()) {
          throw std::invalid_argument("validation data need both u and y");
        }
        IdentifyArgs a{method,     std::move(orders), max_iterations,   forgetting,
                       continuous, prewarp,           initial_condition};
        FitResult r = identify(a, u, y, ts, u_val ? &*u_val : nullptr, y_val ? &*y_val : nullptr);
        r.model.inputs = {input};
        r.model.outputs = {output};
        return r;
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("method"), py::arg("u"), py::arg("y"),
      py::arg("ts"), py::arg("orders"), py::arg("u_val"), py::arg("y_val"),
      py::arg("max_iterations"), py::arg("forgetting"), py::arg("continuous"), py::arg("prewarp"),
      py::arg("initial_condition"), py::arg("input"), py::arg("output"));
  py::class_<ident::N4sidFit>(m, "N4sidFit")
      .def_readonly("A", &ident::N4sidFit::A)
      .def_readonly("B", &ident::N4sidFit::B)
      .def_readonly("C", &ident::N4sidFit::C)
      .def_readonly("D", &ident::N4sidFit::D)
      .def_readonly("x0", &ident::N4sidFit::x0)
      .def_readonly("ts", &ident::N4sidFit::ts)
      .def_readonly("order", &ident::N4sidFit::order)
      .def_readonly("horizon", &ident::N4sidFit::horizon)
      .def_readonly("singular_values", &ident::N4sidFit::singular_values)
      .def_readonly("order_gap_decades", &ident::N4sidFit::order_gap_decades)
      .def_readonly("fit_percent", &ident::N4sidFit::fit_percent)
      .def_readonly("validation_fit_percent", &ident::N4sidFit::validation_fit_percent)
      .def_readonly("poles", &ident::N4sidFit::poles)
      .def_readonly("stable", &ident::N4sidFit::stable)
      .def_readonly("samples", &ident::N4sidFit::samples)
      .def_readonly("warnings", &ident::N4sidFit::warnings);
  py::class_<N4sidResult>(m, "_N4sidResult")
      .def_readonly("model", &N4sidResult::model)
      .def_readonly("report", &N4sidResult::report)
      .def_readonly("fit", &N4sidResult::fit);
  m.def(
      "_identify_n4sid_log",
      [](const std::string& log, const std::string& input, std::vector<std::string> outputs,
         const Range& estimate, const Range& validate_range, const std::string& validate_log,
         int order, int max_order, int horizon, bool estimate_d, bool enforce_stability,
         const datasets::LogImportOptions& format) {
        const N4sidArgs a{order, max_order, horizon, estimate_d, enforce_stability};
        return identify_n4sid_log(a, log, input, std::move(outputs), estimate, validate_range,
                                  validate_log, format);
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("log"), py::arg("input"),
      py::arg("outputs"), py::arg("estimate"), py::arg("validate_range"), py::arg("validate_log"),
      py::arg("order"), py::arg("max_order"), py::arg("horizon"), py::arg("estimate_d"),
      py::arg("enforce_stability"), py::arg("format"));
  m.def(
      "_identify_n4sid_arrays",
      [](const Eigen::MatrixXd& u, const Eigen::MatrixXd& y, double ts,
         const std::optional<Eigen::MatrixXd>& u_val, const std::optional<Eigen::MatrixXd>& y_val,
         int order, int max_order, int horizon, bool estimate_d, bool enforce_stability,
         const std::vector<std::string>& inputs, const std::vector<std::string>& outputs) {
        if (u_val.has_value() != y_val.has_value()) {
          throw std::invalid_argument("validation data need both u and Y");
        }
        const N4sidArgs a{order, max_order, horizon, estimate_d, enforce_stability};
        return identify_n4sid(a, u, y, ts, u_val ? &*u_val : nullptr, y_val ? &*y_val : nullptr,
                              inputs, outputs);
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("u"), py::arg("y"), py::arg("ts"),
      py::arg("u_val"), py::arg("y_val"), py::arg("order"), py::arg("max_order"),
      py::arg("horizon"), py::arg("estimate_d"), py::arg("enforce_stability"), py::arg("inputs"),
      py::arg("outputs"));
  m.def(
      "_greybox",
      [](const std::string& log, const std::string& method, const std::string& oe_structure,
         int half_window, int iv_iterations, bool coulomb, const std::string& preset,
         const std::string& params, const datasets::LogImportOptions& format) {
        GreyBoxArgs a{method, oe_structure, half_window, iv_iterations, coulomb, preset, params};
        return greybox(log, a, format);
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("log"), py::arg("method"),
      py::arg("oe_structure"), py::arg("half_window"), py::arg("iv_iterations"), py::arg("coulomb"),
      py::arg("preset"), py::arg("params"), py::arg("format"));
  m.def("_validate", &validate, py::call_guard<py::gil_scoped_release>(), py::arg("model"),
        py::arg("log"), py::arg("input"), py::arg("output"), py::arg("range"), py::arg("horizon"),
        py::arg("initial_condition"), py::arg("where"), py::arg("format"));
  m.def("_validate_arrays", &validate_arrays, py::call_guard<py::gil_scoped_release>(),
        py::arg("model"), py::arg("u"), py::arg("y"), py::arg("ts"), py::arg("output"),
        py::arg("horizon"), py::arg("initial_condition"), py::arg("where"));
}

}  // namespace flexid::python
