// libFuzzer target for the document loaders behind the one YAML reader (datasets/yaml_io.hpp):
// the first byte picks the loader, the rest is the document.
//   0: physical parameters (datasets::read_params, validated by model::validate)
//   1: controller files (control::load_controller, unknown keys refused)
//   2: log sidecars (datasets::read_log_metadata, from a file in /dev/shm)
// Bad input must end in a std::exception. What loads must survive its own round trip: params
// re-read equal, a controller re-saved loads as the same type, a sidecar re-written reads back
// with the same columns. Scenario files are parsed by rig/ (not instrumented here); they go
// through the same reader.
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <string>

#include "flexid/control/controller.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"

namespace fd = flexid::datasets;

namespace {

void params(const std::string& text) {
  flexid::model::PhysicalParams p;
  try {
    p = fd::read_params(fd::YamlReader::parse(text, "fuzz.yaml"));
  } catch (const std::exception&) {
    return;
  }
  fd::YamlWriter w;
  fd::write_params(w, p);
  const flexid::model::PhysicalParams back =
      fd::read_params(fd::YamlReader::parse(w.str(), "back.yaml"));
  if (back.beam_length_m != p.beam_length_m || back.hub_inertia_kg_m2 != p.hub_inertia_kg_m2)
    std::abort();
}

void controller(const std::string& text) {
  std::unique_ptr<flexid::control::Controller> c;
  try {
    c = flexid::control::load_controller(flexid::control::YamlRecordReader<fd::YamlReader>(
        fd::YamlReader::parse(text, "fuzz.yaml")));
  } catch (const std::exception&) {
    return;
  }
  fd::YamlWriter w;
  flexid::control::YamlRecordWriter<fd::YamlWriter> out(w);
  try {
    c->save(out);
  } catch (const std::domain_error&) {
    return;  // a loaded value that is not finite is refused when saved, as documented
  }
  const auto back =
      flexid::control::load_controller(flexid::control::YamlRecordReader<fd::YamlReader>(
          fd::YamlReader::parse(w.str(), "back.yaml")));
  if (back->type() != c->type()) std::abort();
}

void sidecar(const std::string& text) {
  static const std::string path =
      "/dev/shm/flexid-fuzz-sidecar-" + std::to_string(::getpid()) + ".yaml";
  static const std::string again =
      "/dev/shm/flexid-fuzz-sidecar-" + std::to_string(::getpid()) + "-2.yaml";
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
  fd::LogMetadata m;
  try {
    m = fd::read_log_metadata(path);
  } catch (const std::exception&) {
    return;
  }
  fd::write_log_metadata(again, m, true);
  const fd::LogMetadata back = fd::read_log_metadata(again);
  if (back.columns != m.columns) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1 || size > (1 << 16)) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (data[0] % 3) {
    case 0:
      params(text);
      break;
    case 1:
      controller(text);
      break;
    default:
      sidecar(text);
      break;
  }
  return 0;
}
