// libFuzzer target for the rig key-file parser (rig/key_file.hpp): any text either parses to
// a key whose file text parses back to the same key, or throws std::invalid_argument.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "flexid/rig/key_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const flexid::rig::protocol::Key k = flexid::rig::parse_key_text(text, "fuzz.key");
    if (flexid::rig::parse_key_text(flexid::rig::key_file_text(k), "again") != k) __builtin_trap();
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
