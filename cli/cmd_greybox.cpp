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
#include "flexid/ident/grey_box_run.hpp"
#include "flexid/ident/validation.hpp"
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

void run(const GreyBoxArgs& a) {
  const datasets::LoadedLog log =
      load_full_log(a.log, a.log_options,
                    {.required_columns = {std::string(datasets::columns::kJointAngle),
                                          std::string(datasets::columns::kTorque)}});
  // The beam geometry maps gauge curvatures to the elastic coordinates; it comes from the log's
  // metadata unless the user gives it.
  const model::PhysicalParams p =
      datasets::rig_params_for_log(log.metadata, a.params_file, a.preset, a.log);
  ident::GreyBoxRunOptions o;
  o.method = a.method;
  o.oe_structure = a.oe_structure;
  o.half_window = a.half_window;
  o.iv_iterations = a.iv_iterations;
  o.coulomb_friction = a.coulomb;
  // Bad input (missing gauges or columns) is std::invalid_argument: exit 2 naming the log.
  const ident::GreyBoxRun run = ident::run_grey_box(log.data, log.metadata.sensors, p, o, a.log);
  const double ts = log.data.sample_period_s();
  const model::LinearModel& m = run.state_space;
  const model::LinearModel& physical = run.nominal;
  const ident::GreyBoxModel& gb = run.model;
  const ident::FitReport& report = run.report;
  const std::string& extra = run.details;
  const std::string& method_label = run.method_label;
  results() << std::setprecision(5) << "grey-box " << method_label << " (method " << a.method << ")"
            << " (seed eqs. 4.39-4.51) on " << a.log << ", " << log.data.samples() << " samples at "
            << ts * 1e3 << " ms\n"
            << report.brief() << "\n"
            << extra << "\nCoulomb friction estimate: "
            << (a.method == "sg-oe" ? std::string("not simulated (a one-signed torque offset "
                                                  "scales M, C, K together)")
                                    : std::to_string(gb.coulomb_friction_n_m()) + " N m")
            << "\n"
            << "poles:" << ident::format_roots(m.poles()) << "\n"
            << "tip zeros:" << ident::format_roots(m.zeros(0, 0)) << "\n"
            << "physical model (" << (a.params_file.empty() ? "sidecar/preset" : a.params_file)
            << ") poles:" << ident::format_roots(physical.poles()) << "\n"
            << "physical model tip zeros:" << ident::format_roots(physical.zeros()) << "\n";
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
  // The model file (ident::run_grey_box) with where it came from.
  datasets::ModelFile f = run.file;
  f.command = own_command_line();
  f.logs = {a.log};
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
