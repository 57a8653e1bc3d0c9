#pragma once
// Writing a user-visible output file: never silently overwrite, write atomically.
#include <string>
#include <vector>

namespace flexid::cli {

/// Writes text to path via a temporary file and rename. Throws std::runtime_error naming the
/// path when it exists and overwrite is false, or when it cannot be written.
void write_output_file(const std::string& path, const std::string& text, bool overwrite);

/// This process's command line exactly as the kernel received it (CLI11 does not keep argv).
std::vector<std::string> own_argv();
/// own_argv() quoted for a POSIX shell, recorded in the files a command writes.
std::string own_command_line();

}  // namespace flexid::cli
