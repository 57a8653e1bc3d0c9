#pragma once
// Helpers for the rig tests: scratch directories and quick loop options.
#include <unistd.h>

#include <filesystem>
#include <string>

#include "flexid/rig/loop.hpp"

namespace flexid::rig::test {

inline std::string scratch_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("flexid-rig-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline LoopOptions quick_options(const std::string& log, double duration_s) {
  LoopOptions o;
  o.duration_s = duration_s;
  o.log_path = log;
  o.overwrite = true;
  o.realtime = false;  // Tests do not lock memory or change the scheduler.
  o.calibration_samples = 20;
  o.metadata.has_params = true;
  o.metadata.params = model::preset("ist-rig");
  return o;
}

}  // namespace flexid::rig::test
