// flexid greybox: the grey-box parameters of seed sec. 4.3 (eqs. 4.39-4.51), the rows of
// [-M^-1 K, -M^-1 C, M^-1], from a recorded log. The generalized coordinates q = [theta, w, w']
// come from the encoder and the gauges (least squares over the gauges,
// model/reconstruction.hpp). --method sg-oe (default): the sg estimate refined by output error
// (ident/grey_box_oe.hpp: the ZOH-simulated model fitted to the raw encoder angle and gauge
// curvatures, the consistent estimator under white sensor noise); --method sg: the seed's
// continuous regression with q' and q'' from a Savitzky-Golay filter (an errors-in-variables
// regression: second mode ~10 % low on the shipped step); --method zoh: the ZOH-exact discrete
// regression with IV refinement (ident/grey_box_zoh.hpp), no differentiation: exact on clean data,
// but on the shipped noisy single torque step (nonlinear arm, Coulomb friction) it is worse than sg
// so far (docs/seed-deviations.md I6). The result is a physical-coordinate model with the outputs
// the controllers need (tip, hub, gauges).
#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "command.hpp"
#include "fit_report_print.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/ident/grey_box.hpp"
#include "flexid/ident/grey_box_oe.hpp"
#include "flexid/ident/grey_box_zoh.hpp"
#include "flexid/ident/validation.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/reconstruction.hpp"
#include "log_options.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {
namespace {

struct GreyBoxArgs {
  std::string log;
  std::string preset;
  std::string params_file;
  std::string out;
  std::string method = "sg-oe";
  std::string oe_structure = "beam";
  int half_window = 15;
  int iv_iterations = 3;
  bool coulomb = false;
  bool force = false;
  LogOptions log_options;
};

Eigen::MatrixXd roots_matrix(const Eigen::VectorXcd& r) {
  Eigen::MatrixXd m(r.size(), 2);
  for (Eigen::Index i = 0; i < r.size(); ++i) m.row(i) << r(i).real(), r(i).imag();
  return m;
}

std::string roots_text(const Eigen::VectorXcd& r) {
  std::ostringstream os;
  os << std::setprecision(5);
  for (const auto& z : r) {
    os << " " << z.real();
    if (std::abs(z.imag()) > 1e-9 * std::abs(z))
      os << (z.imag() < 0 ? "-" : "+") << std::abs(z.imag()) << "j";
  }
  return os.str();
}

void run(const GreyBoxArgs& a) {
  const datasets::LoadedLog log =
      load_full_log(a.log, a.log_options,
                    {.required_columns = {std::string(datasets::columns::kJointAngle),
                                          std::string(datasets::columns::kTorque)}});
  // The beam geometry maps gauge curvatures to the elastic coordinates; it comes from the log's
  // metadata unless the user gives it.
  model::PhysicalParams p;
  if (!a.params_file.empty()) {
    p = datasets::load_params(a.params_file);
  } else if (!a.preset.empty()) {
    p = model::preset(a.preset);
  } else if (log.metadata.has_params) {
    p = log.metadata.params;
  } else {
    throw UsageError(a.log + ": the sidecar holds no rig parameters; pass --params or --preset");
  }
  const model::FlexibleLinkModel link(p, 1);
  const datasets::SensorInfo& s = log.metadata.sensors;
  std::vector<model::GaugeCalibration> gauges;
  std::vector<std::string> gauge_columns;
  // Gauge positions from the sidecar's sensor record, else (a log from another tool) from the
  // parameters given.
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
    throw UsageError(a.log +
                     ": the grey-box fit needs at least 2 gauge columns (gaugeN_per_m; "
                     "--map NAME=gauge1_per_m for another tool's names) with positions in the "
                     "sidecar or the parameters (gauge_positions_m), found " +
                     std::to_string(gauges.size()));
  }
  for (const char* c : {"joint_angle_rad", "torque_Nm"}) {
    if (!log.data.has(c)) throw UsageError(a.log + ": column '" + c + "' is required");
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
  std::string extra;
  if (a.method == "zoh") {
    // Raw reconstructed q: the discrete regression needs no derivative and no smoothing; the
    // logged torque of row k is the one held over [t_k, t_k+1).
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
    std::ostringstream os;
    os << std::setprecision(5) << "structure residual |C B'|/|g|: " << fit.structure_residual
       << ", IV steps: " << fit.iv_iterations;
    extra = os.str();
  } else if (a.method == "sg" || a.method == "sg-oe") {
    model::SavitzkyGolayOptions sg;
    sg.half_window = a.half_window;
    const model::ReconstructedTrajectory traj =
        model::reconstruct_trajectory(rec, log.data.column("joint_angle_rad"), readings, ts, sg);
    // The torque goes through the same Savitzky-Golay smoother as q, q', q'': the regression
    // q'' = H q + J q' + g tau then holds between filtered signals (the filter is linear and
    // time-invariant), which removes the bias an unfiltered torque against filtered
    // accelerations gives near the second mode.
    const Eigen::VectorXd tau =
        model::savitzky_golay(log.data.column("torque_Nm"), ts, sg).value.col(0);
    const ident::GreyBoxFit fit = ident::fit_grey_box(traj.q, traj.qdot, traj.qddot, tau, ts, rows);
    continuous = fit.continuous;
    gb = fit.model;
    report = fit.report;
    parameters = fit.parameters;
    parameter_std = fit.standard_deviations;
    std::ostringstream os;
    os << std::setprecision(5)
       << "acceleration (equation-error) fit %: " << fit.acceleration_fit_percent.transpose();
    if (a.method == "sg-oe") {
      // Output error on the raw sensors: the encoder angle (the floor-quantizing counter reads
      // half a count low on average) and each gauge's curvature reading, y = R q.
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
      }
      const ident::GreyBoxOeFit oe =
          ident::fit_grey_box_oe(fit.model, y, r, log.data.column("torque_Nm"), ts, rows, oo);
      os << "\nstart (sg) poles:" << roots_text(fit.continuous.poles())
         << "\nstart (sg) tip zeros:" << roots_text(fit.continuous.zeros(0, 0))
         << "\nsg report: " << fit.report.brief()
         << "\noutput-error refinement: " << oe.report.message << ", " << oe.seconds
         << " s, channel weights " << oe.weights.transpose();
      if (oo.structure == ident::GreyBoxOeStructure::kUniformBeam) {
        os << "\nuniform-beam structure: M00 " << oe.mass(0, 0) << " kg m^2 (nominal "
           << link.mass()(0, 0) << "), beam mass x" << oe.mass(1, 1) / link.mass()(1, 1)
           << ", stiffness x" << oe.stiffness(1, 1) / link.stiffness()(1, 1)
           << " of the nominal shapes; C diagonal " << oe.damping.diagonal().transpose();
      }
      continuous = oe.continuous;
      gb = oe.model;
      report = oe.report;
      parameters = oe.parameters;
      parameter_std = oe.standard_deviations;
    }
    extra = os.str();
  } else {
    throw UsageError("--method must be sg-oe, sg or zoh, got '" + a.method + "'");
  }
  model::LinearModel m = continuous;
  m.output_names.clear();
  for (auto o : outs) m.output_names.push_back(model::to_string(o));
  m.input_names = {"torque_Nm"};
  const model::LinearModel physical = link.state_space({OutputChannel::kTip});

