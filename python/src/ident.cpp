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
#include "flexid/ident/grey_box_zoh.hpp"
#include "flexid/ident/model_conversion.hpp"
#include "flexid/ident/pem.hpp"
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

Eigen::MatrixXd complex_rows(const Eigen::VectorXcd& z) {
  Eigen::MatrixXd m(z.size(), 2);
  for (Eigen::Index i = 0; i < z.size(); ++i) m.row(i) << z(i).real(), z(i).imag();
  return m;
}

std::vector<int> orders_of(const std::string& method, std::vector<int> o) {
  if (o.empty()) {
    return method == "armax" ? std::vector<int>{6, 6, 4, 1} : std::vector<int>{6, 6, 1};
  }
  const std::size_t need = method == "armax" ? 4 : 3;
  if (o.size() == 4 && (method == "arx" || method == "rls")) o = {o[0], o[1], o[3]};
  if (o.size() != need) {
    throw std::invalid_argument("orders for " + method + " takes " +
                                (method == "armax" ? std::string("na,nb,nc,nk")
                                 : method == "oe"  ? std::string("nb,nf,nk")
                                                   : std::string("na,nb,nk")) +
                                ", got " + std::to_string(o.size()) + " numbers");
  }
  return o;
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
  const std::vector<int> o = orders_of(a.method, a.orders);
  ident::PolynomialFit fit;
  if (a.method == "armax") {
    ident::ArmaxOptions opt;
    opt.na = o[0];
    opt.nb = o[1];
    opt.nc = o[2];
    opt.nk = o[3];
    opt.max_iterations = a.max_iterations;
    fit = ident::fit_armax(u, y, ts, opt);
  } else if (a.method == "oe") {
    ident::OeOptions opt;
    opt.nb = o[0];
    opt.nf = o[1];
    opt.nk = o[2];
    opt.max_iterations = a.max_iterations;
    fit = ident::fit_oe(u, y, ts, opt);
  } else if (a.method == "arx" || a.method == "rls") {
    ident::ArxOptions opt;
    opt.na = o[0];
    opt.nb = o[1];
    opt.nk = o[2];
    if (a.method == "rls") {
      ident::RlsOptions r;
      r.forgetting_factor = a.forgetting;
      r.initial_covariance = 1e8;
      fit = ident::fit_arx_rls(u, y, ts, opt, r);
    } else {
      fit = ident::fit_arx(u, y, ts, opt);
    }
  } else {
    throw std::invalid_argument("method must be rls, arx, armax or oe, got '" + a.method + "'");
  }
  if (u_val) {
    ident::ValidationOptions vo;
    vo.initial_condition = initial_condition_of(a.initial_condition);
    ident::attach_validation(fit, *u_val, *y_val, vo);
  }
  ident::ContinuousOptions copt;
  if (a.continuous == "zoh") {
    copt.method = model::DiscretizationMethod::kZoh;
  } else if (a.continuous != "tustin") {
    throw std::invalid_argument("continuous must be tustin or zoh, got '" + a.continuous + "'");
  }
  copt.prewarp_rad_s = a.prewarp;
  std::optional<ident::ContinuousModel> cont;
  try {
    cont = ident::to_continuous(fit.model, copt);
  } catch (const std::exception& e) {
    fit.report.warnings.push_back(std::string("no continuous model: ") + e.what());
  }

  const ident::PolynomialModel& m = fit.model;
  const ident::FitReport& r = fit.report;
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kPolynomial;
  f.method = r.method;
  f.structure = r.structure;
  f.sample_period_s = m.sample_period_s;
  f.polynomial = m;
  f.continuous_method = a.continuous;
  f.prewarp_rad_s = a.prewarp;
  const ident::Fit& best =
      r.validation_simulation_fit ? *r.validation_simulation_fit : r.simulation_fit;
  f.fit_percent = best.percent;
  f.fit_kind = best.label();
  f.fit_data = r.validation_simulation_fit ? "validation" : "estimation";
  for (const auto& w : r.warnings) f.warnings.push_back(w);
  f.estimate.names = m.parameter_names();
  f.estimate.values = m.parameters();
  f.estimate.standard_deviations = fit.standard_deviations;
  int undetermined = 0;
  for (auto& sd : f.estimate.standard_deviations) {
    if (!std::isfinite(sd)) {
      sd = INFINITY;
      ++undetermined;
    }
  }
  if (f.estimate.standard_deviations.size() != f.estimate.values.size()) {
    f.estimate.standard_deviations.resize(0);
  }
  if (undetermined > 0) {
    f.warnings.push_back("the parameter covariance is singular: " + std::to_string(undetermined) +
                         " of " + std::to_string(f.estimate.values.size()) +
                         " standard deviations are not determined by these data (written as .inf)");
  }
  f.estimate.noise_variance = fit.noise_variance;
  auto& d = f.details;
  if (r.validation_simulation_fit) {
    d.emplace_back("validation_initial_condition",
                   ident::to_string(r.validation_simulation_fit->initial_condition));
  }
  if (r.validation_prediction_fit) {
    d.emplace_back("validation_prediction_fit_percent", r.validation_prediction_fit->percent);
    d.emplace_back("validation_prediction_fit_kind", r.validation_prediction_fit->label());
  }
  if (r.prediction_fit) d.emplace_back("prediction_fit_percent", r.prediction_fit->percent);
  d.emplace_back("estimation_fit_percent", r.simulation_fit.percent);
  d.emplace_back("termination", ident::to_string(r.termination));
  d.emplace_back("iterations", static_cast<double>(r.iterations));
  d.emplace_back("loss", r.loss);
  d.emplace_back("aic", r.aic);
  d.emplace_back("bic", r.bic);
  d.emplace_back("fpe", r.fpe);
  if (r.residuals)
    d.emplace_back("residuals_white", std::string(r.residuals->white ? "yes" : "no"));
  if (cont) {
    d.emplace_back("continuous_method", cont->method);
    d.emplace_back("continuous_num", Eigen::MatrixXd(cont->tf.num.transpose()));
    d.emplace_back("continuous_den", Eigen::MatrixXd(cont->tf.den.transpose()));
    d.emplace_back("continuous_poles", complex_rows(cont->poles));
    d.emplace_back("continuous_zeros", complex_rows(cont->zeros));
    Eigen::MatrixXd flags(cont->zeros.size(), 2);
    for (Eigen::Index i = 0; i < cont->zeros.size(); ++i) {
      flags(i, 0) = cont->non_minimum_phase[static_cast<std::size_t>(i)] ? 1.0 : 0.0;
      flags(i, 1) = cont->discretization_artifact[static_cast<std::size_t>(i)] ? 1.0 : 0.0;
    }
    d.emplace_back("continuous_zero_flags_nmp_artifact", flags);
  }
  return {std::move(f), fit.report};
}

