#pragma once
// The pybind11 extension _flexid (docs/python.md): each bind_* registers one part of it. The
// functions call the libraries as the commands do (cli/cmd_*.cpp); none computes anything the
// libraries do not. Those that only touch C++ data (fits, validation, closed-loop runs) release
// the GIL while they run, so other Python threads go on.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <string>
#include <utility>

#include "flexid/datasets/dataset.hpp"
#include "flexid/datasets/log_import.hpp"

namespace flexid::python {

namespace py = pybind11;

void bind_models(py::module_& m);
void bind_logs(py::module_& m);
void bind_ident(py::module_& m);
void bind_control(py::module_& m);
void bind_frequency(py::module_& m);

/// The log as the commands read it (datasets::load_any_log), with the import options of
/// another tool's file (flexid.Log: --columns, --map, --ts, --skip-lines of the commands).
datasets::Dataset load_dataset(const std::string& path,
                               const datasets::LogImportOptions& format = {});
/// data.column(name), or std::invalid_argument naming the file and the columns it has.
Eigen::VectorXd column_of(const datasets::Dataset& data, const std::string& name,
                          const std::string& where);

}  // namespace flexid::python
