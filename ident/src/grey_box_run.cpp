#include "flexid/ident/grey_box_run.hpp"

#include <cmath>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "flexid/ident/grey_box_oe.hpp"
#include "flexid/ident/grey_box_zoh.hpp"
#include "flexid/model/flexible_link.hpp"
#include "flexid/model/reconstruction.hpp"

namespace flexid::ident {

std::string format_roots(const Eigen::VectorXcd& r) {
  std::ostringstream os;
  os << std::setprecision(5);
  for (const auto& z : r) {
    os << " " << z.real();
    if (std::abs(z.imag()) > 1e-9 * std::abs(z))
      os << (z.imag() < 0 ? "-" : "+") << std::abs(z.imag()) << "j";
  }
  return os.str();
}

GreyBoxRun run_grey_box(const datasets::Dataset& data, const datasets::SensorInfo& sensors,
                        const model::PhysicalParams& p, const GreyBoxRunOptions& a,
                        const std::string& where) {
  if (a.method != "sg-oe" && a.method != "sg" && a.method != "zoh") {
    throw std::invalid_argument("grey-box method must be sg-oe, sg or zoh, got '" + a.method + "'");
  }
  if (a.method == "sg-oe" && a.oe_structure != "beam" && a.oe_structure != "free") {
    throw std::invalid_argument("grey-box oe structure must be beam or free, got '" +
                                a.oe_structure + "'");
  }
  GreyBoxRun run;
  run.method_label = a.method == "zoh"     ? "ZOH-exact ARX"
                     : a.method == "sg-oe" ? "RLS + output-error refinement"
                                           : "RLS";
  const model::FlexibleLinkModel link(p, 1);
  const datasets::SensorInfo& s = sensors;
  std::vector<model::GaugeCalibration> gauges;
  std::vector<std::string> gauge_columns;
  // Gauge positions from the sidecar's sensor record, else (a log from another tool) from the
  // parameters given.
  const std::vector<double>& positions =
      s.gauge_positions_m.empty() ? p.gauge_positions_m : s.gauge_positions_m;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const std::string col = "gauge" + std::to_string(i + 1) + "_per_m";
    if (!data.has(col)) continue;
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
    throw std::invalid_argument(
        where +
        ": the grey-box fit needs at least 2 gauge columns (gaugeN_per_m; "
        "--map NAME=gauge1_per_m for another tool's names) with positions in the "
        "sidecar or the parameters (gauge_positions_m), found " +
        std::to_string(gauges.size()));
  }
  for (const char* c : {"joint_angle_rad", "torque_Nm"}) {
    if (!data.has(c)) throw std::invalid_argument(where + ": column '" + c + "' is required");
  }
  const double ts = data.sample_period_s();
  Eigen::MatrixXd readings(data.samples(), gauges.size());
  for (std::size_t i = 0; i < gauges.size(); ++i) readings.col(i) = data.column(gauge_columns[i]);
  const model::CoordinateReconstructor rec(link, gauges);

