// The extension module _flexid; the Python package flexid (python/flexid/__init__.py) re-exports
// it with result classes whose fields are the keys of the files the commands write.
#include "bindings.hpp"
#include "flexid/version.hpp"

PYBIND11_MODULE(_flexid, m) {
  m.doc() = "flexid: identification and control of single-link flexible manipulators";
  m.attr("__version__") = FLEXID_VERSION;
  flexid::python::bind_models(m);
  flexid::python::bind_logs(m);
  flexid::python::bind_ident(m);
  flexid::python::bind_control(m);
  flexid::python::bind_frequency(m);
}
