#include "link_options.hpp"

#include <iostream>

#include "command.hpp"
#include "flexid/rig/key_file.hpp"

namespace flexid::cli {

void add_link_options(CLI::App* cmd, LinkArgs& a, const std::string& note) {
  cmd->add_option("--key", a.key_file,
                  note + "udp://: the rig key file (protocol v2, `flexid rig keygen`; mode 0600)");
  cmd->add_flag("--insecure", a.insecure,
                note +
                    "udp://: protocol v1 without authentication: anybody who can reach the "
                    "target can drive the arm");
  cmd->add_option("--bind", a.bind,
                  note +
                      "udp://: local HOST[:PORT] to bind (default: the interface that routes "
                      "to the target)");
}

void apply_link_options(const LinkArgs& a, rig::UdpBackendOptions& o, const std::string& command) {
  if (a.insecure && !a.key_file.empty()) {
    throw UsageError(command + ": --key and --insecure exclude each other");
  }
  if (a.insecure) {
    std::cerr << command
              << ": warning: --insecure: protocol v1, commands and sensor data are not "
                 "authenticated; anybody who can send to the target can drive the arm\n";
    o.insecure = true;
  } else if (a.key_file.empty()) {
    throw UsageError(command +
                     ": a udp:// backend needs the rig key: --key FILE (make one with `flexid rig "
                     "keygen --out FILE` and give the target the same file), or --insecure for the "
                     "unauthenticated v1 protocol");
  } else {
    o.key = rig::load_key_file(a.key_file);
  }
  if (!a.bind.empty()) {
    if (a.bind.find(':') == std::string::npos) {
      o.local_host = a.bind;
    } else {
      const rig::HostPort h = rig::parse_host_port(a.bind, "--bind", true);
      o.local_host = h.host;
      o.local_port = h.port;
    }
  }
}

std::vector<std::string> link_arguments(const LinkArgs& a) {
  std::vector<std::string> v;
  if (!a.key_file.empty()) v.insert(v.end(), {"--key", a.key_file});
  if (a.insecure) v.emplace_back("--insecure");
  if (!a.bind.empty()) v.insert(v.end(), {"--bind", a.bind});
  return v;
}

}  // namespace flexid::cli
