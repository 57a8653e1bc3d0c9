// libFuzzer target: arbitrary bytes as a model file (datasets/model_file.hpp) through
// read_model_file, and what loads written back and read again. Bad input must end in a
// std::exception; a crash, a hang or a model that does not survive its own round trip is a
// finding. The YAML text is parsed by libyaml into flexid's bounded tree
// (datasets/yaml_reader.cpp); OpenCV's parser, which hung on crafted documents, no longer sees it.
// Run with -timeout=10.
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <string>

#include "flexid/datasets/model_file.hpp"

namespace fd = flexid::datasets;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 1 << 16) return 0;  // model files are small; big inputs only slow the fuzzer down
  const std::string text(reinterpret_cast<const char*>(data), size);
  fd::ModelFile m;
  try {
    m = fd::read_model_file(fd::YamlReader::parse(text, "fuzz.yaml"));
  } catch (const std::exception&) {
    return 0;
  }
  // What loads is consistent and survives its own round trip.
  fd::check_model_file(m);
  fd::YamlWriter w;
  fd::write_model_file(w, m);
  const fd::ModelFile back = fd::read_model_file(fd::YamlReader::parse(w.str(), "back.yaml"));
  if (back.kind != m.kind || back.inputs != m.inputs || back.outputs != m.outputs) std::abort();
  return 0;
}
