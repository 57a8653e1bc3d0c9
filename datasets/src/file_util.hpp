#pragma once
// Internal helpers shared by the datasets/ sources: safe file creation and OpenCV includes.
#include <limits>
#include <string>
#include <string_view>

#include "flexid/datasets/output_file.hpp"

// OpenCV 4.6 headers trip C++20's deprecated enum arithmetic warning; silence it only here.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-enum-enum-conversion"
#include <opencv2/core.hpp>
#pragma GCC diagnostic pop

namespace flexid::datasets::detail {

/// datasets::write_file_atomically (flexid/datasets/output_file.hpp).
using datasets::write_file_atomically;

/// The whole file; throws std::runtime_error naming it when unreadable or longer than
/// max_bytes (read in pieces: a device or FIFO that never ends stops at the limit).
std::string read_whole_file(const std::string& path,
                            std::size_t max_bytes = std::numeric_limits<std::size_t>::max());

/// Shortest decimal text that reads back as exactly the same double.
std::string format_double(double v);

/// Current UTC time as ISO 8601, e.g. "2024-05-01T12:00:00.123Z".
std::string utc_timestamp_now();

}  // namespace flexid::datasets::detail
