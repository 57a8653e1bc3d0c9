#pragma once
// The rig link's options, shared by every command that can drive a udp:// backend (`rig run`,
// `rig excite`, `scenarios run`, `pipeline`): the v2 key, the explicit v1 opt-out, the bind
// address.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "flexid/rig/udp_backend.hpp"

namespace flexid::cli {

struct LinkArgs {
  std::string key_file;   ///< --key FILE (protocol v2).
  bool insecure = false;  ///< --insecure (protocol v1, with a warning).
  std::string bind;       ///< --bind HOST[:PORT]; "" : the interface that routes to the target.
};

void add_link_options(CLI::App* cmd, LinkArgs& a, const std::string& note = "");
/// Fills the link part of a udp backend's options: loads and checks the key (or warns about
/// --insecure on stderr). Throws UsageError when neither --key nor --insecure was given.
void apply_link_options(const LinkArgs& a, rig::UdpBackendOptions& o, const std::string& command);
/// The same options as command-line arguments (to pass them on to a child command).
std::vector<std::string> link_arguments(const LinkArgs& a);

}  // namespace flexid::cli