FitResult identify_log(const IdentifyArgs& a, const std::string& log, const std::string& input,
                       const std::string& output, const Range& estimate,
                       const Range& validate_range, const std::string& validate_log) {
  const datasets::Dataset data = load_dataset(log);
  column_of(data, input, log);
  column_of(data, output, log);
  datasets::Dataset est = estimate ? data.slice_time(estimate->first, estimate->second) : data;
  std::optional<datasets::Dataset> val;
  if (validate_range) {
    val = data.slice_time(validate_range->first, validate_range->second);
  } else if (!validate_log.empty()) {
    val = load_dataset(validate_log);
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
  if (input == datasets::columns::kJointReference) {
    std::optional<model::JointPdGains> loop;
    try {
      loop = datasets::recorded_joint_loop(data.metadata);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(log + ": " + e.what());
    }
    if (loop) {
      f.joint_loop = *loop;
    } else {
      f.warnings.insert(f.warnings.begin(),
                        "the log records no joint-PD gains: `flexid design inversion "
                        "--joint-input` will need --joint-kp and --joint-kv");
    }
  }
  return r;
}

Eigen::MatrixXd roots_matrix(const Eigen::VectorXcd& r) { return complex_rows(r); }

struct GreyBoxArgs {
  std::string method = "sg-oe";
  std::string oe_structure = "beam";
  int half_window = 15;
  int iv_iterations = 3;
  bool coulomb = false;
  std::string preset, params_file;
};

// cli/cmd_greybox.cpp's run() up to the model file, without its printing.
FitResult greybox(const std::string& log_path, const GreyBoxArgs& a) {
  datasets::LogImportOptions import;
  import.required_columns = {std::string(datasets::columns::kJointAngle),
                             std::string(datasets::columns::kTorque)};
  const datasets::LoadedLog log = datasets::load_any_log(log_path, import);
  model::PhysicalParams p;
  if (!a.params_file.empty()) {
    p = datasets::load_params(a.params_file);
  } else if (!a.preset.empty()) {
    p = model::preset(a.preset);
  } else if (log.metadata.has_params) {
    p = log.metadata.params;
  } else {
    throw std::invalid_argument(log_path +
                                ": the sidecar holds no rig parameters; pass params or preset");
  }
  const model::FlexibleLinkModel link(p, 1);
  const datasets::SensorInfo& s = log.metadata.sensors;
  std::vector<model::GaugeCalibration> gauges;
  std::vector<std::string> gauge_columns;
  const std::vector<double>& positions =
      s.gauge_positions_m.empty() ? p.gauge_positions_m : s.gauge_positions_m;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const std::string col = "gauge" + std::to_string(i + 1) + "_per_m";
    if (!log.data.has(col)) continue;
    model::GaugeCalibration g;
    g.position_m = positions[i];
    if (i < s.gauge_gain.size()) g.gain_per_inv_m = s.gauge_gain[i];
    if (i < s.gauge_offset_per_m.size()) g.offset = s.gauge_offset_per_m[i];
    if (i < s.gauge_noise_std_per_m.size() && s.gauge_noise_std_per_m[i] > 0) {
      g.noise_std = s.gauge_noise_std_per_m[i];
    }
    gauges.push_back(g);
    gauge_columns.push_back(col);
  }
  if (gauges.size() < 2) {
    throw std::invalid_argument(log_path +
                                ": the grey-box fit needs at least 2 gauge columns (gaugeN_per_m) "
                                "with positions in the sidecar or the parameters, found " +
                                std::to_string(gauges.size()));
  }
  const double ts = log.data.sample_period_s();
  Eigen::MatrixXd readings(log.data.samples(), gauges.size());
  for (std::size_t i = 0; i < gauges.size(); ++i)
    readings.col(i) = log.data.column(gauge_columns[i]);
  const model::CoordinateReconstructor rec(link, gauges);

  using model::OutputChannel;
  std::vector<OutputChannel> outs = {OutputChannel::kTip, OutputChannel::kHub};
  for (std::size_t i = 0; i < gauges.size() && i < 3; ++i) {
    outs.push_back(static_cast<OutputChannel>(static_cast<int>(OutputChannel::kGauge1) + i));
  }
  Eigen::MatrixXd rows(outs.size(), 3);
  for (std::size_t i = 0; i < outs.size(); ++i) rows.row(i) = link.output_row(outs[i]);
  model::LinearModel continuous;
  ident::GreyBoxModel gb;
  ident::FitReport report;
  Eigen::MatrixXd parameters, parameter_std;
  if (a.method == "zoh") {
    const Eigen::VectorXd angle = log.data.column("joint_angle_rad");
    Eigen::MatrixXd q(log.data.samples(), 3);
    for (Eigen::Index k = 0; k < q.rows(); ++k) {
      q.row(k) = rec.reconstruct(angle(k), readings.row(k).transpose()).transpose();
    }
    ident::ZohGreyBoxOptions zo;
    zo.iv_iterations = a.iv_iterations;
    zo.coulomb_friction = a.coulomb;
    const ident::ZohGreyBoxFit fit =
        ident::fit_grey_box_zoh(q, log.data.column("torque_Nm"), ts, rows, zo);
    continuous = fit.continuous;
    gb = fit.model;
    report = fit.report;
    parameters = fit.model.parameters();
    parameter_std = fit.arx_standard_deviations;
  } else if (a.method == "sg" || a.method == "sg-oe") {
    model::SavitzkyGolayOptions sg;
    sg.half_window = a.half_window;
    const model::ReconstructedTrajectory traj =
        model::reconstruct_trajectory(rec, log.data.column("joint_angle_rad"), readings, ts, sg);
    const Eigen::VectorXd tau =
        model::savitzky_golay(log.data.column("torque_Nm"), ts, sg).value.col(0);
    const ident::GreyBoxFit fit = ident::fit_grey_box(traj.q, traj.qdot, traj.qddot, tau, ts, rows);
    continuous = fit.continuous;
    gb = fit.model;
    report = fit.report;
    parameters = fit.parameters;
    parameter_std = fit.standard_deviations;
    if (a.method == "sg-oe") {
      const double count_rad =
          s.encoder_counts_per_rev > 0 ? 2.0 * M_PI / s.encoder_counts_per_rev : 0.0;
      Eigen::MatrixXd y(log.data.samples(), 1 + gauges.size());
      Eigen::MatrixXd r(1 + gauges.size(), 3);
      std::vector<double> noise;
      y.col(0) = log.data.column("joint_angle_rad").array() + 0.5 * count_rad;
      r.row(0) = link.hub_angle_row();
      noise.push_back(count_rad > 0.0 ? count_rad / std::sqrt(12.0) : 1e-6);
      for (std::size_t i = 0; i < gauges.size(); ++i) {
        y.col(1 + i) = readings.col(i).array() - gauges[i].offset;
        r.row(1 + i) = gauges[i].gain_per_inv_m * link.curvature_row(gauges[i].position_m);
        noise.push_back(gauges[i].noise_std > 0.0 ? gauges[i].noise_std : 1e-3);
      }
      ident::GreyBoxOeOptions oo;
      oo.noise_std = noise;
      if (a.oe_structure == "beam") {
        oo.structure = ident::GreyBoxOeStructure::kUniformBeam;
        oo.nominal_mass = link.mass();
        oo.nominal_stiffness = link.stiffness();
      } else if (a.oe_structure != "free") {
        throw std::invalid_argument("oe_structure must be beam or free, got '" + a.oe_structure +
                                    "'");
      }
      const ident::GreyBoxOeFit oe =
          ident::fit_grey_box_oe(fit.model, y, r, log.data.column("torque_Nm"), ts, rows, oo);
      continuous = oe.continuous;
      gb = oe.model;
      report = oe.report;
      parameters = oe.parameters;
      parameter_std = oe.standard_deviations;
    }
  } else {
    throw std::invalid_argument("method must be sg-oe, sg or zoh, got '" + a.method + "'");
  }
  model::LinearModel m = continuous;
  m.output_names.clear();
  for (auto o : outs) m.output_names.push_back(model::to_string(o));
  m.input_names = {"torque_Nm"};
  const char* method_label = a.method == "zoh"     ? "ZOH-exact ARX"
                             : a.method == "sg-oe" ? "RLS + output-error refinement"
                                                   : "RLS";
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kStateSpace;
  f.method = a.method == "zoh"     ? "greybox-zoh"
             : a.method == "sg-oe" ? "greybox-rls-oe"
                                   : "greybox-rls";
  f.structure = std::string("grey-box M, C, K (") + method_label + "), " +
                std::to_string(m.states()) + " states";
  f.logs = {log_path};
  f.inputs = {std::string(datasets::columns::kTorque)};
  for (const auto& o : m.output_names) f.outputs.push_back(datasets::column_of_channel(o));
  f.state_space = m;
  f.fit_percent = report.simulation_fit.percent;
  f.fit_kind = report.simulation_fit.label();
  f.fit_data = "estimation";
  f.warnings = report.warnings;
  const bool continuous_layout = parameters.rows() == 7;
  for (Eigen::Index i = 0; i < parameters.cols(); ++i) {
    const std::string eq = std::to_string(i + 1);
    for (Eigen::Index r = 0; r < parameters.rows(); ++r) {
      std::string name;
      if (!continuous_layout) {
        name = "theta(" + std::to_string(r + 1) + "," + eq + ")";
      } else if (r < 2) {
        name = "H(" + eq + "," + std::to_string(r + 2) + ")";
      } else if (r < 5) {
        name = "J(" + eq + "," + std::to_string(r - 1) + ")";
      } else {
        name = (r == 5 ? "g(" : "h(") + eq + ")";
      }
      f.estimate.names.push_back(name);
    }
  }
  f.estimate.values = Eigen::Map<const Eigen::VectorXd>(parameters.data(), parameters.size());
  if (parameter_std.size() == parameters.size()) {
    f.estimate.standard_deviations =
        Eigen::Map<const Eigen::VectorXd>(parameter_std.data(), parameter_std.size());
    for (auto& sd : f.estimate.standard_deviations) {
      if (!std::isfinite(sd)) sd = INFINITY;
    }
  }
  f.details = {{"poles", roots_matrix(m.poles())},
               {"tip_zeros", roots_matrix(m.zeros(0, 0))},
               {"coulomb_friction_n_m", gb.coulomb_friction_n_m() + 0.0}};
  return {std::move(f), report};
}

