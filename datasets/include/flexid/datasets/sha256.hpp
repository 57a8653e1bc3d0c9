#pragma once
// The one SHA-256 in flexid (libsodium's crypto_hash_sha256): provenance hashes of the files a
// run or report read (controller files in rig logs, report inputs), lowercase hex.
#include <string>
#include <string_view>

namespace flexid::datasets {

std::string sha256_hex(std::string_view bytes);
/// Hashes a file in 64 KiB pieces; throws std::runtime_error naming it when it is unreadable.
std::string file_sha256(const std::string& path);

}  // namespace flexid::datasets
