#pragma once
// Internals shared by the log_*.cpp sources (not installed): column checks and name suffixes.
#include <string>
#include <string_view>
#include <vector>

namespace flexid::datasets::detail {

bool ends_with(std::string_view s, std::string_view suffix);

/// Throws std::invalid_argument (prefixed "LogWriter: ") unless cols is time first, then known
/// column names without duplicates.
void check_columns_for_writing(const std::vector<std::string>& cols);

}  // namespace flexid::datasets::detail
