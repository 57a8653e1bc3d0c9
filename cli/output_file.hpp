#pragma once
// Writing a user-visible output file: never silently overwrite, write atomically.
#include <string>

namespace flexid::cli {

/// Writes text to path via a temporary file and rename. Throws std::runtime_error naming the
/// path when it exists and overwrite is false, or when it cannot be written.
void write_output_file(const std::string& path, const std::string& text, bool overwrite);

}  // namespace flexid::cli
