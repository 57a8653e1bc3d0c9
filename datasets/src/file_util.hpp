#pragma once
// Internal helpers shared by the datasets/ sources: safe file creation and OpenCV includes.
#include <string>
#include <string_view>

// OpenCV 4.6 headers trip C++20's deprecated enum arithmetic warning; silence it only here.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-enum-enum-conversion"
#include <opencv2/core.hpp>
#pragma GCC diagnostic pop

namespace flexid::datasets::detail {

/// Writes contents to path atomically: a temporary in the same folder, then renamed over path
/// (overwrite) or hard-linked to it, which fails when path exists (no overwrite), so an
/// existing file is never replaced by accident and readers never see half a file.
void write_file_atomically(const std::string& path, std::string_view contents, bool overwrite);

/// Whole file as a string; throws std::runtime_error naming the file when it cannot be read.
std::string read_whole_file(const std::string& path);

/// Shortest decimal text that reads back as exactly the same double.
std::string format_double(double v);

/// Current UTC time as ISO 8601, e.g. "2024-05-01T12:00:00.123Z".
std::string utc_timestamp_now();

}  // namespace flexid::datasets::detail
