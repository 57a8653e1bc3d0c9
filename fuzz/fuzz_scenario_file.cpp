// libFuzzer target for scenario files (studies/scenario_file.hpp, docs/scenarios.md): arbitrary
// text through the YAML reader and parse_scenario_file. Bad input must end in a std::exception;
// what parses must hold only finite task times and repetition counts within the documented bounds.
// studies/src/scenario_file.cpp is compiled in (instrumented); the rest of flexid is linked as it
// is.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <string>

#include "flexid/studies/scenario_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > (1 << 16)) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  flexid::rig::ScenarioFile f;
  try {
    f = flexid::studies::parse_scenario_file(
        flexid::datasets::YamlReader::parse(text, "fuzz.yaml"));
  } catch (const std::exception&) {
    return 0;
  }
  if (!std::isfinite(f.task.duration_s) || !(f.task.duration_s > 0.0)) std::abort();
  for (const auto& s : f.scenarios) {
    if (s.repetitions < 1 || s.repetitions > 100000) std::abort();
  }
  return 0;
}
