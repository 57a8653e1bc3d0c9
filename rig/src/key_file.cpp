#include "flexid/rig/key_file.hpp"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "flexid/datasets/output_file.hpp"

namespace flexid::rig {
namespace {

constexpr std::string_view kKeyword = "flexid-rig-key";
constexpr std::size_t kMaxKeyFileBytes = 4096;

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string where(const std::string& name, int line, std::size_t column) {
  return name + ":" + std::to_string(line) + ":" + std::to_string(column) + ": ";
}

}  // namespace

protocol::Key parse_key_text(std::string_view text, const std::string& name) {
  protocol::Key key{};
  bool found = false;
  int line_no = 0;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    std::string_view line = text.substr(pos, end - pos);
    ++line_no;
    pos = end + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    std::size_t i = 0;
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i == line.size() || line[i] == '#') {
      if (end == text.size()) break;
      continue;
    }
    if (found) {
      throw std::invalid_argument(where(name, line_no, i + 1) +
                                  "a second key line; a key file holds exactly one");
    }
    if (line.substr(i, kKeyword.size()) != kKeyword) {
      throw std::invalid_argument(where(name, line_no, i + 1) + "expected '" +
                                  std::string(kKeyword) +
                                  " <64 hex digits>' (a flexid rig key "
                                  "file, made by `flexid rig keygen`)");
    }
    i += kKeyword.size();
    if (i == line.size() || (line[i] != ' ' && line[i] != '\t')) {
      throw std::invalid_argument(where(name, line_no, i + 1) +
                                  "expected a space, then 64 hex digits");
    }
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t digits = 0;
    for (; i < line.size() && line[i] != ' ' && line[i] != '\t'; ++i, ++digits) {
      const int v = hex_value(line[i]);
      if (v < 0) {
        throw std::invalid_argument(where(name, line_no, i + 1) +
                                    "expected a hex digit (0-9, a-f)");
      }
      if (digits >= 2 * protocol::kKeySize) {
        throw std::invalid_argument(where(name, line_no, i + 1) +
                                    "more than 64 hex digits (a key is 32 bytes)");
      }
      key[digits / 2] = static_cast<std::uint8_t>(key[digits / 2] | (v << ((digits % 2) ? 0 : 4)));
    }
    if (digits != 2 * protocol::kKeySize) {
      throw std::invalid_argument(where(name, line_no, i + 1) + "expected 64 hex digits, found " +
                                  std::to_string(digits));
    }
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i != line.size()) {
      throw std::invalid_argument(where(name, line_no, i + 1) + "unexpected text after the key");
    }
    found = true;
    if (end == text.size()) break;
  }
  if (!found) {
    throw std::invalid_argument(
        name + ": no '" + std::string(kKeyword) +
        " <64 hex digits>' line (is this a key made by `flexid rig keygen`?)");
  }
  bool all_zero = true;
  for (auto b : key) all_zero = all_zero && b == 0;
  if (all_zero)
    throw std::invalid_argument(name + ": the key is all zeros; make one with `flexid rig keygen`");
  return key;
}

std::string key_file_text(const protocol::Key& key) {
  std::string hex(2 * key.size(), '0');
  static constexpr char kDigits[] = "0123456789abcdef";
  for (std::size_t i = 0; i < key.size(); ++i) {
    hex[2 * i] = kDigits[key[i] >> 4];
    hex[2 * i + 1] = kDigits[key[i] & 0xF];
  }
  return "# flexid rig key (docs/rig-protocol.md): the host and the target both need it; keep it\n"
         "# mode 0600. Whoever can read it can drive the arm.\n" +
         std::string(kKeyword) + " " + hex + "\n";
}

protocol::Key load_key_file(const std::string& path) {
  // The descriptor closes on every path out, thrown or returned.
  struct Fd {
    int fd;
    ~Fd() {
      if (fd >= 0) ::close(fd);
    }
  } f{::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK)};
  if (f.fd < 0)
    throw std::runtime_error(path + ": cannot open the key file: " + std::strerror(errno));
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) {
    throw std::runtime_error(path + ": cannot stat the key file: " + std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode)) {
    throw std::runtime_error(path + ": not a regular file (a rig key file is expected)");
  }
  if (st.st_uid != ::geteuid()) {
    throw std::runtime_error(path + ": the key file belongs to user " + std::to_string(st.st_uid) +
                             ", not to this user (" + std::to_string(::geteuid()) +
                             "); a key another user controls is refused");
  }
  if ((st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    throw std::runtime_error(path + ": the key file has mode " + mode +
                             ": readable or writable by group or others, anyone of whom could "
                             "drive the arm; run `chmod 600 " +
                             path + "`");
  }
  if (st.st_size > static_cast<off_t>(kMaxKeyFileBytes)) {
    throw std::runtime_error(path + ": " + std::to_string(st.st_size) +
                             " bytes; a rig key file is a few lines (at most 4096 bytes)");
  }
  // One byte more than the limit: a file that grew since fstat is still caught.
  std::string text(kMaxKeyFileBytes + 1, '\0');
  std::size_t got = 0;
  while (got < text.size()) {
    const ssize_t n = ::read(f.fd, text.data() + got, text.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0)
      throw std::runtime_error(path + ": cannot read the key file: " + std::strerror(errno));
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  if (got > kMaxKeyFileBytes)
    throw std::runtime_error(path + ": more than 4096 bytes; not a rig key file");
  text.resize(got);
  try {
    const protocol::Key k = parse_key_text(text, path);
    sodium_memzero(text.data(), text.size());
    return k;
  } catch (const std::invalid_argument& e) {
    sodium_memzero(text.data(), text.size());
    throw std::runtime_error(e.what());
  }
}

protocol::Key generate_key() {
  if (sodium_init() < 0) throw std::runtime_error("libsodium could not be initialised");
  protocol::Key k;
  randombytes_buf(k.data(), k.size());
  return k;
}

protocol::Key write_new_key_file(const std::string& path) {
  const protocol::Key k = generate_key();
  datasets::write_file_atomically(path, key_file_text(k), /*overwrite=*/false, 0600);
  return k;
}

}  // namespace flexid::rig
