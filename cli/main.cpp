#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "command.hpp"
#include "flexid/datasets/output_file.hpp"
#include "flexid/version.hpp"
#include "flexid_git_revision.hpp"
#include "output.hpp"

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

std::string full_name(const CLI::App* cmd) {
  std::string name = cmd->get_name();
  for (const CLI::App* p = cmd->get_parent(); p && p->get_parent(); p = p->get_parent()) {
    name = p->get_name() + " " + name;
  }
  return name;
}

// Every leaf command gets --quiet, --verbose and --format (text | json) here, so no command can
// lack them and their meaning is the same everywhere (docs/cli.md). A command with its own
// --format (model: text | yaml) accepts json there as well.
void add_output_options(CLI::App* cmd) {
  const auto subs = cmd->get_subcommands({});
  if (!subs.empty()) {
    for (CLI::App* s : subs) add_output_options(s);
    return;
  }
  auto* q = cmd->add_flag_callback(
      "-q,--quiet", [] { output_settings().verbosity = Verbosity::kQuiet; },
      "No progress, notes or text summary (warnings and errors still on stderr)");
  cmd->add_flag_callback(
         "-v,--verbose", [] { output_settings().verbosity = Verbosity::kVerbose; },
         "Also the options in effect, timings and per-iteration detail on stderr")
      ->excludes(q);
  if (!cmd->get_option_no_throw("--format")) {
    cmd->add_option_function<std::string>(
           "--format",
           [](const std::string& f) {
             output_settings().format = f == "json" ? OutputFormat::kJson : OutputFormat::kText;
           },
           "Summary on stdout: text (for people) or json (one document, docs/cli.md)")
        ->check(CLI::IsMember({"text", "json"}))
        ->default_str("text");
  }
  // --verbose starts with the options in effect, defaults included: what was actually run.
  cmd->parse_complete_callback([cmd] {
    if (!verbose()) return;
    std::cerr << "flexid " << full_name(cmd) << ": options in effect:\n";
    std::istringstream lines(cmd->config_to_str(true, false));
    for (std::string line; std::getline(lines, line);) {
      if (line.rfind("quiet", 0) != 0 && line.rfind("verbose", 0) != 0) {
        std::cerr << "  " << line << "\n";
      }
    }
  });
}

// "design inversion": the command named by the leading words of the command line (so also when
// parsing failed).
std::string command_path(CLI::App& app, int argc, char** argv) {
  std::string path;
  CLI::App* cmd = &app;
  for (int i = 1; i < argc; ++i) {
    CLI::App* sub = nullptr;
    for (CLI::App* s : cmd->get_subcommands({})) {
      if (s->get_name() == argv[i]) sub = s;
    }
    if (!sub) break;
    cmd = sub;
    path += (path.empty() ? "" : " ") + cmd->get_name();
  }
  return path;
}

// --format json seen on the command line before parsing, so that even a usage error is answered
// with a JSON document.
bool json_requested(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string t = argv[i];
    if (t == "--format=json" ||
        (t == "--format" && i + 1 < argc && std::string(argv[i + 1]) == "json")) {
      return true;
    }
  }
  return false;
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
  flexid::cli::add_output_options(&app);
  using flexid::cli::kExitBadInput;
  namespace cli = flexid::cli;
  const auto started = std::chrono::steady_clock::now();
  // The one place a command's outcome is reported: the message on stderr, and with --format json
  // the envelope on stdout (even for a usage error, so a script always gets a document).
  const auto finish = [&](int code, const std::string& message) {
    if (!message.empty()) {
      std::cerr << (message.rfind("flexid ", 0) == 0 ? "" : "flexid: ")
                << cli::terminal_safe(message) << "\n";
    }
    if ((cli::json_output() || cli::json_requested(argc, argv)) && !cli::output_settings().silent) {
      std::cout << cli::json_envelope(cli::command_path(app, argc, argv), code, message).dump(2)
                << "\n";
    }
    if (cli::verbose()) {
      std::cerr << "flexid: exit " << code << " after "
                << std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count()
                << " s\n";
    }
    return code;
  };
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
      return finish(kExitBadInput,
                    "unknown command '" + given + "' (commands: " + list + "; flexid --help)");
    }
  }
  if (const std::string unknown = cli::unknown_option(app, argc, argv); !unknown.empty()) {
    return finish(kExitBadInput, unknown);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version end here with 0; every other parse error is bad usage: exit 2, not
    // CLI11's 105-109 (docs/cli.md).
    if (e.get_exit_code() == 0) return app.exit(e);
    return finish(kExitBadInput, std::string(e.what()) + " (--help lists the options)");
  } catch (const cli::CommandExit& e) {
    return finish(e.code, e.what());
  } catch (const std::exception& e) {
    return finish(kExitBadInput, e.what());
  }
  return finish(cli::kExitOk, "");
}
