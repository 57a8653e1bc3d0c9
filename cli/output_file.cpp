#include "output_file.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "flexid/datasets/output_file.hpp"
#include "flexid/report/html.hpp"

namespace flexid::cli {

void write_output_file(const std::string& path, const std::string& text, bool overwrite) {
  // One writer for every file flexid produces (datasets/output_file.hpp): the former
  // `path + ".tmp"` here was a predictable name that followed a planted symlink.
  try {
    datasets::write_file_atomically(path, text, overwrite);
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    if (what.rfind("refusing to overwrite", 0) == 0) {
      throw std::runtime_error(path + ": exists; pass --force to overwrite it");
    }
    throw;
  }
}

std::vector<std::string> own_argv() {
  std::ifstream f("/proc/self/cmdline", std::ios::binary);
  std::vector<std::string> argv;
  std::string arg;
  while (std::getline(f, arg, '\0')) argv.push_back(arg);
  if (argv.empty()) argv.push_back("flexid");
  return argv;
}

std::string own_command_line() { return report::shell_command_line(own_argv()); }

}  // namespace flexid::cli
