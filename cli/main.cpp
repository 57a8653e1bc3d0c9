#include <malloc.h>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "command.hpp"
#include "flexid/datasets/output_file.hpp"
#include "flexid/version.hpp"
#include "flexid_git_revision.hpp"

namespace flexid::cli {
std::vector<Command>& commands() {
  static std::vector<Command> all;
  return all;
}

// Error messages quote what the user gave (a CSV header, a file's key, a path): bytes that a
// terminal would act on (escape sequences, carriage returns) are shown as \xNN instead.
std::string terminal_safe(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const unsigned char c : s) {
    if (c == '\n' || c == '\t' || (c >= 0x20 && c != 0x7f)) {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}
namespace {

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1])});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace

// An option the command does not have, named before anything else is checked (CLI11 would
// first complain about a required option the user may well have given under the misspelt name).
// Empty when every --long option of the command line is known.
std::string unknown_option(CLI::App& app, int argc, char** argv) {
  CLI::App* cmd = &app;
  std::string path = "flexid";
  int i = 1;
  for (; i < argc; ++i) {
    CLI::App* sub = nullptr;
    for (CLI::App* s : cmd->get_subcommands({})) {
      if (s->get_name() == argv[i]) sub = s;
    }
    if (!sub) break;
    cmd = sub;
    path += std::string(" ") + argv[i];
  }
  for (; i < argc; ++i) {
    const std::string token = argv[i];
    if (token == "--") break;
    if (token.size() < 3 || token.compare(0, 2, "--") != 0) continue;
    const std::string name = token.substr(0, token.find('='));
    if (cmd->get_option_no_throw(name)) continue;
    std::string closest;
    std::size_t best = 3;  // suggest only near misses
    for (const CLI::Option* o : cmd->get_options()) {
      for (const std::string& l : o->get_lnames()) {
        const std::size_t d = edit_distance(name.substr(2), l);
        if (d < best) {
          best = d;
          closest = "--" + l;
        }
      }
    }
    return path + ": unknown option '" + terminal_safe(name) + "'" +
           (closest.empty() ? "" : " (did you mean " + closest + "?)") + "; " + path +
           " --help lists the options";
  }
  return {};
}

}  // namespace flexid::cli

int main(int argc, char** argv) {
  // Keep freed memory in the process. A command allocates and frees the same large temporaries
  // (signals of 64 k samples, Jacobian chunks, tables) many times; by default glibc returns
  // blocks above its mmap threshold (128 KiB, adaptive up to 32 MiB) and the heap top above its
  // trim threshold to the kernel, and each comes back as fresh pages at ~12 us per 4 KiB page
  // fault on these machines. Measured (docs/benchmarks.md): refine of the pipeline 0.70-0.73 ->
  // 0.63-0.66 s wall (user 1.02-1.08 -> 0.98-1.03 s), ARMAX(6,6,4,1) on 64 k samples 48.9 ->
  // 39.5 ms.
  // Results and progress reach a pipe (`| tee`) line by line, in order with stderr, and a
  // Ctrl-C loses no finished line (stdout is block-buffered by default when not a terminal).
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 128 << 20);
  // No command may write over a file it read (datasets/output_file.hpp), --force or not.
  flexid::datasets::enable_input_guard();
  CLI::App app{"flexid: identify and control single-link flexible manipulators"};
  app.set_version_flag("--version",
                       std::string("flexid ") + FLEXID_VERSION + " (" FLEXID_GIT_REVISION ")");
  app.require_subcommand(1);
  for (auto& c : flexid::cli::commands()) c.setup(app);
  using flexid::cli::kExitBadInput;
  // An unknown command is named as such (CLI11 would say "A subcommand is required").
  if (argc > 1 && argv[1][0] != '-') {
    const std::string given = argv[1];
    bool known = false;
    std::string list;
    for (const auto* sub : app.get_subcommands({})) {
      known = known || sub->get_name() == given;
      list += (list.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      std::cerr << "flexid: unknown command '" << flexid::cli::terminal_safe(given)
                << "' (commands: " << list << "; flexid --help)\n";
      return kExitBadInput;
    }
  }
  if (const std::string unknown = flexid::cli::unknown_option(app, argc, argv); !unknown.empty()) {
    std::cerr << unknown << "\n";
    return kExitBadInput;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version end here with 0; every other parse error is bad usage: exit 2, not
    // CLI11's 105-109 (docs/cli.md).
    if (e.get_exit_code() == 0) return app.exit(e);
    std::cerr << "flexid: " << flexid::cli::terminal_safe(e.what())
              << " (--help lists the options)\n";
    return kExitBadInput;
  } catch (const flexid::cli::CommandExit& e) {
    if (*e.what()) std::cerr << "flexid: " << flexid::cli::terminal_safe(e.what()) << "\n";
    return e.code;
  } catch (const std::exception& e) {
    std::cerr << "flexid: " << flexid::cli::terminal_safe(e.what()) << "\n";
    return kExitBadInput;
  }
  return flexid::cli::kExitOk;
}
