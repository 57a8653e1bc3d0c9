#include <exception>
#include <iostream>

#include "command.hpp"

namespace flexid::cli {
std::vector<Command>& commands() {
  static std::vector<Command> all;
  return all;
}
}  // namespace flexid::cli

int main(int argc, char** argv) {
  CLI::App app{"flexid: identify and control single-link flexible manipulators"};
  app.set_version_flag("--version", std::string("flexid ") + FLEXID_VERSION);
  app.require_subcommand(1);
  for (auto& c : flexid::cli::commands()) c.setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "flexid: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
