#pragma once
// Runs the flexid executable for end-to-end tests and captures its output and exit code.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "flexid_test/temp_dir.hpp"

namespace flexid::test {

struct CommandResult {
  int exit_code = -1;
  std::string output;  ///< stdout and stderr, interleaved
};

/// Runs a shell command line (not flexid) and captures stdout and stderr (or stdout alone) and
/// the exit code.
inline CommandResult run_shell(const std::string& command, bool with_stderr = true) {
  CommandResult r;
  FILE* pipe = popen((command + (with_stderr ? " 2>&1" : " 2>/dev/null")).c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

/// Runs `flexid <args>` through the shell (args are passed verbatim), stdout and stderr
/// interleaved.
inline CommandResult run_flexid(const std::string& args) {
  return run_shell(std::string(FLEXID_BINARY) + " " + args);
}

/// The subcommands listed under "Subcommands:" in `flexid prefix --help`.
inline std::vector<std::string> subcommands_of(const std::string& prefix) {
  const auto r = run_flexid(prefix + " --help");
  std::vector<std::string> subs;
  const auto at = r.output.find("Subcommands:");
  if (at == std::string::npos) return subs;
  std::istringstream in(r.output.substr(at));
  std::string line;
  std::getline(in, line);
  const std::regex entry("^  ([a-z][a-z0-9-]*)( |$)");
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_search(line, m, entry)) subs.push_back(m[1]);
  }
  return subs;
}

/// Every leaf command line of the binary: "design inversion", "rig run", "validate", ...
inline std::vector<std::string> leaf_commands() {
  std::vector<std::string> leaves;
  for (const auto& top : subcommands_of("")) {
    const auto nested = subcommands_of(top);
    if (nested.empty()) leaves.push_back(top);
    for (const auto& n : nested) leaves.push_back(top + " " + n);
  }
  return leaves;
}

/// Starts `flexid args...` in the background with stdout and stderr to output_file; returns
/// the pid (the caller signals and reaps it). For the emulator and for runs a test interrupts.
inline pid_t spawn_flexid(const std::vector<std::string>& args, const std::string& output_file) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(output_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(FLEXID_BINARY));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(FLEXID_BINARY, argv.data());
    _exit(127);
  }
  return pid;
}

/// Makes a rig key file with `flexid rig keygen` at path (the same file serves the emulator
/// and the host); returns path. Fails the test when keygen fails.
inline std::string make_rig_key(const std::string& path) {
  const CommandResult r = run_flexid("rig keygen --out " + path);
  if (r.exit_code != 0) ADD_FAILURE() << "rig keygen failed: " << r.output;
  return path;
}

}  // namespace flexid::test