  using model::OutputChannel;
  std::vector<OutputChannel> outs = {OutputChannel::kTip, OutputChannel::kHub};
  for (std::size_t i = 0; i < gauges.size() && i < 3; ++i) {
    outs.push_back(static_cast<OutputChannel>(static_cast<int>(OutputChannel::kGauge1) + i));
  }
  Eigen::MatrixXd rows(outs.size(), 3);
  for (std::size_t i = 0; i < outs.size(); ++i) rows.row(i) = link.output_row(outs[i]);
  model::LinearModel continuous;
  GreyBoxModel& gb = run.model;
  FitReport& report = run.report;
  Eigen::MatrixXd parameters, parameter_std;
  if (a.method == "zoh") {
    // Raw reconstructed q: the discrete regression needs no derivative and no smoothing; the
    // logged torque of row k is the one held over [t_k, t_k+1).
    const Eigen::VectorXd angle = data.column("joint_angle_rad");
    Eigen::MatrixXd q(data.samples(), 3);
    for (Eigen::Index k = 0; k < q.rows(); ++k) {
      q.row(k) = rec.reconstruct(angle(k), readings.row(k).transpose()).transpose();
    }
    ZohGreyBoxOptions zo;
    zo.iv_iterations = a.iv_iterations;
    zo.coulomb_friction = a.coulomb_friction;
    const ZohGreyBoxFit fit = fit_grey_box_zoh(q, data.column("torque_Nm"), ts, rows, zo);
    continuous = fit.continuous;
    gb = fit.model;
    report = fit.report;
    parameters = fit.model.parameters();
    parameter_std = fit.arx_standard_deviations;
    std::ostringstream os;
    os << std::setprecision(5) << "structure residual |C B'|/|g|: " << fit.structure_residual
       << ", IV steps: " << fit.iv_iterations;
    run.details = os.str();
  } else if (a.method == "sg" || a.method == "sg-oe") {
    model::SavitzkyGolayOptions sg;
    sg.half_window = a.half_window;
    const model::ReconstructedTrajectory traj =
        model::reconstruct_trajectory(rec, data.column("joint_angle_rad"), readings, ts, sg);
    // The torque goes through the same Savitzky-Golay smoother as q, q', q'': the regression
    // q'' = H q + J q' + g tau then holds between filtered signals (the filter is linear and
    // time-invariant), which removes the bias an unfiltered torque against filtered
    // accelerations gives near the second mode.
    const Eigen::VectorXd tau =
        model::savitzky_golay(data.column("torque_Nm"), ts, sg).value.col(0);
    const GreyBoxFit fit = fit_grey_box(traj.q, traj.qdot, traj.qddot, tau, ts, rows);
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
      Eigen::MatrixXd y(data.samples(), 1 + gauges.size());
      Eigen::MatrixXd r(1 + gauges.size(), 3);
      std::vector<double> noise;
      y.col(0) = data.column("joint_angle_rad").array() + 0.5 * count_rad;
      r.row(0) = link.hub_angle_row();
      noise.push_back(count_rad > 0.0 ? count_rad / std::sqrt(12.0) : 1e-6);
      for (std::size_t i = 0; i < gauges.size(); ++i) {
        y.col(1 + i) = readings.col(i).array() - gauges[i].offset;
        r.row(1 + i) = gauges[i].gain_per_inv_m * link.curvature_row(gauges[i].position_m);
        noise.push_back(gauges[i].noise_std > 0.0 ? gauges[i].noise_std : 1e-3);
      }
      GreyBoxOeOptions oo;
      oo.noise_std = noise;
      if (a.oe_structure == "beam") {
        oo.structure = GreyBoxOeStructure::kUniformBeam;
        oo.nominal_mass = link.mass();
        oo.nominal_stiffness = link.stiffness();
      }
      const GreyBoxOeFit oe =
          fit_grey_box_oe(fit.model, y, r, data.column("torque_Nm"), ts, rows, oo);
      os << "\nstart (sg) poles:" << format_roots(fit.continuous.poles())
         << "\nstart (sg) tip zeros:" << format_roots(fit.continuous.zeros(0, 0))
         << "\nsg report: " << fit.report.brief()
         << "\noutput-error refinement: " << oe.report.message << ", " << oe.seconds
         << " s, channel weights " << oe.weights.transpose();
      if (oo.structure == GreyBoxOeStructure::kUniformBeam) {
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
    run.details = os.str();
  } else {
    throw std::invalid_argument("grey-box method must be sg-oe, sg or zoh, got '" + a.method + "'");
  }
  model::LinearModel& m = run.state_space;
  m = continuous;
  m.output_names.clear();
  for (auto o : outs) m.output_names.push_back(model::to_string(o));
  m.input_names = {"torque_Nm"};
  run.nominal = link.state_space({OutputChannel::kTip});

  // The model file (kind state_space, continuous, outputs tip, hub, gauges): what design,
  // validate and report read; H, J, g, h and their standard deviations are the estimate.
  datasets::ModelFile& f = run.file;
  f.kind = datasets::ModelKind::kStateSpace;
  f.method = a.method == "zoh"     ? "greybox-zoh"
             : a.method == "sg-oe" ? "greybox-rls-oe"
                                   : "greybox-rls";
  f.structure = std::string("grey-box M, C, K (") + run.method_label + "), " +
                std::to_string(m.states()) + " states";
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
  f.details = {{"poles", datasets::complex_rows(m.poles())},
               {"tip_zeros", datasets::complex_rows(m.zeros(0, 0))},
               {"coulomb_friction_n_m", gb.coulomb_friction_n_m() + 0.0}};  // + 0.0: no "-0"
  return run;
}

}  // namespace flexid::ident