  const char* method_label = a.method == "zoh"     ? "ZOH-exact ARX"
                             : a.method == "sg-oe" ? "RLS + output-error refinement"
                                                   : "RLS";
  results() << std::setprecision(5) << "grey-box " << method_label << " (method " << a.method << ")"
            << " (seed eqs. 4.39-4.51) on " << a.log << ", " << log.data.samples() << " samples at "
            << ts * 1e3 << " ms\n"
            << report.brief() << "\n"
            << extra << "\nCoulomb friction estimate: "
            << (a.method == "sg-oe" ? std::string("not simulated (a one-signed torque offset "
                                                  "scales M, C, K together)")
                                    : std::to_string(gb.coulomb_friction_n_m()) + " N m")
            << "\n"
            << "poles:" << roots_text(m.poles()) << "\n"
            << "tip zeros:" << roots_text(m.zeros(0, 0)) << "\n"
            << "physical model (" << (a.params_file.empty() ? "sidecar/preset" : a.params_file)
            << ") poles:" << roots_text(physical.poles()) << "\n"
            << "physical model tip zeros:" << roots_text(physical.zeros()) << "\n";
  for (const auto& w : report.warnings) {
    results() << "warning: " << w << "\n";
    record_warning(w);
  }
  nlohmann::json& j = summary();
  j = fit_report_json(report);
  j["log"] = a.log;
  j["method_label"] = method_label;
  j["samples"] = log.data.samples();
  j["sample_period_s"] = ts;
  const auto roots = [](const Eigen::VectorXcd& r) {
    nlohmann::json out = nlohmann::json::array();
    for (Eigen::Index i = 0; i < r.size(); ++i) out.push_back({r(i).real(), r(i).imag()});
    return out;
  };
  j["poles"] = roots(m.poles());
  j["tip_zeros"] = roots(m.zeros(0, 0));
  j["physical_poles"] = roots(physical.poles());
  j["physical_tip_zeros"] = roots(physical.zeros());
  if (a.method != "sg-oe") j["coulomb_friction_Nm"] = gb.coulomb_friction_n_m() + 0.0;
  if (a.out.empty()) return;
  // The model file (kind state_space, continuous, outputs tip, hub, gauges): what design,
  // validate and report read; H, J, g, h and their standard deviations are the estimate.
  datasets::ModelFile f;
  f.kind = datasets::ModelKind::kStateSpace;
  f.method = a.method == "zoh"     ? "greybox-zoh"
             : a.method == "sg-oe" ? "greybox-rls-oe"
                                   : "greybox-rls";
  f.structure = std::string("grey-box M, C, K (") + method_label + "), " +
                std::to_string(m.states()) + " states";
  f.command = own_command_line();
  f.logs = {a.log};
  f.inputs = {std::string(datasets::columns::kTorque)};
  for (const auto& o : m.output_names) f.outputs.push_back(datasets::column_of_channel(o));
  f.state_space = m;
  f.fit_percent = report.simulation_fit.percent;
  f.fit_kind = report.simulation_fit.label();
  f.fit_data = "estimation";
  f.warnings = report.warnings;
  // Theta's layout (seed eq. 4.50): column i holds row i of q'' = H q + J q' + g tau + h s.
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
               {"coulomb_friction_n_m", gb.coulomb_friction_n_m() + 0.0}};  // + 0.0: no "-0"
  datasets::save_model_file(a.out, f, a.force);
  record_written(a.out);
  results() << "wrote " << a.out << "\n";
}

