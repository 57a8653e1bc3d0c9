// Model files (datasets/model_file.hpp) and logs (datasets/log_import.hpp, log_io.hpp).
#include <stdexcept>

#include "bindings.hpp"
#include "flexid/datasets/log_import.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"

namespace flexid::python {

datasets::Dataset load_dataset(const std::string& path, const datasets::LogImportOptions& format) {
  return datasets::load_any_log(path, format).data;
}

Eigen::VectorXd column_of(const datasets::Dataset& data, const std::string& name,
                          const std::string& where) {
  if (!data.has(name)) {
    std::string known;
    for (const auto& n : data.names()) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument(where + ": no column '" + name + "' (columns: " + known + ")");
  }
  return data.column(name);
}

namespace {

using datasets::ModelFile;
using datasets::ModelKind;

ModelKind kind_of(const std::string& text) {
  if (text == "physical") return ModelKind::kPhysical;
  if (text == "state_space") return ModelKind::kStateSpace;
  if (text == "polynomial") return ModelKind::kPolynomial;
  throw std::invalid_argument("kind: '" + text +
                              "' (expected physical, state_space or polynomial)");
}

py::object detail_value(const datasets::DetailValue& v) {
  if (const auto* d = std::get_if<double>(&v)) return py::float_(*d);
  if (const auto* s = std::get_if<std::string>(&v)) return py::str(*s);
  if (const auto* m = std::get_if<Eigen::MatrixXd>(&v)) return py::cast(*m);
  return py::cast(std::get<std::vector<std::string>>(v));
}

py::object optional_range(const std::optional<std::pair<double, double>>& r) {
  if (!r) return py::none();
  return py::make_tuple(r->first, r->second);
}

}  // namespace

void bind_models(py::module_& m) {
  py::class_<ModelFile> mf(m, "ModelFile",
                           "One model file (docs/model-format.md): physical, state_space or "
                           "polynomial; what load_model reads and save_model writes.");
  mf.def(py::init<>())
      .def_property(
          "kind", [](const ModelFile& f) { return datasets::to_string(f.kind); },
          [](ModelFile& f, const std::string& k) { f.kind = kind_of(k); })
      .def_readwrite("name", &ModelFile::name)
      .def_readwrite("method", &ModelFile::method)
      .def_readwrite("structure", &ModelFile::structure)
      .def_readwrite("command", &ModelFile::command)
      .def_readwrite("logs", &ModelFile::logs)
      .def_property_readonly(
          "estimation_range_s",
          [](const ModelFile& f) { return optional_range(f.estimation_range_s); })
      .def_property_readonly(
          "validation_range_s",
          [](const ModelFile& f) { return optional_range(f.validation_range_s); })
      .def_readwrite("validation_log", &ModelFile::validation_log)
      .def_readwrite("inputs", &ModelFile::inputs)
      .def_readwrite("outputs", &ModelFile::outputs)
      .def_readwrite("sample_period_s", &ModelFile::sample_period_s)
      .def_property_readonly("joint_loop",
                             [](const ModelFile& f) -> py::object {
                               if (!f.joint_loop) return py::none();
                               py::dict d;
                               d["type"] = "joint-pd";
                               d["kp"] = f.joint_loop->kp_n_m_per_rad;
                               d["kv"] = f.joint_loop->kv_n_m_s_per_rad;
                               d["velocity_filter_hz"] = f.joint_loop->velocity_filter_hz;
                               return d;
                             })
      .def_readwrite("fit_percent", &ModelFile::fit_percent)
      .def_readwrite("fit_kind", &ModelFile::fit_kind)
      .def_readwrite("fit_data", &ModelFile::fit_data)
      .def_readwrite("warnings", &ModelFile::warnings)
      // estimate
      .def_property_readonly("parameter_names", [](const ModelFile& f) { return f.estimate.names; })
      .def_property_readonly("parameters", [](const ModelFile& f) { return f.estimate.values; })
      .def_property_readonly("standard_deviations",
                             [](const ModelFile& f) { return f.estimate.standard_deviations; })
      .def_property_readonly("correlations",
                             [](const ModelFile& f) { return f.estimate.correlations; })
      .def_property_readonly("noise_variance",
                             [](const ModelFile& f) { return f.estimate.noise_variance; })
      // physical
      .def_readwrite("preset", &ModelFile::preset)
      .def_readwrite("elements", &ModelFile::elements)
      // state_space
      .def_property_readonly("A", [](const ModelFile& f) { return f.state_space.a(); })
      .def_property_readonly("B", [](const ModelFile& f) { return f.state_space.b(); })
      .def_property_readonly("C", [](const ModelFile& f) { return f.state_space.c(); })
      .def_property_readonly("D", [](const ModelFile& f) { return f.state_space.d(); })
      .def_property_readonly("state_names",
                             [](const ModelFile& f) { return f.state_space.state_names; })
      // polynomial
      .def_property_readonly("na", [](const ModelFile& f) { return f.polynomial.na(); })
      .def_property_readonly("nb", [](const ModelFile& f) { return f.polynomial.nb(); })
      .def_property_readonly("nc", [](const ModelFile& f) { return f.polynomial.nc(); })
      .def_property_readonly("nf", [](const ModelFile& f) { return f.polynomial.nf(); })
      .def_property_readonly("nk", [](const ModelFile& f) { return f.polynomial.nk; })
      .def_property_readonly("a", [](const ModelFile& f) { return f.polynomial.a; })
      .def_property_readonly("b", [](const ModelFile& f) { return f.polynomial.b; })
      .def_property_readonly("c", [](const ModelFile& f) { return f.polynomial.c; })
      .def_property_readonly("f", [](const ModelFile& f) { return f.polynomial.f; })
      .def_readwrite("continuous_method", &ModelFile::continuous_method)
      .def_readwrite("prewarp_rad_s", &ModelFile::prewarp_rad_s)
      .def_property_readonly("details",
                             [](const ModelFile& f) {
                               py::dict d;
                               for (const auto& [k, v] : f.details) d[py::str(k)] = detail_value(v);
                               return d;
                             })
      .def("is_continuous", &ModelFile::is_continuous)
      .def("__repr__", [](const ModelFile& f) {
        return "<flexid.ModelFile " + datasets::to_string(f.kind) + " " +
               (f.structure.empty() ? f.method : f.structure) + ">";
      });

  m.def(
      "make_polynomial_model",
      [](const Eigen::VectorXd& a, const Eigen::VectorXd& b, const Eigen::VectorXd& c,
         const Eigen::VectorXd& f, int nk, double ts, std::vector<std::string> inputs,
         std::vector<std::string> outputs) {
        ModelFile file;
        file.kind = ModelKind::kPolynomial;
        file.polynomial.a = a;
        file.polynomial.b = b;
        file.polynomial.c = c;
        file.polynomial.f = f;
        file.polynomial.nk = nk;
        file.polynomial.sample_period_s = ts;
        file.sample_period_s = ts;
        file.inputs = std::move(inputs);
        file.outputs = std::move(outputs);
        datasets::check_model_file(file, "polynomial model");
        return file;
      },
      py::arg("a"), py::arg("b"), py::arg("c"), py::arg("f"), py::arg("nk"),
      py::arg("sample_period_s"), py::arg("inputs") = std::vector<std::string>{"torque_Nm"},
      py::arg("outputs") = std::vector<std::string>{"tip_m"},
      "A polynomial model file (idpoly convention, ascending powers of q^-1; b holds the nk "
      "leading zeros).");
  m.def(
      "make_state_space_model",
      [](Eigen::MatrixXd a, Eigen::MatrixXd b, Eigen::MatrixXd c, Eigen::MatrixXd d, double ts,
         std::vector<std::string> inputs, std::vector<std::string> outputs) {
        ModelFile file;
        file.kind = ModelKind::kStateSpace;
        file.state_space =
            model::LinearModel(std::move(a), std::move(b), std::move(c), std::move(d), ts);
        file.sample_period_s = ts;
        file.inputs = std::move(inputs);
        file.outputs = std::move(outputs);
        datasets::check_model_file(file, "state-space model");
        return file;
      },
      py::arg("A"), py::arg("B"), py::arg("C"), py::arg("D"), py::arg("sample_period_s") = 0.0,
      py::arg("inputs") = std::vector<std::string>{"torque_Nm"},
      py::arg("outputs") = std::vector<std::string>{"tip_m"},
      "A state-space model file (sample_period_s 0: continuous time).");
  m.def("load_model", &datasets::load_model_file, py::arg("path"),
        "Reads a model file of any kind (YAML or JSON); ValueError names the file and key.");
  m.def(
      "save_model",
      [](const ModelFile& model, const std::string& path, bool overwrite) {
        datasets::save_model_file(path, model, overwrite);
      },
      py::arg("model"), py::arg("path"), py::arg("overwrite") = false,
      "Checks and writes a model file (.json: JSON); refuses to replace a file unless "
      "overwrite.");
}

void bind_logs(py::module_& m) {
  // How another tool's file is read (the commands' --map, --columns, --skip-lines, --ts);
  // flexid.Log builds it, datasets::load_any_log checks it against the file.
  py::class_<datasets::LogImportOptions>(m, "_LogFormat")
      .def(py::init<>())
      .def_readwrite("column_map", &datasets::LogImportOptions::column_map)
      .def_readwrite("plain_columns", &datasets::LogImportOptions::plain_columns)
      .def_readwrite("skip_lines", &datasets::LogImportOptions::skip_lines)
      .def_readwrite("sample_period_s", &datasets::LogImportOptions::sample_period_s);
  m.def(
      "_read_log",
      [](const std::string& path, const datasets::LogImportOptions& format) {
        datasets::LoadedLog log = datasets::load_any_log(path, format);
        return py::make_tuple(log.data.names(), log.data.data(), log.data.sample_period_s(),
                              log.metadata.flatten(), log.warnings);
      },
      py::arg("path"), py::arg("format") = datasets::LogImportOptions{},
      "(column names, samples x columns matrix, sample period, flattened metadata, warnings) "
      "of a flexid log or another tool's file, as the commands read it.");
}

}  // namespace flexid::python
