#pragma once
// Subcommand registry: each cmd_*.cpp registers itself at static-initialization time, so a new
// subcommand is one new file.
#include <CLI/CLI.hpp>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace flexid::cli {

/// setup adds the subcommand (options and callback) to the app.
struct Command {
  std::string name;
  std::function<void(CLI::App&)> setup;
};
std::vector<Command>& commands();
inline bool register_command(std::string name, std::function<void(CLI::App&)> setup) {
  commands().push_back({std::move(name), std::move(setup)});
  return true;
}

/// The exit codes of every command (docs/cli.md).
enum ExitCode : int {
  kExitOk = 0,
  kExitCheckFailed = 1,  ///< The command ran, and what it checks did not hold.
  kExitBadInput = 2,     ///< Bad input or usage: nothing was run (or written).
  kExitInterrupted = 3,  ///< SIGINT/SIGTERM: stopped cleanly, what was done is kept.
  kExitDeviceFault = 4,  ///< The rig, the link or the simulated plant faulted.
};

/// Thrown by a subcommand for a user error; main prints "flexid: <message>" and exits 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Thrown by a subcommand that has done its work (its results are written and printed) to end
/// with another exit code; main prints "flexid: <message>" to stderr when there is one.
struct CommandExit : std::runtime_error {
  CommandExit(ExitCode c, const std::string& message) : std::runtime_error(message), code(c) {}
  ExitCode code;
};

}  // namespace flexid::cli
