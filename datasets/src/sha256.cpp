#include "flexid/datasets/sha256.hpp"

#include <sodium.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>

#include "flexid/datasets/output_file.hpp"

namespace flexid::datasets {
namespace {

std::string to_hex(const std::array<unsigned char, crypto_hash_sha256_BYTES>& h) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out(2 * h.size(), '0');
  for (std::size_t i = 0; i < h.size(); ++i) {
    out[2 * i] = kDigits[h[i] >> 4];
    out[2 * i + 1] = kDigits[h[i] & 0xF];
  }
  return out;
}

}  // namespace

std::string sha256_hex(std::string_view bytes) {
  std::array<unsigned char, crypto_hash_sha256_BYTES> h;
  crypto_hash_sha256(h.data(), reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size());
  return to_hex(h);
}

std::string file_sha256(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw std::runtime_error(path + ": cannot read the file to hash it: " + std::strerror(errno));
  note_input_file(path);
  crypto_hash_sha256_state st;
  crypto_hash_sha256_init(&st);
  std::array<char, 65536> buf;
  while (in) {
    in.read(buf.data(), buf.size());
    const std::streamsize n = in.gcount();
    if (n > 0)
      crypto_hash_sha256_update(&st, reinterpret_cast<const unsigned char*>(buf.data()),
                                static_cast<unsigned long long>(n));
  }
  if (in.bad()) throw std::runtime_error(path + ": read error while hashing the file");
  std::array<unsigned char, crypto_hash_sha256_BYTES> h;
  crypto_hash_sha256_final(&st, h.data());
  return to_hex(h);
}

}  // namespace flexid::datasets