// cli/cmd_validate.cpp's run() without its printing.
ident::Validation validate(const datasets::ModelFile& file, const std::string& log,
                           const std::string& input_in, const std::string& output_in,
                           const Range& range, int horizon, const std::string& initial_condition,
                           const std::string& where) {
  datasets::Dataset data = load_dataset(log);
  if (range) data = data.slice_time(range->first, range->second);
  const bool model_has_output =
      !output_in.empty() &&
      (file.kind == datasets::ModelKind::kPhysical ||
       std::find(file.outputs.begin(), file.outputs.end(), output_in) != file.outputs.end());
  const ident::SimulationModel m = ident::simulation_model(
      file, data.sample_period_s(), model_has_output ? output_in : std::string(), where);
  const std::string input = input_in.empty() ? m.input : input_in;
  const std::string output = output_in.empty() ? m.output : output_in;
  const Eigen::VectorXd u = column_of(data, input, log), y = column_of(data, output, log);
  ident::ValidationOptions vo;
  vo.initial_condition = initial_condition_of(initial_condition);
  vo.horizon = horizon;
  if (horizon < 1)
    throw std::invalid_argument("horizon must be >= 1, got " + std::to_string(horizon));
  return m.polynomial ? ident::validate(m.poly, u, y, vo) : ident::validate(m.ss, u, y, vo);
}

