#pragma once
// JSON text written by hand where a document is streamed fast (report plot data, live-view
// messages): the one string escaper and number format, so that every JSON flexid writes this
// way reads back the same. Strings escape '<', '>' and '&' as well (\u003c, ...): the text may be
// inlined into HTML (a <script> block) without ending it.
#include <string>
#include <string_view>

namespace flexid::datasets {

/// Appends `text` as a JSON string (quotes, backslash, control characters and < > & escaped).
void append_json_string(std::string& out, std::string_view text);
/// Appends a JSON number with 9 significant digits (shortest form); NaN and infinities as null.
void append_json_number(std::string& out, double v);

}  // namespace flexid::datasets