const bool registered = register_command("greybox", [](CLI::App& app) {
  auto args = std::make_shared<GreyBoxArgs>();
  auto* cmd =
      app.add_subcommand("greybox",
                         "Structured RLS of M^-1 K, M^-1 C, M^-1 from a log (seed sec. 4.3): a "
                         "physical-coordinate model with tip, hub and gauge outputs");
  cmd->add_option("log", args->log, "flexid log with joint_angle_rad, torque_Nm and gauges")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--preset", args->preset,
                  "Beam geometry for the gauge map (default: the sidecar's)");
  cmd->add_option("--params", args->params_file, "Beam geometry from a parameter file");
  cmd->add_option("--method", args->method,
                  "sg-oe: sg refined by output error on the raw encoder and gauges; sg: the "
                  "seed's continuous regression on Savitzky-Golay q', q''; zoh: ZOH-exact "
                  "discrete regression + IV (no derivatives)")
      ->check(CLI::IsMember({"sg-oe", "sg", "zoh"}))
      ->capture_default_str();
  cmd->add_option("--oe-structure", args->oe_structure,
                  "sg-oe: beam (M, K with the beam's Hermite shapes: hub inertia, beam mass and "
                  "stiffness scales, C symmetric) or free (all 18 entries of H, J, g)")
      ->check(CLI::IsMember({"beam", "free"}))
      ->capture_default_str();
  cmd->add_option("--half-window", args->half_window,
                  "sg, sg-oe: Savitzky-Golay half window for q' and q'' [samples]")
      ->capture_default_str();
  cmd->add_option("--iv-iterations", args->iv_iterations,
                  "zoh: instrumental-variable refinements after least squares (0: plain LS)")
      ->capture_default_str();
  cmd->add_flag("--coulomb", args->coulomb, "zoh: estimate a Coulomb friction column");
  cmd->add_option("--out", args->out,
                  "Write the model file (kind state_space; docs/model-format.md)");
  add_log_options(cmd, args->log_options);
  cmd->add_flag("--force", args->force, "Replace an existing --out file");
  cmd->callback([args] { run(*args); });
});

}  // namespace
}  // namespace flexid::cli