// The same on arrays (u, y at sample period ts) instead of a log.
ident::Validation validate_arrays(const datasets::ModelFile& file, const Eigen::VectorXd& u,
                                  const Eigen::VectorXd& y, double ts, const std::string& output,
                                  int horizon, const std::string& initial_condition,
                                  const std::string& where) {
  if (!(ts > 0.0)) throw std::invalid_argument("ts must be > 0 s, got " + std::to_string(ts));
  const bool model_has_output =
      !output.empty() &&
      (file.kind == datasets::ModelKind::kPhysical ||
       std::find(file.outputs.begin(), file.outputs.end(), output) != file.outputs.end());
  const ident::SimulationModel m =
      ident::simulation_model(file, ts, model_has_output ? output : std::string(), where);
  ident::ValidationOptions vo;
  vo.initial_condition = initial_condition_of(initial_condition);
  vo.horizon = horizon;
  if (horizon < 1)
    throw std::invalid_argument("horizon must be >= 1, got " + std::to_string(horizon));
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
         const std::string& initial_condition) {
        IdentifyArgs a{method,     std::move(orders), max_iterations,   forgetting,
                       continuous, prewarp,           initial_condition};
        return identify_log(a, log, input, output, estimate, validate_range, validate_log);
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("method"), py::arg("log"),
      py::arg("orders"), py::arg("input"), py::arg("output"), py::arg("estimate"),
      py::arg("validate_range"), py::arg("validate_log"), py::arg("max_iterations"),
      py::arg("forgetting"), py::arg("continuous"), py::arg("prewarp"),
      py::arg("initial_condition"));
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
  m.def(
      "_greybox",
      [](const std::string& log, const std::string& method, const std::string& oe_structure,
         int half_window, int iv_iterations, bool coulomb, const std::string& preset,
         const std::string& params) {
        GreyBoxArgs a{method, oe_structure, half_window, iv_iterations, coulomb, preset, params};
        return greybox(log, a);
      },
      py::call_guard<py::gil_scoped_release>(), py::arg("log"), py::arg("method"),
      py::arg("oe_structure"), py::arg("half_window"), py::arg("iv_iterations"), py::arg("coulomb"),
      py::arg("preset"), py::arg("params"));
  m.def("_validate", &validate, py::call_guard<py::gil_scoped_release>(), py::arg("model"),
        py::arg("log"), py::arg("input"), py::arg("output"), py::arg("range"), py::arg("horizon"),
        py::arg("initial_condition"), py::arg("where"));
  m.def("_validate_arrays", &validate_arrays, py::call_guard<py::gil_scoped_release>(),
        py::arg("model"), py::arg("u"), py::arg("y"), py::arg("ts"), py::arg("output"),
        py::arg("horizon"), py::arg("initial_condition"), py::arg("where"));
}

}  // namespace flexid::python
