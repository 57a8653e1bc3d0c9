#pragma once
// Subcommand registry: each cmd_*.cpp registers itself at static-initialization time, so a new
// subcommand is one new file.
#include <CLI/CLI.hpp>
#include <functional>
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

/// Thrown by a subcommand for a user error; main prints "flexid: <message>" and exits 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace flexid::cli
