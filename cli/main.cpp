#include <malloc.h>

#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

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
}  // namespace flexid::cli

int main(int argc, char** argv) {
  // Keep freed memory in the process. A command allocates and frees the same large temporaries
  // (signals of 64 k samples, Jacobian chunks, tables) many times; by default glibc returns
  // blocks above its mmap threshold (128 KiB, adaptive up to 32 MiB) and the heap top above its
  // trim threshold to the kernel, and each comes back as fresh pages at ~12 us per 4 KiB page
  // fault on these machines. Measured (docs/benchmarks.md): refine of the pipeline 0.70-0.73 ->
  // 0.63-0.66 s wall (user 1.02-1.08 -> 0.98-1.03 s), ARMAX(6,6,4,1) on 64 k samples 48.9 ->
  // 39.5 ms.
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 128 << 20);
  // No command may write over a file it read (datasets/output_file.hpp), --force or not.
  flexid::datasets::enable_input_guard();
  CLI::App app{"flexid: identify and control single-link flexible manipulators"};
  app.set_version_flag("--version",
                       std::string("flexid ") + FLEXID_VERSION + " (" FLEXID_GIT_REVISION ")");
  app.require_subcommand(1);
  for (auto& c : flexid::cli::commands()) c.setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "flexid: " << flexid::cli::terminal_safe(e.what()) << "\n";
    return 2;
  }
  return 0;
}
