#pragma once
// Names typed by people (file keys, option values): the closest known name for a "did you
// mean" in error messages. In model/ (the lowest library) so that every file reader can
// suggest: datasets' documents and control's controller files alike.
#include <string>
#include <string_view>
#include <vector>

namespace flexid::model {

/// Optimal string alignment distance (insertions, deletions, substitutions, adjacent
/// transpositions each cost one).
int edit_distance(std::string_view a, std::string_view b);
/// The candidate closest to key, or "" when none is within a plausible distance
/// (max(2, |key| / 3) edits).
std::string closest_key(std::string_view key, const std::vector<std::string>& candidates);

}  // namespace flexid::model
