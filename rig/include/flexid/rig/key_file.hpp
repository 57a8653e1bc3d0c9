#pragma once
// The rig key file (docs/rig-protocol.md, "Keys"): the 32-byte pre-shared key of protocol v2,
// as text so it can be copied to a target by hand:
//
//   # flexid rig key: copy to the target; keep it mode 0600
//   flexid-rig-key 64-hex-digits
//
// `flexid rig keygen` writes one; `--key FILE` reads it. A key readable by group or others, or
// owned by another user, is refused: whoever can read it can drive the arm.
#include <string>
#include <string_view>

#include "flexid/rig/protocol.hpp"

namespace flexid::rig {

/// Parses key-file text. Blank lines and lines starting with '#' are ignored; exactly one
/// "flexid-rig-key HEX" line is expected. Throws std::invalid_argument "NAME:LINE:COLUMN: ..."
/// saying what was expected.
protocol::Key parse_key_text(std::string_view text, const std::string& name);
/// The text of a key file for `key` (what parse_key_text reads back).
std::string key_file_text(const protocol::Key& key);
/// Reads and parses a key file, refusing anything but a regular file owned by this user with
/// no group or other permission bits. Throws std::runtime_error naming the file and the fix.
protocol::Key load_key_file(const std::string& path);
/// A new key from the operating system's CSPRNG.
protocol::Key generate_key();
/// Writes a new key file with mode 0600, never over an existing file. Returns the key.
protocol::Key write_new_key_file(const std::string& path);

}  // namespace flexid::rig
