// flexid model: print (or save) the linear model of a rig from its physical parameters.
#include <complex>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>

#include "command.hpp"
#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/model_file.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/flexible_link.hpp"
#include "output.hpp"
#include "output_file.hpp"

namespace flexid::cli {
namespace {

struct ModelArgs {
  std::string preset{model::kDefaultPreset};
  std::string params_file;
  int elements = 1;
  std::string output = "tip";
  std::string format = "text";
  std::string out;
  bool force = false;
};

// Coefficients below 1e-9 of the largest are round-off of exactly-zero terms (undamped
// models have even polynomials): print them as 0 so that people and tools see the structure.
Eigen::VectorXd clean(Eigen::VectorXd p) {
  const double scale = p.cwiseAbs().maxCoeff();
  for (auto& c : p) {
    if (std::abs(c) < 1e-9 * scale) c = 0.0;
  }
  return p;
}
Eigen::VectorXcd clean(Eigen::VectorXcd r) {
  double scale = 0.0;
  for (const auto& z : r) scale = std::max(scale, std::abs(z));
  for (auto& z : r) {
    z = {std::abs(z.real()) < 1e-9 * scale ? 0.0 : z.real(),
         std::abs(z.imag()) < 1e-9 * scale ? 0.0 : z.imag()};
  }
  return r;
}

std::string complex_list(const Eigen::VectorXcd& r) {
  std::ostringstream os;
  os << std::setprecision(6);
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    os << "  ";
    if (r(i).imag() == 0.0) {
      os << r(i).real();
    } else {
      os << r(i).real() << (r(i).imag() < 0 ? " - " : " + ") << std::abs(r(i).imag()) << "j";
    }
    if (r(i).real() > 0.0) os << "  (unstable / non-minimum phase)";
    os << "\n";
  }
  return os.str();
}

void print_matrix(std::ostream& os, const char* name, const Eigen::MatrixXd& m) {
  const Eigen::IOFormat fmt(6, 0, "  ", "\n", "    ", "");
  os << name << " (" << m.rows() << "x" << m.cols() << "):\n" << m.format(fmt) << "\n";
}

void run(const ModelArgs& a) {
  const model::PhysicalParams p =
      a.params_file.empty() ? model::preset(a.preset) : datasets::load_params(a.params_file);
  const model::FlexibleLinkModel link(p, a.elements);
  const model::OutputChannel channel = model::parse_output_channel(a.output);
  const model::LinearModel ss = link.state_space({channel});
  // Transfer function, poles and zeros from the modal realization (the same system): the nodal
  // one's M^-1 K makes them ill-posed from a few elements on.
  const model::LinearModel modal = link.modal_state_space({channel}).model;
  const model::TransferFunction tf = modal.transfer_function();
  const Eigen::VectorXd num = clean(tf.num), den = clean(tf.den);
  // From a few dozen states the coefficients (products of up to 2N+1 poles ~1e5 rad/s)
  // overflow a double; poles and zeros are still right.
  const bool tf_finite = num.allFinite() && den.allFinite();
  // DC gain from the state space near s = 0 (exact integrator: the rigid mode's pole at 0).
  double dc = 0.0;
  {
    const double w = 1e-9;
    const std::complex<double> g = modal.frequency_response(w)(0, 0);
    dc = std::abs(g) > 1e6 ? std::numeric_limits<double>::infinity() : g.real();
  }
  const Eigen::VectorXcd poles = clean(modal.poles()), zeros = clean(modal.zeros());
  const std::string source = a.params_file.empty() ? "preset " + a.preset : a.params_file;

  if (a.format == "json") {
    if (!a.out.empty()) {
      throw UsageError("--format json prints the summary on stdout; --out writes text or yaml");
    }
    output_settings().format = OutputFormat::kJson;
    const auto roots = [](const Eigen::VectorXcd& r) {
      nlohmann::json out = nlohmann::json::array();
      for (Eigen::Index i = 0; i < r.size(); ++i) out.push_back({r(i).real(), r(i).imag()});
      return out;
    };
    nlohmann::json& j = summary();
    j["source"] = source;
    j["elements"] = a.elements;
    j["output"] = a.output;
    j["flexural_rigidity_Nm2"] = p.flexural_rigidity_n_m2();
    j["mass_per_length_kg_m"] = p.mass_per_length_kg_m();
    j["hub_inertia_kg_m2"] = p.hub_inertia_kg_m2;
    j["rigid_inertia_kg_m2"] = p.rigid_inertia_kg_m2();
    j["natural_frequencies_rad_s"] = to_json(link.natural_frequencies_rad_s());
    j["poles"] = roots(poles);
    j["zeros"] = roots(zeros);
    if (tf_finite) j["transfer_function"] = {{"num", to_json(num)}, {"den", to_json(den)}};
    j["dc_gain"] = to_json(dc);
    return;
  }
  if (a.format == "yaml") {
    // The model file (docs/model-format.md, kind physical): what design, validate and report
    // read. The matrices below it are details for people and other tools.
    datasets::ModelFile f;
    f.kind = datasets::ModelKind::kPhysical;
    f.method = "physical";
    f.command = own_command_line();
    f.params = p;
    f.elements = a.elements;
    f.preset = a.params_file.empty() ? a.preset : "";
    f.inputs = {std::string(datasets::columns::kTorque)};
    f.outputs = {datasets::column_of_channel(model::to_string(channel))};
    f.details = {
        {"source", source},
        {"mass_matrix_M", link.mass()},
        {"stiffness_matrix_K", link.stiffness()},
        {"damping_matrix_C", link.damping()},
        {"A", ss.a()},
        {"B", ss.b()},
        {"C", ss.c()},
        {"D", ss.d()},
        {"poles", datasets::complex_rows(poles)},
        {"zeros", datasets::complex_rows(zeros)},
        {"natural_frequencies_rad_s",
         Eigen::MatrixXd(link.natural_frequencies_rad_s().transpose())},
        {"rigid_inertia_kg_m2", p.rigid_inertia_kg_m2()},
    };
    if (tf_finite) {
      f.details.push_back({"num", Eigen::MatrixXd(num.transpose())});
      f.details.push_back({"den", Eigen::MatrixXd(den.transpose())});
    }
    datasets::YamlWriter w;
    datasets::write_model_file(w, f);
    if (a.out.empty()) {
      std::cout << w.str();
    } else {
      w.save(a.out, a.force);
      record_written(a.out);
      progress() << "flexid model: wrote " << a.out << "\n";
    }
    return;
  }
  if (a.format != "text") {
    throw UsageError("--format: expected text, yaml or json, got '" + a.format + "'");
  }
  std::ostringstream os;
  os << std::setprecision(6);
  os << "flexid model: " << source << ", " << a.elements << " Hermite element"
     << (a.elements == 1 ? "" : "s") << ", torque -> " << a.output << "\n\n";
  os << "beam: L = " << p.beam_length_m << " m, EI = " << p.flexural_rigidity_n_m2()
     << " N m^2, rho A = " << p.mass_per_length_kg_m() << " kg/m; hub: r = " << p.hub_radius_m
     << " m, I_H = " << p.hub_inertia_kg_m2
     << " kg m^2; rigid inertia J = " << p.rigid_inertia_kg_m2() << " kg m^2\n";
  os << "flexible modes (hub free to rotate):";
  for (double w : link.natural_frequencies_rad_s()) {
    os << "  " << w << " rad/s (" << w / (2 * M_PI) << " Hz)";
  }
  os << "\n\n";
  print_matrix(os, "M", link.mass());
  print_matrix(os, "K", link.stiffness());
  print_matrix(os, "C", link.damping());
  print_matrix(os, "A", ss.a());
  print_matrix(os, "B", ss.b());
  print_matrix(os, "Cy", ss.c());
  const Eigen::IOFormat row(6, 0, "  ", "", "", "");
  os << "\ntransfer function " << a.output << "/torque (descending powers of s):\n";
  if (tf_finite) {
    os << "  num: " << num.transpose().format(row) << "\n";
    os << "  den: " << den.transpose().format(row) << "\n";
  } else {
    os << "  (the coefficients of this order overflow a double; the poles and zeros are exact)\n";
  }
  os << "poles:\n" << complex_list(poles) << "zeros:\n" << complex_list(zeros);
  os << "DC gain: " << dc << (std::isinf(dc) ? " (integrator: the arm is free to rotate)" : "")
     << "\n";
  if (a.out.empty()) {
    std::cout << os.str();
  } else {
    write_output_file(a.out, os.str(), a.force);
    record_written(a.out);
    progress() << "flexid model: wrote " << a.out << "\n";
  }
}

const bool registered = register_command("model", [](CLI::App& app) {
  auto args = std::make_shared<ModelArgs>();
  auto* cmd = app.add_subcommand("model", "Linear model of a rig from its physical parameters");
  auto* preset_opt = cmd->add_option("--preset", args->preset, "Parameter preset (ist, ist-rig)")
                         ->capture_default_str();
  cmd->add_option("--params", args->params_file,
                  "Physical parameters YAML (the format: docs/log-format.md, \"Parameter files\")")
      ->excludes(preset_opt)
      ->check(CLI::ExistingFile);
  cmd->add_option("--elements", args->elements, "Number of Hermite finite elements N")
      ->capture_default_str()
      ->check(CLI::Range(1, model::kMaxElements));
  cmd->add_option("--output", args->output, "Output: tip, hub, gauge1, gauge2, gauge3")
      ->capture_default_str();
  cmd->add_option("--format", args->format,
                  "text (for people), yaml (the model file, docs/model-format.md, with the "
                  "matrices, transfer function, poles and zeros under details) or json (the "
                  "summary envelope of docs/cli.md on stdout)")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "Write to this file instead of standard output");
  cmd->add_flag("--force", args->force, "Overwrite --out if it exists");
  cmd->callback([args] { run(*args); });
});

}  // namespace
}  // namespace flexid::cli
